"""Q-TAMER learning curves from tidy sweep curves (`teachermodel.training.sweep`), the paper's
Figure 3 when given its grid."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from teachermodel.plots.style import BASE_COLOR, NONE_COLOR, PERFECT_COLOR, pyplot, save_figure

__all__ = ["learning_curves"]


def _band(ax, frame: pd.DataFrame, label: str, color, **line) -> None:
    """Mean over seeds of the moving average, with a band of ± one sd over seeds."""
    table = frame.pivot(index="episode", columns="seed", values="average")
    mean = table.mean(axis=1)
    sd = table.std(axis=1, ddof=1) if table.shape[1] > 1 else mean * 0.0
    x = table.index.to_numpy() + 1
    ax.plot(x, mean.to_numpy(), color=color, label=label, lw=1.4, **line)
    ax.fill_between(
        x, (mean - sd).to_numpy(), (mean + sd).to_numpy(), color=color, alpha=0.15, lw=0
    )


def learning_curves(
    curves: pd.DataFrame, path: str | Path, *, window: int = 100, title: str | None = None
) -> Path:
    """Learning curves: per episode the return averaged over the last ``window`` episodes,
    mean over seeds with a ± 1 sd band.

    With an ``attribute`` column (a sweep): one panel per attribute varied, a colour per
    value, and in every panel the conditions that vary no attribute: the perfect teacher
    (condition ``"perfect"``) in red, the no-teacher baseline (``"none"``) dashed grey, any
    other (an attribute sweep's ``"base"`` teacher) dotted black. Without attributes: one
    panel, one line per condition. Returns ``path``.
    """
    import matplotlib

    from teachermodel.attributes import ATTRIBUTES
    from teachermodel.training.curves import moving_average

    plt = pyplot()
    avg = moving_average(curves, window)
    # (`unique` first: iterating a column of Arrow strings is slow, ≈ 2.5 µs a row)
    attributes = [a for a in ATTRIBUTES if a in set(avg["attribute"].dropna().unique())]
    baselines = [c for c in ("perfect", "none") if c in set(avg["condition"].unique())]
    if attributes:
        baselines += [
            c for c in avg.loc[avg["attribute"].isna(), "condition"].unique() if c not in baselines
        ]
        n = len(attributes)
        cols = min(n, 3)
        rows = int(np.ceil(n / cols))
        fig, axes = plt.subplots(
            rows, cols, figsize=(4.6 * cols, 3.6 * rows), squeeze=False, sharey=True
        )
        for ax in axes.ravel()[n:]:
            ax.set_visible(False)
        for ax, attribute in zip(axes.ravel(), attributes, strict=False):
            part = avg[avg["attribute"] == attribute]
            values = sorted(part["value"].unique())
            colors = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.9, len(values)))
            for value, color in zip(values, colors, strict=True):
                _band(ax, part[part["value"] == value], f"{value:g}", color)
            _baselines(ax, avg, baselines)
            ax.set_title(f"{attribute} (s)" if attribute == "delay" else attribute)
            ax.legend(fontsize=7, loc="lower right", ncol=2)
        for ax in axes[:, 0]:
            ax.set_ylabel(f"return, mean of last {window} episodes")
        for ax in axes.ravel()[:n]:
            ax.set_xlabel("episode")
            ax.grid(alpha=0.3)
    else:
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        others = [c for c in avg["condition"].unique() if c not in baselines]
        colors = matplotlib.colormaps["tab10"](np.arange(len(others)) % 10)
        for condition, color in zip(others, colors, strict=True):
            _band(ax, avg[avg["condition"] == condition], condition, color)
        _baselines(ax, avg, baselines)
        ax.set_xlabel("episode")
        ax.set_ylabel(f"return, mean of last {window} episodes")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower right")
    for ax in fig.axes:  # the first episodes go far lower; the differences are above
        low = max(ax.get_ylim()[0], -300.0)
        ax.set_ylim(low, ax.get_ylim()[1])
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def _baselines(ax, avg: pd.DataFrame, baselines: list[str]) -> None:
    for name in baselines:
        frame = avg[avg["condition"] == name]
        if name == "perfect":
            _band(ax, frame, "perfect teacher", PERFECT_COLOR)
        elif name == "none":
            _band(ax, frame, "no teacher", NONE_COLOR, ls="--")
        else:
            _band(ax, frame, name, BASE_COLOR, ls=":")
