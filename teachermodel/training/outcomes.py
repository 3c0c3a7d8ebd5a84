"""Outcomes of robustness runs: per-run statistics, the failure level, and what explains failure.

Pure NumPy/pandas/statsmodels over the tables of :mod:`teachermodel.training.robustness`:
:func:`measure` turns learning curves into area under the curve, final return and episodes to
a level; :func:`failure_level` is the line below which a run counts as failed; :func:`share`
is the share that fails with its Wilson interval; :func:`binned` is an outcome against one
attribute in quantile bins with intervals; :func:`explain` is a logistic regression of failure
on the five standardised attributes (statsmodels ``Logit``).
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from teachermodel.attributes import ATTRIBUTES

__all__ = ["binned", "explain", "failure_level", "measure", "share", "with_level"]


def measure(returns: np.ndarray, level: float, window: int):
    """Per run (rows of ``returns`` [R, E]): ``auc`` (mean return over all episodes),
    ``final`` (mean of the last ``window``) and ``episodes_to_level`` (1-based first episode
    ``≥ window`` whose ``window``-episode moving average reaches ``level``; NaN: never)."""
    returns = np.asarray(returns, dtype=float)
    r, e = returns.shape
    w = min(window, e)
    csum = np.concatenate([np.zeros((r, 1)), np.cumsum(returns, axis=1)], axis=1)
    average = (csum[:, w:] - csum[:, :-w]) / w  # [R, E - w + 1]: episodes w … E
    hit = average >= level
    first = np.where(hit.any(axis=1), hit.argmax(axis=1) + w, np.nan)
    return returns.mean(axis=1), returns[:, -w:].mean(axis=1), first.astype(float)


def failure_level(references: pd.DataFrame) -> float:
    """The no-teacher references' mean final return less twice its sd over their seeds
    (sd 0 for one seed): a run whose final return is below it *failed*."""
    final = references.loc[references["condition"] == "none", "final"].to_numpy(dtype=float)
    sd = final.std(ddof=1) if final.size > 1 else 0.0
    return float(final.mean() - 2.0 * sd)


def with_level(
    references: pd.DataFrame, done: dict, jobs: dict, level: float, window: int
) -> pd.DataFrame:
    """``references`` with ``episodes_to_level`` computed for ``level`` from their curves
    (``done[name][1]``, the curves of job ``name``)."""
    parts = []
    for name in jobs:
        table, curves = done[name][0], done[name][1]
        returns = (
            np.stack([g["return"].to_numpy() for _, g in curves.groupby("seed", sort=False)])
            if len(curves)
            else None
        )
        order = list(dict.fromkeys(curves["seed"]))
        _, _, first = measure(returns, level, window)
        to = dict(zip(order, first, strict=True))
        parts.append(table.assign(episodes_to_level=[to[s] for s in table["seed"]]))
    return pd.concat(parts, ignore_index=True)


def share(failed) -> tuple[float, float, float]:
    """Share of ``True`` in ``failed`` and its 95% Wilson interval (statsmodels)."""
    from statsmodels.stats.proportion import proportion_confint

    failed = np.asarray(failed, dtype=bool)
    if failed.size == 0:
        return (np.nan, np.nan, np.nan)
    lo, hi = proportion_confint(int(failed.sum()), failed.size, alpha=0.05, method="wilson")
    return float(failed.mean()), float(lo), float(hi)


def binned(
    table: pd.DataFrame, attribute: str, outcome: str = "final", bins: int = 5
) -> pd.DataFrame:
    """``outcome`` against ``attribute`` in (up to) ``bins`` quantile bins, per rule.

    Columns: ``rule, attribute, lo, hi, middle`` (the bin's edges and median attribute),
    ``n``, ``mean`` and its 95% t-interval ``mean_lo, mean_hi``, ``failed`` (share) and its
    Wilson interval ``failed_lo, failed_hi``.
    """
    from scipy import stats

    rows = []
    for rule, part in table.groupby("rule", sort=False):
        x = part[attribute].to_numpy(dtype=float)
        edges = np.unique(np.quantile(x, np.linspace(0, 1, bins + 1)))
        if edges.size < 2:
            edges = np.array([x.min(), x.max()])
        which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
        for b in range(edges.size - 1):
            inside = part[which == b]
            if inside.empty:
                continue
            y = inside[outcome].to_numpy(dtype=float)
            y = y[np.isfinite(y)]
            mean = y.mean() if y.size else np.nan
            half = (
                stats.t.ppf(0.975, y.size - 1) * y.std(ddof=1) / np.sqrt(y.size)
                if y.size > 1
                else np.nan
            )
            fail, flo, fhi = share(inside["failed"])
            rows.append(
                {
                    "rule": rule,
                    "attribute": attribute,
                    "lo": edges[b],
                    "hi": edges[b + 1],
                    "middle": float(np.median(x[which == b])),
                    "n": len(inside),
                    "mean": mean,
                    "mean_lo": mean - half,
                    "mean_hi": mean + half,
                    "failed": fail,
                    "failed_lo": flo,
                    "failed_hi": fhi,
                }
            )
    return pd.DataFrame(rows)


def explain(table: pd.DataFrame) -> tuple[pd.DataFrame, list[str]]:
    """Which attributes explain failure: per rule, a logistic regression (statsmodels
    ``Logit``) of ``failed`` on the five attributes, each standardised to mean 0 and sd 1.

    Returns ``(coefficients, notes)``: ``coefficients`` has ``rule, attribute, coef`` (log
    odds of failing per sd of the attribute), ``lo, hi`` (its 95% interval), ``odds_ratio``
    and ``p``; a rule whose runs all fail or all succeed, or whose fit fails (e.g. perfect
    separation), has no rows and a note instead.
    """
    import statsmodels.api as sm

    rows, notes = [], []
    for rule, part in table.groupby("rule", sort=False):
        y = part["failed"].to_numpy(dtype=float)
        if y.min() == y.max():
            notes.append(f"{rule}: {'every' if y[0] else 'no'} run failed; nothing to explain")
            continue
        x = part[list(ATTRIBUTES)].to_numpy(dtype=float)
        sd = x.std(axis=0)
        keep = sd > 0
        z = (x[:, keep] - x[:, keep].mean(axis=0)) / sd[keep]
        names = [a for a, k in zip(ATTRIBUTES, keep, strict=True) if k]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")  # separation and non-convergence: a note
                fit = sm.Logit(y, sm.add_constant(z, has_constant="add")).fit(disp=0)
        except Exception as err:  # noqa: BLE001  (statsmodels raises several kinds)
            notes.append(
                f"{rule}: the logistic regression failed ({type(err).__name__}: "
                f"{' '.join(str(err).split())[:120]})"
            )
            continue
        ci = np.asarray(fit.conf_int(0.05))
        for j, name in enumerate(names, start=1):
            rows.append(
                {
                    "rule": rule,
                    "attribute": name,
                    "coef": float(fit.params[j]),
                    "lo": float(ci[j, 0]),
                    "hi": float(ci[j, 1]),
                    "odds_ratio": float(np.exp(fit.params[j])),
                    "p": float(fit.pvalues[j]),
                }
            )
    columns = ["rule", "attribute", "coef", "lo", "hi", "odds_ratio", "p"]
    return pd.DataFrame(rows, columns=columns), notes
