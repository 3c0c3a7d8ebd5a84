"""The ``teachermodel robustness`` command (registered by `teachermodel.cli`)."""

from __future__ import annotations

import typer

from teachermodel.cli.options import Env, Episodes, NoCache

__all__ = ["robustness_command"]


def robustness_command(
    posterior_file: str = typer.Argument(..., metavar="POSTERIOR.nc", help="Posterior file."),
    teachers: int = typer.Option(
        ..., "--teachers", min=1, metavar="N", help="Teachers to draw (one run each per rule)."
    ),
    episodes: Episodes = 2000,
    env: Env = None,
    rule: str = typer.Option(
        "shaping",
        "--rule",
        metavar="RULE[,RULE…]",
        help="shaping, biasing, sharing, aware (teacher-aware), or several side by side.",
    ),
    belief: str = typer.Option(
        "teacher",
        "--belief",
        metavar="teacher|mean|oracle",
        help="The teacher model the aware rule believes in: each run's "
        "own teacher, the population's mean teacher, or the perfect "
        "teacher (oracle).",
    ),
    seed: int = typer.Option(
        0, "--seed", min=0, metavar="S", help="Seeds the teachers' draws and the runs."
    ),
    out: str = typer.Option("robustness", "--out", metavar="DIR"),
    resume: bool = typer.Option(False, "--resume", help="Skip the batches already in OUT."),
    participants: bool = typer.Option(
        False, "--participants", help="Fitted participants in turn instead of new people."
    ),
    ray: str | None = typer.Option(
        None,
        "--ray",
        metavar="local|auto|ADDRESS",
        help="Batches as Ray tasks: a throw-away local cluster, or join one.",
    ),
    batch: int = typer.Option(256, "--batch", min=1, help="Teachers per batch (Ray task)."),
    baselines: int = typer.Option(
        10,
        "--baselines",
        "--references",
        min=1,
        help="Seeds of each baseline (perfect, none); --references is its old name.",
    ),
    curves: int = typer.Option(20, "--curves", min=0, help="Teachers whose curves are kept."),
    no_cache: NoCache = False,
) -> None:
    """Train Q-TAMER against N teachers drawn from a fitted population (one run each) next
    to the baselines, the perfect teacher and no teacher; writes OUT/teachers.parquet (one
    row per teacher and rule: five attributes, kappa, delay_shape, seed, auc, final,
    episodes_to_level, failed), references.parquet (the baselines), curves.parquet (baselines
    and a sample of teachers), report.md and outcomes.png, curves.png, attributes.png,
    failure.png.

    A run FAILED when its final return (mean of the last min(100, E/8) episodes) is below the
    no-teacher baseline's mean final return less twice its sd over the baseline seeds: the
    teacher left the agent clearly worse off than learning alone. episodes_to_level: the first
    episode whose moving average reaches that level.
    """
    import os

    from teachermodel import runtime
    from teachermodel.model import posterior
    from teachermodel.plots import report
    from teachermodel.training import robustness, sweep

    settings = runtime.configure(cpu_devices=os.cpu_count() or 1, compilation_cache=not no_cache)
    cache_dir = settings.compilation_cache
    rules = tuple(r.strip() for r in rule.split(",") if r.strip())
    plan = robustness.Plan(
        sweep.env_id(env),
        teachers,
        episodes,
        rules,
        seed,
        participants,
        batch,
        baselines,
        curves,
        belief=belief,
    )
    tree = posterior.load(posterior_file)
    if ray is not None:
        from teachermodel.training import cluster

        cluster.require()  # a missing extra is one error line, before anything is written
    paths = report.write(
        out,
        plan,
        robustness.train_population(tree, plan, out, resume=resume, ray=ray, cache_dir=cache_dir),
    )
    import pandas as pd

    summary = report.summarize(
        pd.read_parquet(paths["teachers"]), pd.read_parquet(paths["references"])
    )
    for r in summary.itertuples():
        print(
            f"{r.rule}: {r.failed:.1%} of {r.teachers} teachers fail "
            f"[{r.failed_lo:.1%}, {r.failed_hi:.1%}]; final return median "
            f"{r.final_median:.2f} (perfect teacher {r.perfect_final:.2f}, no teacher "
            f"{r.none_final:.2f})"
        )
    for path in paths.values():
        print(path)
