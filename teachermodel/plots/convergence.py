"""Convergence figures of a posterior file (PNG): are the chains sampling one distribution?
Each function draws one figure of the population-level parameters of a posterior
`xarray.DataTree` with arviz-plots, writes it atomically to ``path`` (`plots.save_figure`)
and returns the path; the numbers behind them are `teachermodel.analysis.diagnostics.check`.

==========================  ===================================================================
function                    what it shows
==========================  ===================================================================
`trace`                     trace and marginal density per chain of the population parameters
                            (`arviz_plots.plot_trace_dist`)
`rank`                      rank Δ-ECDF plots per chain of the same (`arviz_plots.plot_rank`)
`population_variables`      which variables those are
==========================  ===================================================================
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from teachermodel.attributes import ATTRIBUTES
from teachermodel.model.posterior import SAMPLE_DIMS
from teachermodel.plots.style import UNITS, fit_label, pyplot, save_figure

__all__ = ["population_variables", "rank", "trace"]

_LINK_NOTE = (
    "θ: frequency = η (responsiveness), bias = Δ (sign preference), logit of "
    "strictness and accuracy, log of delay [s]"
)


def population_variables(tree) -> list[str]:
    """The posterior variables without a ``participant`` dimension worth a trace plot:
    ``mu, tau, kappa_mean, kappa_sd, delay_shape_mean, delay_shape_sd,
    stray_rate`` and, in a calibrated fit,
    ``report_alpha, report_beta, report_omega`` (not the correlation matrix ``L``/``corr``,
    whose 25 elements drown the rest)."""
    post = tree["posterior"]
    return [v for v in UNITS if v not in ATTRIBUTES and v in post.data_vars]


def _figure(pc):
    return pc.viz["figure"].item()


def _chain_legend(fig, pc, variables, y=0.995, visual="trace", attributes=True, divergent=0):
    """One legend for the colours (attributes) and line styles (chains) of a trace plot, or
    (``attributes=False``) for the chain colours of a rank plot."""
    from matplotlib.lines import Line2D

    lines = pc.viz[visual]
    handles, labels = [], []
    vector = next((v for v in variables if "attribute" in lines[v].dims), None)
    if vector is not None and attributes:
        for a in ATTRIBUTES:
            line = lines[vector].sel(chain=lines[vector]["chain"][0], attribute=a).item()
            handles.append(Line2D([], [], color=line.get_color(), lw=2))
            labels.append(a)
    first = lines[variables[0]]
    for c in first["chain"].values:
        sel = {"chain": c}
        if "attribute" in first.dims:
            sel["attribute"] = ATTRIBUTES[0]
        line = first.sel(sel).item()
        color = "0.3" if attributes else line.get_color()
        handles.append(Line2D([], [], color=color, ls=line.get_linestyle(), lw=1.5))
        labels.append(f"chain {c}")
    if divergent:
        handles.append(Line2D([], [], ls="none", marker="|", color="black", ms=9, mew=1.5))
        labels.append(f"divergent transition ({divergent})")
    fig.legend(
        handles,
        labels,
        loc="upper center",
        ncol=len(labels),
        fontsize=9,
        frameon=False,
        bbox_to_anchor=(0.5, y),
    )


def trace(tree, path, *, var_names=None) -> Path:
    """Trace (right) and marginal density (left) of each chain for the population-level
    parameters (default `population_variables`); colour = attribute, line style = chain.

    Chains that agree overlap; a chain stuck elsewhere stands out in both columns.
    """
    import arviz_plots as azp

    pyplot()
    variables = list(var_names or population_variables(tree))
    pc = azp.plot_trace_dist(
        tree,
        var_names=variables,
        backend="matplotlib",
        compact=True,
        aes={"color": ["attribute"], "linestyle": ["chain"]},
        figure_kwargs={"figsize": (12.5, 1.75 * len(variables) + 1.4)},
    )
    fig = _figure(pc)
    for v in variables:
        for ax in np.ravel(pc.viz["plot"][v].values):
            if ax.get_ylabel() == v:
                ax.set_ylabel(v, fontsize=9)
        dist_ax = np.ravel(pc.viz["plot"][v].values)[0]
        dist_ax.set_title(f"{v}: {UNITS.get(v, '')}", fontsize=9, loc="left")
    for ax in fig.axes:
        if ax.get_xlabel() == "Draw":
            ax.set_xlabel("draw (after warm-up)")
    fig.suptitle(f"Trace and posterior density per chain\n{fit_label(tree)}", y=0.998, fontsize=11)
    _chain_legend(
        fig, pc, variables, y=0.975, divergent=int(tree["sample_stats"]["diverging"].sum())
    )
    fig.text(0.5, 0.003, _LINK_NOTE, ha="center", fontsize=8, color="0.3")
    fig.subplots_adjust(top=0.92, bottom=0.06, hspace=0.75)
    return save_figure(fig, path)


def rank(tree, path, *, var_names=None) -> Path:
    """Fractional-rank Δ-ECDF of each chain (`arviz_plots.plot_rank`) for the
    population-level parameters (default `population_variables`): when the chains sample the
    same distribution every curve stays near 0; black dots mark where a chain leaves the
    simultaneous 99% envelope, ``p`` is arviz-plots' test of uniform ranks."""
    import arviz_plots as azp

    pyplot()
    variables = list(var_names or population_variables(tree))
    post = tree["posterior"]
    panels = sum(
        int(np.prod([post[v].sizes[d] for d in post[v].dims if d not in SAMPLE_DIMS] or [1]))
        for v in variables
    )
    cols = 5
    rows = int(np.ceil(panels / cols))
    with warnings.catch_warnings():
        # arviz-plots 1.3 calls Dataset.to_array, deprecated from xarray 2026.12: not ours.
        warnings.filterwarnings("ignore", "Dataset.to_array is deprecated", FutureWarning)
        pc = azp.plot_rank(
            tree,
            var_names=variables,
            backend="matplotlib",
            col_wrap=cols,
            figure_kwargs={"figsize": (15, 2.3 * rows + 1.2)},
        )
    fig = _figure(pc)
    for ax in fig.axes:
        ax.title.set_fontsize(9)
        if ax.get_xlabel():
            ax.set_xlabel("fractional rank over all chains", fontsize=8)
    fig.suptitle(
        "Rank plots: Δ-ECDF of each chain's fractional ranks (near 0 = chains agree; "
        "black dots: outside the simultaneous 99% envelope; p: uniformity test)\n"
        f"{fit_label(tree)}",
        fontsize=11,
    )
    _chain_legend(
        fig, pc, variables, y=1 - 0.62 / (2.3 * rows + 1.2), visual="ecdf_lines", attributes=False
    )
    fig.text(0.5, 0.003, _LINK_NOTE, ha="center", fontsize=8, color="0.3")
    fig.subplots_adjust(top=1 - 1.5 / (2.3 * rows + 1.2), bottom=0.07, hspace=1.1, wspace=0.25)
    return save_figure(fig, path)
