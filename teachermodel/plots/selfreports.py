"""How well people know their own feedback, as a figure (PNG): each participant's
self-reported attributes against their fitted values, with the median report of the
``calibrated`` model, ``link⁻¹(α + β·θ)`` (`teachermodel.model.teacher_v2`).  Intervals come
from `teachermodel.analysis.summary`; the figure is written atomically (`plots.save_figure`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from teachermodel.attributes import ATTRIBUTES, PERFECT_TEACHER
from teachermodel.model.posterior import SAMPLE_DIMS
from teachermodel.plots.style import fit_label, pyplot, save_figure

__all__ = ["calibration"]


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
    table = summaries.participants(tree) if summary is None else summary
    table = table.set_index("participant")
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
        # the other attributes at the perfect teacher's values (its delay 0 at 0.5 s)
        natural = np.tile(np.asarray([v or 0.5 for v in PERFECT_TEACHER]), (120, 1))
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
