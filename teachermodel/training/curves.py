"""Reading tidy learning curves (:data:`teachermodel.training.sweep.CURVE_COLUMNS`): the paper's
moving average and per-condition summaries over seeds."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

__all__ = ["moving_average", "summarize"]


def moving_average(curves: pd.DataFrame, window: int = 100) -> pd.DataFrame:
    """``curves`` with a column ``average``: per run, the mean return of the last ``window``
    episodes (fewer at the start), the paper's Figure-3 statistic."""
    curves = curves.sort_values(["condition", "seed", "episode"], kind="stable")
    ret = curves["return"].to_numpy(dtype=float)
    run = curves.groupby(["condition", "seed"], sort=False).ngroup().to_numpy()
    start = np.r_[0, np.flatnonzero(np.diff(run)) + 1]  # first row of each run
    first = np.repeat(start, np.diff(np.r_[start, run.size]))
    pos = np.arange(run.size) - first  # episode position within its run
    csum = np.cumsum(np.r_[0.0, ret])
    lo = np.maximum(pos - window + 1, 0) + first
    average = (csum[np.arange(run.size) + 1] - csum[lo]) / (np.arange(run.size) + 1 - lo)
    return curves.assign(average=average)


def summarize(curves: pd.DataFrame, level: float = 0.0, window: int = 100) -> pd.DataFrame:
    """Per condition, mean and sd over seeds of: ``auc`` (the mean return over all episodes:
    the area under the learning curve per episode), ``early`` (mean return of the first 250
    episodes), ``final`` (mean of the last ``window``), and ``to_level`` (the first episode
    whose ``window``-episode average reaches ``level``; ``reached`` counts the seeds that
    reach it, the mean is over those)."""
    avg = moving_average(curves, window)
    rows = []
    for (condition, seed), run in avg.groupby(["condition", "seed"], sort=False):
        ret = run["return"].to_numpy()
        full = run["average"].to_numpy()
        hit = np.flatnonzero((full >= level) & (np.arange(ret.size) >= window - 1))
        rows.append(
            {
                "condition": condition,
                "attribute": run["attribute"].iloc[0],
                "value": run["value"].iloc[0],
                "seed": seed,
                "auc": ret.mean(),
                "early": ret[:250].mean(),
                "final": ret[-window:].mean(),
                "to_level": float(hit[0] + 1) if hit.size else math.nan,
            }
        )
    per_run = pd.DataFrame(rows)
    grouped = per_run.groupby("condition", sort=False)
    out = grouped.agg(
        attribute=("attribute", "first"),
        value=("value", "first"),
        seeds=("seed", "size"),
        auc_mean=("auc", "mean"),
        auc_sd=("auc", "std"),
        early_mean=("early", "mean"),
        early_sd=("early", "std"),
        final_mean=("final", "mean"),
        final_sd=("final", "std"),
        to_level_mean=("to_level", "mean"),
        to_level_sd=("to_level", "std"),
        reached=("to_level", "count"),
    )
    return out.reset_index()
