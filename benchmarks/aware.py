"""Teacher-aware Q-TAMER against the fitted population (issue 30).

For each env (Taxi and CatchSphero) and each number of teachers (default 64 and 1,000 new
people drawn from the bundled study's population posterior), one robustness run
(`teachermodel.training.robustness.train_population`) with the rules shaping, biasing,
sharing and aware side by side, the aware agent believing in each run's own teacher (the
posterior draw that teaches it); then the aware rule again with a wrong belief: the
population's mean teacher (`aware.population_mean`) and the perfect teacher, against the same
teachers and seeds. Reports per rule the share of teachers that fail (95% Wilson interval)
and the median final return; the perfect teacher under shaping and under aware (its learning
speed: AUC and the episodes to the no-teacher level); the report of the largest run per env
goes to ``benchmarks/figures/aware_<env>_{outcomes,curves}.png``. Publishes its section of
``benchmarks/RESULTS.md``.

The failure bar (the no-teacher mean final return less twice its sd) and the perfect teacher's
rows come from ``--baselines`` seeds (default 100): from 10 seeds, the bar itself failed 10.7%
of no-teacher runs on CatchSphero (2026-12-25, seed 0), an estimate too noisy for a 10% goal.

Run: ``.venv/bin/python benchmarks/aware.py [--fit FILE] [--teachers 64,1000] [--episodes E]
[--baselines 100] [--no-write]``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import teachermodel

# before JAX starts; the compilation cache: the runs share a few compiled programs
teachermodel.configure(cpu_devices=os.cpu_count() or 1, compilation_cache=True)

HERE = Path(__file__).parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import report  # noqa: E402

RULES = ("shaping", "biasing", "sharing", "aware")


def run(tree, env_id: str, n: int, episodes: int, rules, belief: str, out: Path, baselines: int):
    """One robustness run (``baselines`` seeds of no teacher and of the perfect teacher) and
    its report: (outcome, paths, seconds)."""
    from teachermodel.plots import report as robustnessreport
    from teachermodel.training import robustness

    plan = robustness.Plan(env_id, n, episodes, tuple(rules), belief=belief, baselines=baselines)
    start = time.perf_counter()
    outcome = robustness.train_population(tree, plan, out, progress=False)
    seconds = time.perf_counter() - start
    return outcome, robustnessreport.write(out, plan, outcome), seconds


def oracle_rows(outcome, window: int) -> list[str]:
    """The perfect teacher under shaping and under aware: AUC, final return, and the first
    episode whose ``window``-episode average reaches the no-teacher mean final return."""
    from teachermodel.training import outcomes

    refs, curves = outcome.baselines, outcome.curves
    target = refs.loc[refs["condition"] == "none", "final"].mean()
    rows = []
    for rule in ("shaping", "aware"):
        part = refs[(refs["condition"] == "perfect") & (refs["rule"] == rule)]
        runs = curves[(curves["condition"] == "perfect") & (curves["rule"] == rule)]
        returns = runs.pivot(index="seed", columns="episode", values="return").to_numpy()
        _, _, first = outcomes.measure(returns, target, window)
        reached = first[~np.isnan(first)]
        rows.append(
            f"| {rule} | {part['auc'].mean():.2f} ± {part['auc'].std(ddof=1):.2f} | "
            f"{part['final'].mean():.2f} | {reached.mean():.0f} ± "
            f"{reached.std(ddof=1) if reached.size > 1 else 0.0:.0f} "
            f"({reached.size} of {len(returns)} seeds) |"
        )
    return rows


def floor(env_id: str, n: int, episodes: int, level: float, window: int) -> float:
    """The share of no-teacher runs on the ``n`` teachers' run seeds (seed 0) whose final
    return is below the failure ``level``: the bar's own false-fail share."""
    from teachermodel.training import engine, outcomes, robustness

    seeds = [int(s) for s in robustness.run_seeds(0, 0, n)]
    runs = engine.train(engine.task(env_id), [None] * n, seeds, episodes)
    _, final, _ = outcomes.measure(runs.returns, level, window)
    return float(np.mean(final < level))


