"""The ``teachermodel train`` and ``teachermodel sweep`` commands (registered by
`teachermodel.cli`): Q-TAMER runs and attribute sweeps, curves to Parquet and a PNG."""

from __future__ import annotations

import os
from typing import Annotated

import typer

from teachermodel.cli.options import Env, Episodes, NoCache
from teachermodel.errors import StudyError

__all__ = ["sweep_command", "train_command"]

# the options that train and sweep share (and the whole CLI's: teachermodel.cli.options)
Rule = Annotated[
    str, typer.Option("--rule", help="shaping, biasing, sharing or aware (teacher-aware).")
]
Belief = Annotated[
    str,
    typer.Option(
        "--belief",
        metavar="teacher|oracle",
        help="The aware rule's teacher model: the run's own, or (oracle) the perfect teacher.",
    ),
]
Seeds = Annotated[int, typer.Option("--seeds", min=1, help="Runs with seeds 0..N-1.")]


def _sweep_and_plot(sw, out: str, resume: bool, engine: str, png: str, use_cache: bool) -> None:
    """Run a sweep (JAX on every CPU core), write its curves and figure, print both paths."""
    from pathlib import Path

    import pandas as pd

    from teachermodel import plots, runtime
    from teachermodel.training import sweep

    runtime.configure(cpu_devices=os.cpu_count() or 1, compilation_cache=use_cache)
    curves = sweep.train_conditions(sw, out, resume=resume, engine=engine)
    print(curves)
    print(plots.learning_curves(pd.read_parquet(curves), Path(out) / png, title=sw.env_id))


def _qtamer(rule: str, belief: str):
    from teachermodel.training.aware import BELIEFS
    from teachermodel.training.qtamer import RULES, QTamerConfig

    if rule not in RULES:
        raise StudyError(f"--rule must be one of {', '.join(RULES)}, got {rule!r}")
    if belief not in BELIEFS:
        raise StudyError(f"--belief must be one of {', '.join(BELIEFS)}, got {belief!r}")
    return QTamerConfig(rule=rule, belief=belief)


def train_command(
    env: Env = None,
    teacher: str = typer.Option(
        "perfect",
        "--teacher",
        help="Teacher preset, 'none', or a posterior file "
        "FILE.nc[:PARTICIPANT] (one draw per seed; without PARTICIPANT a new person).",
    ),
    draw_seed: int = typer.Option(
        0, "--draw-seed", min=0, help="With each run's seed, picks its posterior draw."
    ),
    settings: Annotated[
        list[str] | None,
        typer.Option(
            "--set", metavar="NAME=VALUE", help="Change a teacher attribute or field; repeatable."
        ),
    ] = None,
    rule: Rule = "shaping",
    belief: Belief = "teacher",
    episodes: Episodes = 2000,
    seeds: Seeds = 5,
    out: str = typer.Option("train", "--out", metavar="DIR"),
    engine: str = typer.Option("jax", "--engine", help="jax, or reference (slow)."),
    no_cache: NoCache = False,
) -> None:
    """Train Q-TAMER with one teacher: OUT/curves.parquet and OUT/curves.png."""
    from teachermodel.training import conditions, sweep

    env_id = sweep.env_id(env)
    settings = settings or []
    who = conditions.teacher(
        teacher, sweep.n_actions(env_id), conditions.parse_settings(settings), draw_seed=draw_seed
    )
    name = who.name if isinstance(who, conditions.PosteriorTeacher) else teacher
    name = name if not settings else f"{name}({', '.join(settings)})"
    sw = sweep.Sweep(
        env_id, [conditions.Condition(name, who)], range(seeds), episodes, _qtamer(rule, belief)
    )
    _sweep_and_plot(sw, out, resume=False, engine=engine, png="curves.png", use_cache=not no_cache)


def sweep_command(
    figure3: bool = typer.Option(False, "--figure3", help="The paper's Figure-3 grid."),
    attribute: str | None = typer.Option(
        None, "--attribute", help="Instead: vary this attribute of --teacher."
    ),
    values: str | None = typer.Option(
        None, "--values", metavar="V1,V2,...", help="The values of --attribute."
    ),
    teacher: str = typer.Option(
        "perfect", "--teacher", help="Base of --attribute: a preset or FILE.nc[:PARTICIPANT]."
    ),
    env: Env = None,
    rule: Rule = "shaping",
    belief: Belief = "teacher",
    episodes: Episodes = 2000,
    seeds: Seeds = 5,
    out: str = typer.Option("figure3", "--out", metavar="DIR"),
    resume: bool = typer.Option(False, "--resume", help="Skip the runs already in OUT."),
    no_cache: NoCache = False,
) -> None:
    """Attribute sweep of Q-TAMER teachers: OUT/curves.parquet and OUT/figure3.png."""
    from teachermodel.training import conditions, sweep

    if figure3 == (attribute is not None):
        raise StudyError("give either --figure3 or --attribute NAME --values V1,V2,...")
    env_id = sweep.env_id(env)
    n_actions = sweep.n_actions(env_id)
    if figure3:
        grid, png = conditions.figure3(n_actions), "figure3.png"
    else:
        base = conditions.teacher(teacher, n_actions)
        grid = conditions.attribute_sweep(base, attribute, conditions.parse_values(values))
        png = f"{attribute}.png"
    sw = sweep.Sweep(env_id, grid, range(seeds), episodes, _qtamer(rule, belief))
    _sweep_and_plot(sw, out, resume=resume, engine="jax", png=png, use_cache=not no_cache)
