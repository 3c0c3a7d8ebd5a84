"""The posterior (or prior) predictive check of a fit, as a figure (PNG): per participant,
each §4a statistic of the study's presses against the same statistic on presses simulated
from the fit's draws (the ``posterior_predictive`` or ``prior_predictive`` group of a
posterior file, `teachermodel.model.predictive`).  The intervals are equal-tailed over the
file's draws; the figure is written atomically (`plots.save_figure`).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from teachermodel.attributes import ATTRIBUTES
from teachermodel.model.posterior import SAMPLE_DIMS
from teachermodel.plots.style import fit_label, pyplot, save_figure

__all__ = ["ppc"]

_SHORT_UNITS = {
    "frequency": "per action",
    "delay": "s",
    "strictness": "rank",
    "bias": "0 … 1",
    "accuracy": "probability",
}
_KIND = {"posterior_predictive": "posterior predictive", "prior_predictive": "prior predictive"}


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
