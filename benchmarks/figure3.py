"""The paper's Figure 3 (§4.3): Q-TAMER on Taxi with teachers that differ from the perfect
oracle in one attribute at a time, and the paper's claims checked with numbers.

Runs ``teachermodel sweep --figure3`` (27 conditions × 5 seeds × 2000 episodes, the
default Q-TAMER), saves the figure to ``benchmarks/figures/figure3.png`` and, per condition,
the mean ± sd over seeds of: the mean return over all 2000 episodes (``auc``, area under the
learning curve per episode), over the first 250 (``early``), over the last 100 (``final``),
and the first episode whose 100-episode average return reaches 0 (``to 0``; ``n`` seeds of 5
reach it). Then each claim of §4.3 against those numbers. The same grid with the
teacher-aware rule (``--rule aware``: the agent believes in each condition's own teacher)
beside it: ``benchmarks/figures/figure3_aware.png`` and a table of both rules. Replaces its
section of ``benchmarks/RESULTS.md``.
Run: ``.venv/bin/python benchmarks/figure3.py [--out DIR] [--episodes N] [--no-write]``.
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
import pandas as pd

import teachermodel
from teachermodel import envs, plots
from teachermodel.attributes import ATTRIBUTES
from teachermodel.training import conditions, sweep
from teachermodel.training.curves import summarize
from teachermodel.training.qtamer import QTamerConfig

teachermodel.configure(cpu_devices=os.cpu_count() or 1)  # before JAX starts

HERE = Path(__file__).parent
FIGURE = HERE / "figures" / "figure3.png"
AWARE_FIGURE = HERE / "figures" / "figure3_aware.png"
sys.path.insert(0, str(HERE))
import report  # noqa: E402


def fmt(mean, sd, digits=1):
    if np.isnan(mean):
        return "never"
    return f"{mean:.{digits}f} ± {0.0 if np.isnan(sd) else sd:.{digits}f}"


def table(summary: pd.DataFrame) -> list[str]:
    rows = [
        "| condition | auc | early (1-250) | final (last 100) | to 0 | n |",
        "|---|---|---|---|---|---|",
    ]
    for attribute in [None, *ATTRIBUTES]:
        part = (
            summary[summary["attribute"].isna()]
            if attribute is None
            else summary[summary["attribute"] == attribute].sort_values("value")
        )
        for r in part.itertuples():
            rows.append(
                f"| {r.condition} | {fmt(r.auc_mean, r.auc_sd)} | "
                f"{fmt(r.early_mean, r.early_sd)} | {fmt(r.final_mean, r.final_sd, 2)} | "
                f"{fmt(r.to_level_mean, r.to_level_sd, 0)} | {r.reached} |"
            )
    return rows


def claims(s: pd.DataFrame) -> list[str]:
    """Each claim of §4.3, its measured form, and whether it holds here."""
    by = s.set_index("condition")
    po, none = by.loc["perfect"], by.loc["none"]

    def series(attribute, column="auc_mean"):
        part = s[s["attribute"] == attribute].sort_values("value")
        return part["value"].to_numpy(), part[column].to_numpy()

    def monotone(attribute, increasing):
        _, auc = series(attribute)
        steps = np.diff(auc)
        return bool(np.all(steps > 0) if increasing else np.all(steps < 0))

    out = ["| claim (§4.3) | measured | here |", "|---|---|---|"]
    for attribute, increasing, words in [
        ("frequency", True, "lower frequency slows learning"),
        ("delay", False, "longer delay slows learning"),
        ("accuracy", True, "lower accuracy slows learning"),
    ]:
        values, auc = series(attribute)
        ok = monotone(attribute, increasing)
        shown = _pairs(values, auc)
        out.append(
            f"| {words} | auc by value ({shown}); perfect teacher {po.auc_mean:.1f} | "
            f"{'holds' if ok else 'differs'} (auc {'monotone' if ok else 'not monotone'}"
            f" in the value) |"
        )
    values, auc = series("strictness")
    _, final = series("strictness", "final_mean")
    _, reached = series("strictness", "reached")
    better = bool(np.all(po.auc_mean > auc + 3 * po.auc_sd))
    graded = bool(np.all(np.diff(auc) > 0))
    unable = bool(reached[0] == 0 and final[0] < none.final_mean)
    out.append(
        f"| the perfect teacher (strictness 1) is significantly better than any lower strictness"
        f" | auc {po.auc_mean:.1f} vs {_pairs(values, auc)} | {'holds' if better else 'differs'} |"
    )
    out.append(
        f"| less strict: performance deteriorates, finally the task is not learned | final "
        f"return by strictness {_pairs(values, final)} (no teacher {none.final_mean:.2f}); "
        f"seeds reaching an average of 0: "
        f"{', '.join(str(int(n)) for n in reached)} | {'holds' if unable else 'differs'} "
        f"(not learned){'' if graded else '; differs: no gradation, every strictness < 1 fails'} |"
    )
    values, auc = series("bias")
    _, final = series("bias", "final_mean")
    _, early = series("bias", "early_mean")
    _, final_sd = series("bias", "final_sd")
    middle = [i for i, v in enumerate(values) if 0.0 < v < 1.0]
    gap = abs(po.auc_mean - none.auc_mean)  # what the perfect teacher adds over no teacher
    little = bool(np.all(np.abs(auc[middle] - po.auc_mean) < 0.25 * gap))
    last = len(values) - 1
    hurt = bool(values[last] == 1.0 and final[last] < min(final[middle]) - 1.0)
    zero_ok = bool(values[0] == 0.0 and abs(auc[0] - po.auc_mean) < 0.25 * gap)
    out.append(
        f"| bias matters little ... | auc by bias {_pairs(values, auc)} (perfect teacher "
        f"{po.auc_mean:.1f}, no teacher {none.auc_mean:.1f}) | "
        f"{'holds' if little else 'differs'} for 0 < b < 1; "
        f"{'holds' if zero_ok else 'differs'} for b = 0 |"
    )
    out.append(
        f"| ... except b = 1, which hinders learning | final return b = 1: "
        f"{final[last]:.2f} ± {final_sd[last]:.2f} vs {_pairs(values[middle], final[middle], 2)}"
        f" | {'holds' if hurt else 'differs'} |"
    )
    below = values < 1.0  # b = 1's effect lasts; the claim is about the others
    spread_early, spread_final = np.std(early[below]), np.std(final[below])
    out.append(
        f"| early (first 250 episodes) bias varies the performance more | early return by bias "
        f"{_pairs(values, early)}; sd over b < 1: {spread_early:.1f} early vs "
        f"{spread_final:.1f} final | {'holds' if spread_early > spread_final else 'differs'} |"
    )
    return out


def _pairs(values, numbers, digits=1) -> str:
    return ", ".join(f"{v:g}: {x:.{digits}f}" for v, x in zip(values, numbers, strict=True))


def run_sweep(taxi: str, config: QTamerConfig, seeds: int, episodes: int, out: Path | None):
    """The Figure-3 sweep with ``config``: (curves, seconds)."""
    sw = sweep.Sweep(taxi, conditions.figure3(6), range(seeds), episodes, config)
    where = out if out is not None else Path(tempfile.mkdtemp(prefix="figure3-"))
    try:
        t0 = time.perf_counter()
        curves = pd.read_parquet(sweep.train_conditions(sw, where, resume=out is not None))
        return curves, time.perf_counter() - t0
    finally:
        if out is None:
            shutil.rmtree(where, ignore_errors=True)


COMPARED_ROWS = (
    "perfect",
    "none",
    "frequency=0.1",
    "delay=1.8",
    "delay=3",
    "strictness=0.8",
    "strictness=0",
    "bias=0",
    "bias=1",
    "accuracy=0.6",
)

VARIANTS = {  # the default with one choice changed
    "default (shaping)": QTamerConfig(),
    "action biasing": QTamerConfig(rule="biasing"),
    "control sharing": QTamerConfig(rule="sharing"),
    "teacher-aware": QTamerConfig(rule="aware"),
    "shaping, β 1": QTamerConfig(beta=1.0),
    "window kernel w 1": QTamerConfig(credit="window", window=1),
    "arrival step only (w 0)": QTamerConfig(credit="window", window=0),
}


def comparison(taxi: str, seeds: int, episodes: int, default: pd.DataFrame) -> list[str]:
    """The key conditions under other combination rules and credit kernels."""
    summaries = {}
    for name, config in VARIANTS.items():
        if config == QTamerConfig():
            summaries[name] = default
        else:
            curves, _ = run_sweep(taxi, config, seeds, episodes, None)
            summaries[name] = summarize(curves)
    rows = ["| condition | " + " | ".join(VARIANTS) + " |", "|---|" + "---|" * len(VARIANTS)]
    for condition in COMPARED_ROWS:
        cells = []
        for name in VARIANTS:
            r = summaries[name].set_index("condition").loc[condition]
            cells.append(f"{r.auc_mean:.1f} / {r.final_mean:.1f}")
        rows.append(f"| {condition} | " + " | ".join(cells) + " |")
    return rows


def beside(shaping: pd.DataFrame, aware: pd.DataFrame) -> list[str]:
    """Every condition under shaping and under the aware rule (mean ± sd over seeds)."""
    rows = [
        "| condition | shaping auc | aware auc | shaping final | aware final | "
        "to 0: shaping | to 0: aware |",
        "|---|---|---|---|---|---|---|",
    ]
    other = aware.set_index("condition")
    for r in shaping.itertuples():
        o = other.loc[r.condition]
        rows.append(
            f"| {r.condition} | {fmt(r.auc_mean, r.auc_sd)} | "
            f"{fmt(o.auc_mean, o.auc_sd)} | {fmt(r.final_mean, r.final_sd, 2)} | "
            f"{fmt(o.final_mean, o.final_sd, 2)} | {fmt(r.to_level_mean, r.to_level_sd, 0)}"
            f" ({r.reached}) | {fmt(o.to_level_mean, o.to_level_sd, 0)} ({o.reached}) |"
        )
    return rows


def main(argv=None) -> str:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="sweep directory (default: a temporary one)")
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--figure", default=str(FIGURE))
    parser.add_argument("--aware-figure", default=str(AWARE_FIGURE))
    parser.add_argument(
        "--compare",
        action="store_true",
        help="also run the grid under other rules and credit kernels",
    )
    parser.add_argument("--no-write", action="store_true")
    args = parser.parse_args(argv)

    taxi = envs.taxi_id()
    config = QTamerConfig()
    out = None if args.out is None else Path(args.out)
    curves, seconds = run_sweep(taxi, config, args.seeds, args.episodes, out)
    Path(args.figure).parent.mkdir(parents=True, exist_ok=True)
    png = Path(
        plots.learning_curves(
            curves,
            args.figure,
            title=f"Q-TAMER on {taxi}: one attribute changed from the perfect teacher "
            f"({args.seeds} seeds, mean ± sd)",
        )
    )
    summary = summarize(curves, level=0.0, window=100)
    credit = (
        "the teacher's delay distribution"
        if config.credit == "delay"
        else f"a uniform window of {config.window + 1} steps"
    )
    grid = ", ".join(f"{a} {list(v)}" for a, v in conditions.FIGURE3_VALUES.items())
    lines = [
        f"`teachermodel sweep --figure3`: {taxi}, 27 conditions × "
        f"{args.seeds} seeds × {args.episodes} episodes, {int(curves['steps'].sum()):,} "
        f"agent-steps in {seconds:.1f} s. Q-TAMER defaults: {config.rule}, β "
        f"{config.beta:g}, H step {config.h_alpha:g}, credit by {credit}, α {config.alpha:g}, "
        f"γ {config.gamma:g}, ε {config.epsilon:g}. Grid: {grid} (delays in seconds, "
        f"log-normal σ {conditions.FIGURE3_DELAY_SHAPE}; steps of 1.2 s).",
        "",
        f"![Figure 3]({png.relative_to(HERE) if png.is_relative_to(HERE) else png})",
        "",
        "Per condition, mean ± sd over seeds (returns are the env's, exploration included):",
        "",
        *table(summary),
        "",
        "The paper's claims:",
        "",
        *claims(summary),
    ]
    aware_config = QTamerConfig(rule="aware")
    aware_curves, aware_seconds = run_sweep(taxi, aware_config, args.seeds, args.episodes, None)
    aware_png = Path(
        plots.learning_curves(
            aware_curves,
            args.aware_figure,
            title=f"Teacher-aware Q-TAMER on {taxi}: one attribute changed from the perfect "
            f"teacher ({args.seeds} seeds, mean ± sd)",
        )
    )
    aware_summary = summarize(aware_curves, level=0.0, window=100)
    shown = aware_png.relative_to(HERE) if aware_png.is_relative_to(HERE) else aware_png
    lines += [
        "",
        "### With the teacher-aware rule beside shaping",
        "",
        f"The same grid with `--rule aware` (β {aware_config.aware_beta:g}; the agent "
        "believes in each condition's own teacher: credit by its delay distribution, "
        "meaning by its outcome probabilities), "
        f"{int(aware_curves['steps'].sum()):,} agent-steps in {aware_seconds:.1f} s:",
        "",
        f"![Figure 3, teacher-aware]({shown})",
        "",
        "auc / final / to 0 (seeds reaching it), mean ± sd over seeds:",
        "",
        *beside(summary, aware_summary),
    ]
    if args.compare:
        lines += [
            "",
            "Other rules and credit kernels on the same grid (auc / final, mean over seeds):",
            "",
            *comparison(taxi, args.seeds, args.episodes, summary),
        ]
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.no_write:
        report.write_section("Figure 3: Q-TAMER with one-attribute teachers", text)
        print(f"wrote its section of {report.RESULTS}")
    return text


if __name__ == "__main__":
    main(sys.argv[1:])
