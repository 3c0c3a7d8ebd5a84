"""Figures of the fitted attributes per participant (PNG), against the §4a extraction, the
truth of a simulated study and the self-reports: `forest` (posterior mean and 90% interval of
the five attributes per participant, one panel per attribute) and `figure5` (the paper's
Figure 5: extracted, fitted and self-reported values per attribute, blob area ∝ participants
within 0.01).  Each draws one figure from library tables (`teachermodel.analysis.summary`,
ArviZ equal-tailed intervals, and `teachermodel.study.extract`), writes it atomically to
``path`` (`plots.save_figure`) and returns the path.  Every attribute panel marks the perfect
teacher's value (`teachermodel.attributes.PERFECT_TEACHER`) with a black line.  A fit's
predictive check is `teachermodel.plots.predictive`, its self-reports against the fitted
values `teachermodel.plots.selfreports`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from teachermodel.attributes import ATTRIBUTES, PERFECT_TEACHER
from teachermodel.plots.style import UNITS, pyplot, save_figure

__all__ = ["figure5", "forest"]

_PERFECT_STYLE = dict(color="black", lw=1.2, zorder=1)


def _rows(table: pd.DataFrame) -> pd.DataFrame:
    return table.set_index("participant")


def forest(
    summaries,
    path,
    *,
    extracted: pd.DataFrame | None = None,
    truth: pd.DataFrame | None = None,
    title: str | None = None,
) -> Path:
    """Posterior mean (dot) and 90% interval (line) of each participant's five attributes,
    one panel per attribute, the perfect teacher as a black vertical line.

    Parameters
    ----------
    summaries
        A `teachermodel.analysis.summary.participants` table, or ``{fit name: table}`` to show
        several fits side by side (one colour each).  Its ``population`` and
        ``new_participant`` rows are drawn below the participants.
    extracted
        Optional `teachermodel.study.extract.extract` table (§4a point values, grey crosses).
    truth
        Optional true attributes (a simulated study's ``truth.csv``; red diamonds).
    """
    plt = pyplot()
    if isinstance(summaries, pd.DataFrame):
        summaries = {"posterior": summaries}
    summaries = {name: _rows(t) for name, t in summaries.items()}
    order = list(next(iter(summaries.values())).index)
    people = [p for p in order if p not in ("population", "new_participant")]
    labels = people + [p for p in ("population", "new_participant") if p in order]
    y = {p: i for i, p in enumerate(labels)}
    y.update({p: y[p] + 0.8 for p in ("population", "new_participant") if p in y})
    colors = plt.get_cmap("tab10")(np.arange(len(summaries)))
    offsets = np.linspace(-0.18, 0.18, len(summaries)) if len(summaries) > 1 else [0.0]

    fig, axes = plt.subplots(
        1, len(ATTRIBUTES), figsize=(15, 0.26 * len(labels) + 2.4), sharey=True
    )
    for ax, a in zip(axes, ATTRIBUTES, strict=True):
        ax.axvline(getattr(PERFECT_TEACHER, a), **_PERFECT_STYLE, label="perfect teacher")
        for (name, table), color, dy in zip(summaries.items(), colors, offsets, strict=True):
            rows = [p for p in labels if p in table.index]
            ys = np.array([y[p] for p in rows]) + dy
            ax.hlines(
                ys,
                table.loc[rows, f"{a}_lo"],
                table.loc[rows, f"{a}_hi"],
                color=color,
                lw=1.6,
                label=f"{name}: mean, 90% interval",
            )
            ax.plot(table.loc[rows, a], ys, "o", color=color, ms=4)
        for frame, style, label in (
            (extracted, dict(marker="x", color="0.35", ms=5), "§4a extracted"),
            (truth, dict(marker="D", color="tab:red", ms=4, mfc="none"), "true value (simulation)"),
        ):
            if frame is None:
                continue
            frame = _rows(frame)
            rows = [p for p in people if p in frame.index]
            ax.plot(frame.loc[rows, a], [y[p] for p in rows], ls="none", label=label, **style)
        ax.set_title(a)
        ax.set_xlabel(UNITS[a])
        ax.grid(axis="x", alpha=0.3)
        if len(people) < len(labels):
            ax.axhline(len(people) - 0.1, color="0.6", lw=0.8, ls=":")
    axes[0].set_yticks([y[p] for p in labels], labels, fontsize=8)
    axes[0].set_ylim(max(y.values()) + 0.8, -0.8)
    axes[0].set_ylabel("participant")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=len(names), fontsize=9, frameon=False)
    fig.suptitle(
        title or "Fitted attributes per participant (posterior mean and 90% equal-tailed interval)",
        fontsize=12,
    )
    fig.tight_layout(rect=(0, 0.06, 1, 0.97))
    return save_figure(fig, path)


def _blobs(ax, values, y, color, label, scale=28.0):
    """Values rounded to 0.01, one blob per distinct value with area ∝ its count."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    rounded, counts = np.unique(np.round(values, 2), return_counts=True)
    ax.scatter(
        rounded,
        np.full(rounded.shape, y),
        s=scale * counts,
        color=color,
        alpha=0.6,
        edgecolor="black",
        lw=0.4,
        label=label,
        zorder=2,
    )


def figure5(
    extracted: pd.DataFrame,
    fitted: pd.DataFrame | None = None,
    reports: pd.DataFrame | None = None,
    path=None,
    *,
    title=None,
) -> Path:
    """The paper's Figure 5: per attribute the §4a extracted values, the fitted posterior
    means and the self-reported values of the participants as blobs whose area is the
    number of participants with that value (within 0.01); the perfect teacher as a black
    vertical line.

    Parameters
    ----------
    extracted
        `teachermodel.study.extract.extract` table.
    fitted
        `teachermodel.analysis.summary.participants` table (its population rows are ignored).
    reports
        The study's ``self_reports`` table.
    path
        The PNG to write.
    """
    if path is None:
        raise TypeError("figure5() needs a path")
    plt = pyplot()
    groups = [
        ("extracted (§4a)", extracted, "tab:blue"),
        ("fitted (posterior mean)", fitted, "tab:orange"),
        ("self-reported", reports, "tab:green"),
    ]
    groups = [
        (n, _rows(f).drop(index=["population", "new_participant"], errors="ignore"), c)
        for n, f, c in groups
        if f is not None
    ]
    fig, axes = plt.subplots(len(ATTRIBUTES), 1, figsize=(9, 2.0 * len(ATTRIBUTES) + 1.2))
    for ax, a in zip(axes, ATTRIBUTES, strict=True):
        ax.axvline(getattr(PERFECT_TEACHER, a), **_PERFECT_STYLE)
        for k, (name, frame, color) in enumerate(groups):
            _blobs(ax, frame[a], len(groups) - 1 - k, color, name)
        ax.set_yticks(range(len(groups)), [n for n, _, _ in groups][::-1], fontsize=8)
        ax.set_ylim(-0.7, len(groups) - 0.3)
        ax.set_title(a, loc="left", fontsize=10)
        ax.set_xlabel(UNITS[a], fontsize=8)
        ax.grid(axis="x", alpha=0.3)
        if a != "delay":
            ax.set_xlim(-0.03, 1.03)
        else:
            ax.set_xlim(left=-0.05)
    n = max(len(f) for _, f, _ in groups)
    from matplotlib.lines import Line2D

    sizes = [1, 5, 10] if n >= 10 else [1, 2]
    handles = [
        Line2D(
            [], [], ls="none", marker="o", ms=np.sqrt(28.0 * s), color="0.6", alpha=0.6, mec="black"
        )
        for s in sizes
    ]
    handles.append(Line2D([], [], **_PERFECT_STYLE))
    fig.legend(
        handles,
        [f"{s} participant{'s' * (s > 1)}" for s in sizes] + ["perfect teacher"],
        loc="lower center",
        ncol=len(handles),
        frameon=False,
        fontsize=9,
        labelspacing=1.5,
        borderpad=1.0,
    )
    fig.suptitle(
        title
        or f"Extracted, fitted and self-reported attributes ({n} participants;"
        " blob area = participants within 0.01)",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0.05, 1, 0.98))
    return save_figure(fig, path)