def main(argv=None) -> str:
    from teachermodel import envs
    from teachermodel.model import posterior
    from teachermodel.plots import report as robustnessreport

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fit", default=str(ROOT / "fits" / "catch_study_population.nc"))
    parser.add_argument("--teachers", default="64,1000")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--envs", default=f"{envs.taxi_id()},{envs.CATCH_SPHERO_ID}")
    parser.add_argument("--figures", default=str(HERE / "figures"))
    parser.add_argument(
        "--baselines",
        type=int,
        default=100,
        help="seeds of no teacher (the failure bar) and of the perfect teacher",
    )
    parser.add_argument("--no-write", action="store_true")
    a = parser.parse_args(argv)
    if not Path(a.fit).is_file():
        raise SystemExit(f"error: {a.fit}: no posterior file (run `make demo` or --fit FILE)")
    tree = posterior.load(a.fit)
    post = tree["posterior"]
    sizes = [int(n) for n in a.teachers.split(",")]
    load_start, wall = os.getloadavg()[0], time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="aware-bench-"))
    from teachermodel.training.qtamer import QTamerConfig

    attrs = tree.attrs
    likelihood = f"{attrs.get('likelihood', 'latest')} likelihood"  # older files: latest
    if "sampler" in attrs:
        likelihood += f" ({attrs['sampler']} sampler)"
    beta, fade = QTamerConfig(rule="aware").aware_beta, QTamerConfig(rule="aware").aware_fade
    lines = [
        f"Posterior `{Path(a.fit).name}` ({attrs['prior_mode']} prior, {likelihood}, "
        f"{post.sizes['chain']} chains × {post.sizes['draw']} draws, "
        f"{post.sizes['participant']} participants, fitted {attrs.get('created_at', '?')} "
        f"with seed {attrs.get('seed', '?')}); new people from the population, "
        f"{a.episodes} episodes each; a run fails when its final return (mean of the last "
        f"{min(100, a.episodes // 8)} episodes) is below the no-teacher mean less twice its "
        f"sd over {a.baselines} seeds. `aware` believes in each run's own teacher; "
        "`aware (mean)` in the population's mean teacher and `aware (oracle)` in the perfect "
        "teacher, against the same teachers and seeds (mis-specified beliefs).",
        "",
        f"`aware` runs with β (`aware_beta`) = {beta:g} and H's weight fading as Q washes "
        f"out its initial values (`aware_fade` = {fade}), both chosen on this same "
        "posterior file's population with `--seed 1` (other teachers, other run seeds: "
        "256 teachers × 2,000 episodes on Taxi and CatchSphero, "
        "docs/notes/2026-12-25-aware.md); these rows use seed 0, so they test the choice "
        "on new draws of the same population, not on a new population.",
        "",
    ]
    for env_id in a.envs.split(","):
        name = env_id.split("/")[-1]
        lines += [
            f"### {name}",
            "",
            "| teachers | rule | fail (95%) | final median [5%, 95%] | AUC median | train s |",
            "|---|---|---|---|---|---|",
        ]
        for n in sizes:
            out = tmp / f"{name}-{n}"
            outcome, paths, seconds = run(
                tree, env_id, n, a.episodes, RULES, "teacher", out, a.baselines
            )
            rows = [
                (r.rule, r)
                for r in robustnessreport.summarize(
                    outcome.teachers, outcome.baselines
                ).itertuples()
            ]
            for belief in ("mean", "oracle"):
                wrong, _, s = run(
                    tree,
                    env_id,
                    n,
                    a.episodes,
                    ("aware",),
                    belief,
                    tmp / f"{name}-{n}-{belief}",
                    a.baselines,
                )
                seconds += s
                rows += [
                    (f"aware ({belief})", r)
                    for r in robustnessreport.summarize(
                        wrong.teachers, wrong.baselines
                    ).itertuples()
                ]
            for label, r in rows:
                lines.append(
                    f"| {n} | {label} | {r.failed:.1%} [{r.failed_lo:.1%}, "
                    f"{r.failed_hi:.1%}] | {r.final_median:.1f} [{r.final_p05:.1f}, "
                    f"{r.final_p95:.1f}] | {r.auc_median:.1f} | {seconds:.0f} |"
                )
        window = min(100, a.episodes // 8)
        none = outcome.baselines[outcome.baselines["condition"] == "none"]
        false = floor(env_id, sizes[-1], a.episodes, outcome.level, window)
        lines += [
            "",
            f"No teacher: final {none['final'].mean():.1f}, AUC "
            f"{none['auc'].mean():.1f} ({a.baselines} seeds); the failure level "
            f"{outcome.level:.1f}. No teacher on the {sizes[-1]} teachers' run seeds: "
            f"{false:.1%} of its runs end below that level (the bar's own false-fail share; "
            "a rule the teachers leave harmless fails about as many). "
            f"The perfect teacher, {a.baselines} seeds (mean ± sd; to none: the "
            f"first episode whose {window}-episode average reaches the no-teacher final "
            "return):",
            "",
            "| rule | AUC (mean return per episode) | final | to none |",
            "|---|---|---|---|",
            *oracle_rows(outcome, window),
            "",
        ]
        figures = Path(a.figures)
        figures.mkdir(parents=True, exist_ok=True)
        for figure in ("outcomes", "curves"):
            target = figures / f"aware_{name.replace('-v', '_v').lower()}_{figure}.png"
            shutil.copyfile(paths[f"{figure}.png"], target)
            rel = target.relative_to(HERE) if target.is_relative_to(HERE) else target
            lines += [f"![{name} {figure}]({rel})", ""]
        lines += [
            f"Which attributes explain failure ({n} teachers; logistic regression, odds "
            "ratio per sd):",
            "",
        ]
        from teachermodel.training import outcomes

        coefficients, notes = outcomes.explain(outcome.teachers)
        for rule, part in coefficients.groupby("rule", sort=False):
            top = part.reindex(part["coef"].abs().sort_values(ascending=False).index)[:2]
            lines.append(
                f"- {rule}: "
                + ", ".join(
                    f"{t.attribute} ({t.odds_ratio:.2f}, p {t.p:.2g})" for t in top.itertuples()
                )
            )
        lines += [f"- {note}" for note in notes] + [""]
    loads = (load_start, os.getloadavg()[0])
    lines += [
        f"Host load average {loads[0]:.1f} at the start, {loads[1]:.1f} at the end "
        f"({os.cpu_count()} cores, shared): the times are upper bounds; the whole "
        f"benchmark took {(time.perf_counter() - wall) / 60:.0f} min of wall time."
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if not a.no_write:
        report.write_section("Teacher-aware Q-TAMER against the fitted population", text)
    shutil.rmtree(tmp, ignore_errors=True)
    return text


if __name__ == "__main__":
    main(sys.argv[1:])
