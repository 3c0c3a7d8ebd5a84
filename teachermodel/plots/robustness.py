"""Figures of a robustness run (`teachermodel.training.robustness`): each draws one PNG from tables
the library computed (`teachermodel.training.outcomes`) and returns its path
(`plots.save_figure`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from teachermodel.plots import style

__all__ = ["attributes", "curves", "distribution", "failure"]


def distribution(
    table: pd.DataFrame, baselines: pd.DataFrame, level: float, path, *, title: str | None = None
) -> Path:
    """Histogram of the teachers' final return per rule, with the perfect teacher's and no
    teacher's mean final return and the failure level as vertical lines."""
    rules = list(dict.fromkeys(table["rule"]))
    fig, axes = _per_rule(rules)
    lo = min(table["final"].min(), baselines["final"].min())
    hi = max(table["final"].max(), baselines["final"].max())
    edges = np.linspace(lo, hi if hi > lo else lo + 1, 31)
    none = baselines.loc[baselines["condition"] == "none", "final"].mean()
    for ax, rule in zip(axes[0], rules, strict=True):
        part = table[table["rule"] == rule]
        ax.hist(part["final"], bins=edges, color="tab:blue", alpha=0.8)
        perfect = baselines.loc[
            (baselines["condition"] == "perfect") & (baselines["rule"] == rule), "final"
        ].mean()
        ax.axvline(perfect, color=style.PERFECT_COLOR, label="perfect teacher")
        ax.axvline(none, color=style.NONE_COLOR, ls="--", label="no teacher")
        ax.axvline(level, color="tab:orange", ls=":", label="failure level")
        ax.set_title(f"{rule}: {part['failed'].mean():.0%} fail")
        ax.set_xlabel("final return")
    axes[0][0].set_ylabel("teachers")
    # a fixed place: loc="best" searches the bars, which can take seconds (and warns)
    axes[0][-1].legend(fontsize=7, loc="upper left")
    return _save(fig, path, title)


def curves(table: pd.DataFrame, path, *, window: int = 50, title: str | None = None) -> Path:
    """Learning curves per rule (one panel each): the kept teachers' mean moving-average
    return with its 10–90% range over teachers, the perfect teacher under that rule and no
    teacher (``curves.parquet`` of a robustness run)."""
    from teachermodel.training.curves import moving_average

    # per rule: the rules' runs share their seeds (common random numbers)
    avg = pd.concat(
        [moving_average(part, window) for _, part in table.groupby("rule", sort=False)],
        ignore_index=True,
    )
    rules = list(dict.fromkeys(avg["rule"]))
    fig, axes = _per_rule(rules)
    none = avg[avg["condition"] == "none"].groupby("episode")["average"].mean()
    for ax, rule in zip(axes[0], rules, strict=True):
        part = avg[(avg["rule"] == rule) & (avg["condition"] == "teacher")]
        wide = part.pivot_table(index="episode", columns="teacher", values="average")
        x = wide.index.to_numpy() + 1
        ax.plot(x, wide.mean(axis=1), color="tab:blue", label="teachers (mean)")
        ax.fill_between(
            x,
            wide.quantile(0.1, axis=1),
            wide.quantile(0.9, axis=1),
            color="tab:blue",
            alpha=0.2,
            lw=0,
            label="teachers 10–90%",
        )
        perfect = avg[(avg["rule"] == rule) & (avg["condition"] == "perfect")]
        ax.plot(
            perfect.groupby("episode")["average"].mean(),
            color=style.PERFECT_COLOR,
            label="perfect teacher",
        )
        ax.plot(none, color=style.NONE_COLOR, ls="--", label="no teacher")
        ax.set_title(rule)
        ax.set_xlabel("episode")
        ax.set_ylim(max(ax.get_ylim()[0], -300.0), ax.get_ylim()[1])
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(f"return, mean of last {window} episodes")
    axes[0][-1].legend(fontsize=7, loc="lower right")
    return _save(fig, path, title)


def attributes(bins: pd.DataFrame, path, *, title: str | None = None) -> Path:
    """Final return (mean, 95% interval) and the share failed (Wilson 95%) against each
    attribute's quantile bins (`teachermodel.training.outcomes.binned`), one line per rule."""
    plt = style.pyplot()
    names = list(dict.fromkeys(bins["attribute"]))
    fig, axes = plt.subplots(
        2, len(names), figsize=(3.0 * len(names), 5.2), squeeze=False, sharey="row"
    )
    for j, name in enumerate(names):
        for rule, part in bins[bins["attribute"] == name].groupby("rule", sort=False):
            x = part["middle"].to_numpy()
            for i, (col, lo, hi) in enumerate(
                (("mean", "mean_lo", "mean_hi"), ("failed", "failed_lo", "failed_hi"))
            ):
                y = part[col].to_numpy()
                err = np.abs(np.vstack([y - part[lo].to_numpy(), part[hi].to_numpy() - y]))
                axes[i][j].errorbar(
                    x, y, yerr=np.nan_to_num(err), marker="o", ms=3, capsize=2, label=rule
                )
        axes[1][j].set_xlabel(name)
    axes[0][0].set_ylabel("final return")
    axes[1][0].set_ylabel("share failed")
    axes[0][-1].legend(fontsize=7, loc="upper right")
    return _save(fig, path, title)


def failure(coefficients: pd.DataFrame, path, *, title: str | None = None) -> Path:
    """Logistic-regression coefficients of failure per standardised attribute with 95%
    intervals (`teachermodel.training.outcomes.explain`), one marker per rule; an empty table
    (nothing to explain) gives a figure that says so."""
    plt = style.pyplot()
    fig, ax = plt.subplots(figsize=(5.2, 3.2))
    if coefficients.empty:
        ax.text(
            0.5,
            0.5,
            "no logistic regression (no failures, all failures,\nor the fit failed: see report.md)",
            ha="center",
            va="center",
        )
        ax.set_axis_off()
    else:
        names = list(dict.fromkeys(coefficients["attribute"]))
        rules = list(dict.fromkeys(coefficients["rule"]))
        for k, rule in enumerate(rules):
            part = coefficients[coefficients["rule"] == rule].set_index("attribute")
            part = part.reindex(names)
            y = np.arange(len(names)) + (k - (len(rules) - 1) / 2) * 0.15
            ax.errorbar(
                part["coef"],
                y,
                xerr=np.abs(np.vstack([part["coef"] - part["lo"], part["hi"] - part["coef"]])),
                fmt="o",
                capsize=2,
                label=rule,
            )
        ax.axvline(0, color="grey", lw=0.8)
        ax.set_yticks(np.arange(len(names)), names)
        ax.set_xlabel("log odds of failing per sd (95% interval)")
        ax.legend(fontsize=7, loc="lower right")
    if title:
        ax.set_title(title, fontsize=9)
    return _save(fig, path, None)


def _per_rule(rules: list[str]):
    """A figure of one panel per rule, side by side, sharing the y axis."""
    return style.pyplot().subplots(
        1, len(rules), figsize=(4.2 * len(rules), 3.4), squeeze=False, sharey=True
    )


def _save(fig, path, title: str | None) -> Path:
    """``title`` above the panels (if any), a tight layout, the PNG written atomically."""
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return style.save_figure(fig, path)
