"""The robustness report: tidy tables, ``report.md`` and three figures from the runs.

:func:`write` turns the `teachermodel.training.robustness.Outcome` of a run into files: the
tables atomically (`teachermodel.outputs.write_table`), then the figures
(`teachermodel.plots.robustness`), then ``report.md``; :func:`summarize` is the per-rule table
the report, the CLI and the notebook show.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from teachermodel.attributes import ATTRIBUTES
from teachermodel.outputs import write_table, write_text
from teachermodel.training import outcomes

__all__ = ["summarize", "write"]


def summarize(table: pd.DataFrame, baselines: pd.DataFrame) -> pd.DataFrame:
    """Per rule: teachers, share failed (95% Wilson interval), median and 5–95% range of the
    final return, median AUC, the share that reaches the level, and the baselines' mean
    final return (perfect teacher under that rule; no teacher)."""
    none = baselines.loc[baselines["condition"] == "none", "final"].mean()
    rows = []
    for rule, part in table.groupby("rule", sort=False):
        fail, lo, hi = outcomes.share(part["failed"])
        perfect = baselines.loc[
            (baselines["condition"] == "perfect") & (baselines["rule"] == rule), "final"
        ].mean()
        final = part["final"].to_numpy(dtype=float)
        rows.append(
            {
                "rule": rule,
                "teachers": len(part),
                "failed": fail,
                "failed_lo": lo,
                "failed_hi": hi,
                "final_median": float(np.median(final)),
                "final_p05": float(np.quantile(final, 0.05)),
                "final_p95": float(np.quantile(final, 0.95)),
                "auc_median": float(part["auc"].median()),
                "reached": float(part["episodes_to_level"].notna().mean()),
                "perfect_final": float(perfect),
                "none_final": float(none),
            }
        )
    return pd.DataFrame(rows)


def write(out: Path, plan, outcome) -> dict[str, Path]:
    """Write the tables (``teachers.parquet``, ``references.parquet``: the baselines, the
    file and its key keep their old name; ``curves.parquet``, ``summary.csv``,
    ``failure.csv``, ``attributes.csv``), figures and ``report.md`` of one robustness run
    (`teachermodel.training.robustness.Outcome`) into ``out``; returns the paths by name."""
    from teachermodel.plots import robustness

    out = Path(out)
    table, baselines, curves, level = outcome

    paths = {
        "teachers": write_table(table, out / "teachers.parquet"),
        "references": write_table(baselines, out / "references.parquet"),
        "curves": write_table(curves, out / "curves.parquet"),
    }
    summary = summarize(table, baselines)
    paths["summary"] = write_table(summary, out / "summary.csv")
    coefficients, notes = outcomes.explain(table)
    paths["failure"] = write_table(coefficients, out / "failure.csv")
    bins = pd.concat([outcomes.binned(table, a) for a in ATTRIBUTES], ignore_index=True)
    paths["bins"] = write_table(bins, out / "attributes.csv")
    title = f"{plan.env_id}, {plan.teachers} teachers, {plan.episodes} episodes"
    paths["outcomes.png"] = robustness.distribution(
        table, baselines, level, out / "outcomes.png", title=title
    )
    paths["curves.png"] = robustness.curves(curves, out / "curves.png", title=title)
    paths["attributes.png"] = robustness.attributes(bins, out / "attributes.png", title=title)
    paths["failure.png"] = robustness.failure(coefficients, out / "failure.png", title=title)
    text = markdown(plan, summary, coefficients, notes, bins, level)
    paths["report"] = write_text(out / "report.md", text)
    return paths


def markdown(
    plan,
    summary: pd.DataFrame,
    coefficients: pd.DataFrame,
    notes: list[str],
    bins: pd.DataFrame,
    level: float,
) -> str:
    """The text of ``report.md``."""
    who = "fitted participants" if plan.participants else "new people from the population"
    lines = [
        f"# Robustness of Q-TAMER on {plan.env_id}",
        "",
        f"{plan.teachers} teachers ({who}, seed {plan.seed}) × {plan.episodes} episodes, "
        f"rules {', '.join(plan.rules)}"
        + (f" (the aware rule believes in: {plan.belief})" if "aware" in plan.rules else "")
        + f"; baselines: the perfect teacher and no teacher on {plan.baselines} seeds.",
        "",
        f"**Failed**: final return (mean of the last {plan.window} episodes) below "
        f"{level:.2f} = the no-teacher mean final return less twice its sd over the "
        "baseline seeds. **Episodes to level**: the first episode whose "
        f"{plan.window}-episode average reaches {level:.2f}.",
        "",
        "| rule | teachers | failed (95% interval) | final median [5%, 95%] | AUC median | "
        "reach the level | perfect teacher final | no teacher final |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in summary.itertuples():
        lines.append(
            f"| {r.rule} | {r.teachers} | {r.failed:.1%} [{r.failed_lo:.1%}, "
            f"{r.failed_hi:.1%}] | {r.final_median:.2f} [{r.final_p05:.2f}, "
            f"{r.final_p95:.2f}] | {r.auc_median:.2f} | {r.reached:.1%} | "
            f"{r.perfect_final:.2f} | {r.none_final:.2f} |"
        )
    lines += [
        "",
        "## What explains failure",
        "",
        "Logistic regression of failed on the five attributes, each standardised "
        "(coefficient: log odds of failing per sd; 95% interval).",
        "",
    ]
    if len(coefficients):
        lines += ["| rule | attribute | coef [95%] | odds ratio | p |", "|---|---|---|---|---|"]
        for r in coefficients.itertuples():
            lines.append(
                f"| {r.rule} | {r.attribute} | {r.coef:+.2f} [{r.lo:+.2f}, "
                f"{r.hi:+.2f}] | {r.odds_ratio:.2f} | {r.p:.3g} |"
            )
        for rule, part in coefficients.groupby("rule", sort=False):
            top = part.loc[part["coef"].abs().idxmax()]
            lines.append(
                f"\n{rule}: the attribute that matters most is **{top['attribute']}** "
                f"(odds ratio {top['odds_ratio']:.2f} per sd)."
            )
    lines += [f"- {n}" for n in notes]
    lines += [
        "",
        "## Outcome by attribute (quantile bins)",
        "",
        "| rule | attribute | bin | n | final mean [95%] | failed [95%] |",
        "|---|---|---|---|---|---|",
    ]
    for r in bins.itertuples():
        lines.append(
            f"| {r.rule} | {r.attribute} | {r.lo:.3g}–{r.hi:.3g} | {r.n} | "
            f"{r.mean:.2f} [{r.mean_lo:.2f}, {r.mean_hi:.2f}] | {r.failed:.0%} "
            f"[{r.failed_lo:.0%}, {r.failed_hi:.0%}] |"
        )
    lines += [
        "",
        "Figures: `outcomes.png`, `curves.png` (learning curves per rule), "
        "`attributes.png`, `failure.png`. Tables: "
        "`teachers.parquet` (one row per teacher and rule), `references.parquet` (the baselines), "
        f"`curves.parquet` (the baselines and the first {plan.curves} teachers), "
        "`summary.csv`, `failure.csv`, `attributes.csv`.",
    ]
    return "\n".join(lines) + "\n"
