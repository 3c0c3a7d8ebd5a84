"""Figures of the fitted attributes (PNG): per participant against the §4a extraction, the
truth of a simulated study, the data (posterior predictive checks) and the self-reports.
Each function draws one figure from library objects (a posterior `xarray.DataTree`, the
tables of `teachermodel.study.extract` and `teachermodel.analysis.summary`), writes it atomically to
``path`` (`plots.save_figure`) and returns the path.  Nothing here computes what the library
does not already give: intervals come from `teachermodel.analysis.summary` (ArviZ equal-tailed
intervals), link functions from `teachermodel.model.teacher_v2`.

==========================  ===================================================================
function                    what it shows
==========================  ===================================================================
`forest`                    posterior mean and 90% interval of the five attributes per
                            participant, one panel per attribute, the perfect oracle marked
`figure5`                   the paper's Figure 5: extracted (§4a), fitted and self-reported
                            values per attribute, blob area ∝ participants within 0.01
`ppc`                       posterior (or prior) predictive check of the §4a statistics per
                            participant
`calibration`               self-report vs fitted value with the calibrated model's median
                            report ``link⁻¹(α + β·θ)``
==========================  ===================================================================
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from teachermodel.attributes import ATTRIBUTES
from teachermodel.model.posterior import SAMPLE_DIMS
from teachermodel.plots.style import fit_label, pyplot, save_figure

__all__ = ["PERFECT_ORACLE", "UNITS", "calibration", "figure5", "forest", "ppc"]

PERFECT_ORACLE = {"frequency": 1.0, "delay": 0.0, "strictness": 1.0, "bias": 0.5, "accuracy": 1.0}
"""The perfect oracle's attributes (docs/model.md §2): every attribute panel's reference."""

UNITS = {
    "frequency": "responses per action",
    "delay": "mean delay (s)",
    "strictness": "rank threshold (1 = optimal only)",
    "bias": "0 negative … 0.5 none … 1 positive",
    "accuracy": "P(intended sign)",
}
"""Axis units of the five attributes (natural scale)."""

_SHORT_UNITS = {
    "frequency": "per action",
    "delay": "s",
    "strictness": "rank",
    "bias": "0 … 1",
    "accuracy": "probability",
}
_KIND = {"posterior_predictive": "posterior predictive", "prior_predictive": "prior predictive"}
_ORACLE_STYLE = dict(color="black", lw=1.2, zorder=1)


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
    one panel per attribute, the perfect oracle as a black vertical line.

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
        ax.axvline(PERFECT_ORACLE[a], **_ORACLE_STYLE, label="perfect oracle")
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
    number of participants with that value (within 0.01); the perfect oracle as a black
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
        ax.axvline(PERFECT_ORACLE[a], **_ORACLE_STYLE)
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
    handles.append(Line2D([], [], **_ORACLE_STYLE))
    fig.legend(
        handles,
        [f"{s} participant{'s' * (s > 1)}" for s in sizes] + ["perfect oracle"],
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


# ---- posterior predictive checks --------------------------------------------------------


def ppc(tree, path, *, group: str = "posterior_predictive") -> Path:
    """Posterior predictive check of the §4a statistics: per participant the observed
    statistic (black dot) against the mean (blue dot) and the 50% and 90% equal-tailed
    intervals of the same statistic on presses simulated from posterior draws
    (``posterior_predictive`` vs ``observed_data``; ``group="prior_predictive"``: the prior
    predictive check).  Observed values outside the intervals for many participants point at
    a misfit of the feedback process (or at the §4a statistics' known flaws).

    A simulated statistic can be undefined (NaN: e.g. strictness when a simulated teacher
    gave no −1); intervals are over the defined draws (the file's draws, not a fit).
    """
    plt = pyplot()
    predictive = tree[group].to_dataset()
    observed = tree["observed_data"].to_dataset()
    variables = [a for a in ATTRIBUTES if a in predictive.data_vars]
    people = [str(p) for p in predictive["participant"].values]
    x = np.arange(len(people))
    height = 1.9 * len(variables) + 1.6
    fig, axes = plt.subplots(
        len(variables),
        1,
        sharex=True,
        squeeze=False,
        figsize=(max(9.0, 0.42 * len(people) + 3), height),
    )
    for ax, a in zip(axes[:, 0], variables, strict=True):
        draws = predictive[a].transpose(*SAMPLE_DIMS, "participant").values
        draws = draws.reshape(-1, len(people))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a participant with no defined draw
            q = np.nanquantile(draws, [0.05, 0.25, 0.75, 0.95], axis=0)
            mean = np.nanmean(draws, axis=0)
        ax.vlines(
            x, q[0], q[3], color="tab:blue", alpha=0.35, lw=4, label=f"{_KIND[group]} 90% interval"
        )
        ax.vlines(x, q[1], q[2], color="tab:blue", lw=4, label=f"{_KIND[group]} 50% interval")
        ax.plot(x, mean, "o", color="tab:blue", ms=5, label=f"{_KIND[group]} mean")
        ax.plot(
            x,
            observed[a].sel(participant=predictive["participant"]).values,
            "o",
            color="black",
            ms=4,
            zorder=3,
            label="observed (§4a of the study's presses)",
        )
        ax.set_ylabel(f"{a}\n({_SHORT_UNITS[a]})", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes[-1, 0].set_xticks(x, people, rotation=90 if len(people) > 8 else 0, fontsize=7)
    axes[-1, 0].set_xlabel("participant")
    handles, names = axes[0, 0].get_legend_handles_labels()
    order = [3, 2, 1, 0]
    axes[0, 0].legend(
        [handles[i] for i in order],
        [names[i] for i in order],
        fontsize=8,
        ncol=4,
        loc="lower left",
        bbox_to_anchor=(0, 1.0),
        frameon=False,
    )
    n = predictive.sizes["chain"] * predictive.sizes["draw"]
    fig.suptitle(
        f"{_KIND[group].capitalize()} check of the §4a statistics ({n} simulated "
        f"studies)\n{fit_label(tree)}",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.25 / height))
    return save_figure(fig, path)


# ---- self-reports -----------------------------------------------------------------------


def calibration(tree, path, *, summary: pd.DataFrame | None = None) -> Path:
    """Self-reported against fitted values, one panel per attribute: each participant's
    report at their posterior mean (with its 90% interval), reports at a slider bound
    (censored in the model) as open triangles; the calibrated model's median report
    ``link⁻¹(α + β·θ)`` (posterior mean curve and 90% band) and the identity line of perfect
    self-knowledge.

    ``tree`` must be a ``calibrated`` fit (it has ``report_alpha``/``report_beta``);
    ``summary`` is its `teachermodel.analysis.summary.participants` table (computed when None).
    """
    import jax.numpy as jnp

    from teachermodel import runtime
    from teachermodel.analysis import summary as summaries
    from teachermodel.errors import StudyError
    from teachermodel.model.teacher_v2 import report_link, to_natural

    runtime.ensure_configured()
    post = tree["posterior"]
    if "report_beta" not in post.data_vars:
        raise StudyError(
            "the calibration figure needs a calibrated fit (--prior calibrated); "
            f"this one is '{tree.attrs.get('prior_mode')}'"
        )
    plt = pyplot()
    table = _rows(summaries.participants(tree) if summary is None else summary)
    config = summaries.model_config(tree)
    reports = tree["observed_data"]["self_report"].sel(attribute=list(ATTRIBUTES))
    people = [str(p) for p in reports["participant"].values]
    fitted = table.loc[people]
    flat = {
        k: post[k]
        .sel(attribute=list(ATTRIBUTES))
        .stack(sample=SAMPLE_DIMS)
        .transpose("sample", "attribute")
        .values
        for k in ("report_alpha", "report_beta")
    }
    beta_mean = flat["report_beta"].mean(0)
    beta_lo, beta_hi = np.quantile(flat["report_beta"], [0.05, 0.95], axis=0)

    fig, axes = plt.subplots(1, len(ATTRIBUTES), figsize=(18, 4.6))
    for k, (ax, a) in enumerate(zip(axes, ATTRIBUTES, strict=True)):
        x, r = fitted[a].to_numpy(), reports.sel(attribute=a).values
        bounds = getattr(config.attributes, a)
        censored = (r <= bounds.report_lower) | (r >= bounds.report_upper)
        # the interval as a segment: for a strongly skewed posterior the mean can lie outside
        ax.hlines(r, fitted[f"{a}_lo"], fitted[f"{a}_hi"], color="tab:blue", alpha=0.35, lw=1)
        ax.plot(
            x[~censored],
            r[~censored],
            "o",
            color="tab:blue",
            ms=5,
            label="participant (posterior mean, 90% interval)",
        )
        ax.plot(
            x[censored],
            r[censored],
            "^",
            mfc="none",
            color="tab:blue",
            ms=6,
            label="report at a slider bound (censored)",
        )
        lo, hi = float(fitted[f"{a}_lo"].min()), float(fitted[f"{a}_hi"].max())
        pad = 0.1 * (hi - lo)
        lo, hi = max(lo - pad, 1e-3), hi + pad if a == "delay" else min(hi + pad, 1.0)
        grid = np.linspace(lo, hi, 120)
        natural = np.tile(np.asarray([PERFECT_ORACLE[b] or 0.5 for b in ATTRIBUTES]), (120, 1))
        natural[:, k] = np.clip(grid, 1e-4, 1 - 1e-4) if a != "delay" else grid
        theta = np.asarray(report_link(jnp.asarray(natural), config))[:, k]
        link = flat["report_alpha"][:, k, None] + flat["report_beta"][:, k, None] * theta
        full = np.zeros(link.shape + (len(ATTRIBUTES),))
        full[..., k] = link
        median = np.asarray(to_natural(jnp.asarray(full)))[..., k]
        band = np.quantile(median, [0.05, 0.95], axis=0)
        ax.fill_between(grid, band[0], band[1], color="tab:orange", alpha=0.25, lw=0)
        ax.plot(
            grid,
            np.median(median, axis=0),
            color="tab:orange",
            label="calibrated model: median report link⁻¹(α+β·θ), 90% band",
        )
        finite = r[np.isfinite(r)]
        ends = [min(lo, finite.min(initial=lo)), max(hi, finite.max(initial=hi))]
        ax.plot(
            ends, ends, ls="--", color="0.4", lw=1, label="report = fitted (perfect self-knowledge)"
        )
        ax.set_xlim(lo, hi)
        ax.set_title(
            f"{a}: β = {beta_mean[k]:.2f} [{beta_lo[k]:.2f}, {beta_hi[k]:.2f}]", fontsize=10
        )
        ax.set_xlabel(f"fitted {a}" + (" (s)" if a == "delay" else ""), fontsize=9)
        ax.set_ylabel(f"self-reported {a}" + (" (s)" if a == "delay" else ""), fontsize=9)
        ax.grid(alpha=0.3)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=4, fontsize=9, frameon=False)
    fig.suptitle(
        "How well people know their own feedback: self-report vs fitted value "
        f"(β: slope on the link scale, mean [90% interval])\n{fit_label(tree)}",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0.08, 1, 0.93))
    return save_figure(fig, path)
