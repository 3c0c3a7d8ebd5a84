"""Convergence diagnostics of a posterior file (``teachermodel diagnose``).

`check` computes, with ArviZ (`arviz_stats`), for every variable of the ``posterior`` group
the worst value over its elements of

- **R-hat**, rank-normalised split R-hat (``arviz_stats.rhat(method="rank")``, Vehtari et
  al. 2021: the larger of the bulk and the folded/tail R-hat);
- **bulk ESS** and **tail ESS** (``arviz_stats.ess(method="bulk")``, ``method="tail"``;
  tail = the smaller of the ESS of the 5% and 95% quantiles);

and from ``sample_stats`` the number of **divergent** transitions, the **E-BFMI** of each
chain (``arviz_stats.bfmi`` of ``energy``) and **minor modes**: a chain whose median log
density (``lp``) lies far below the other chains' sits in another, worse mode of the
posterior (with few rank levels strictness, accuracy and κ trade off), which R-hat reports
only as a large value on many variables; `check` names the chain and how far below it is.

Thresholds (`Thresholds`, the defaults of ``diagnose``):

==================  ===========================================================
R-hat               ≤ 1.01 for every element
bulk and tail ESS   ≥ 100 per chain (400 for the usual 4 chains; Vehtari et al.)
divergences         none (0)
E-BFMI              ≥ 0.3 in every chain
minor mode          no chain's median ``lp`` more than 4 within-chain sd (and at
                    least 5 nats) below the median of the other chains'
==================  ===========================================================

Elements that are constant over all draws (the upper triangle and the first entry of the
Cholesky factor ``L``, the diagonal of ``corr``) have no R-hat or ESS; they are left out
(a variable made only of them shows ``nan`` and passes).  A non-finite R-hat or ESS of a
varying element (e.g. a stuck chain) counts as missed.

``attributes`` is not checked: it is a function of ``theta``, which is (for delay, strictness
and accuracy a monotone one, so their rank-based R-hat and ESS are those of ``theta``).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from teachermodel.model.posterior import SAMPLE_DIMS

__all__ = ["Diagnostics", "Thresholds", "check", "elements", "minor_modes"]

#: derived variables left out of the check (see the module docstring) → what covers them
DERIVED = {"attributes": "theta"}


@dataclass(frozen=True)
class Thresholds:
    """What ``diagnose`` calls converged.

    ``ess_per_chain`` scales the ESS bound with the number of chains (the bound is
    ``ess_per_chain × chains``), so 4 chains need ESS ≥ 400.
    """

    rhat_max: float = 1.01
    ess_per_chain: int = 100
    max_divergences: int = 0
    bfmi_min: float = 0.3
    minor_mode_sd: float = 4.0
    minor_mode_nats: float = 5.0

    def ess_min(self, n_chains: int) -> int:
        """The bulk and tail ESS a fit of ``n_chains`` chains must reach."""
        return self.ess_per_chain * n_chains


@dataclass(frozen=True)
class Diagnostics:
    """Result of `check`.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per posterior variable: ``variable, size`` (elements checked), ``rhat``
        (largest), ``ess_bulk``, ``ess_tail`` (smallest), ``ok`` (bool).
    divergences : int
        Divergent transitions over all chains (``sample_stats.diverging``).
    bfmi : tuple of float
        E-BFMI of each chain.
    n_chains, n_draws : int
    thresholds : Thresholds
    problems : tuple of str
        One line per missed threshold (empty when converged).
    passed : bool
        Every threshold met.
    """

    table: pd.DataFrame
    divergences: int
    bfmi: tuple[float, ...]
    n_chains: int
    n_draws: int
    thresholds: Thresholds
    problems: tuple[str, ...] = field(default=())

    @property
    def passed(self) -> bool:
        """Whether every threshold was met."""
        return not self.problems

    @property
    def ess_min(self) -> int:
        """The ESS bound this fit had to meet (``ess_per_chain × n_chains``)."""
        return self.thresholds.ess_min(self.n_chains)


def _varying(da):
    """``da`` with its non-sample dims stacked into ``element``, constant elements dropped."""
    other = [d for d in da.dims if d not in SAMPLE_DIMS]
    flat = da.stack(element=other) if other else da.expand_dims(element=[0], axis=-1)
    values = flat.transpose(*SAMPLE_DIMS, "element").values
    keep = ~np.all(values == values[:1, :1], axis=(0, 1))
    return flat.isel(element=np.flatnonzero(keep))


def _worst(stat, reduce):
    values = np.asarray(stat, dtype=float)
    if values.size == 0:
        return math.nan
    if not np.all(np.isfinite(values)):
        return math.inf if reduce is np.max else 0.0
    return float(reduce(values))


def _checked(posterior) -> list[str]:
    """The variables of ``posterior`` that are checked: all but the `DERIVED` ones whose
    covering variable is present."""
    return [
        name
        for name in posterior.data_vars
        if not (name in DERIVED and DERIVED[name] in posterior.data_vars)
    ]


def _at(own: pd.DataFrame, column: str, pick: str) -> str:
    """`` [element]`` of the worst value of ``column`` among a variable's elements (the
    first non-finite one if any), ``""`` for a scalar."""
    values = own[column].astype(float)
    i = (
        values.index[~np.isfinite(values)][0]
        if not np.isfinite(values).all()
        else getattr(values, pick)()
    )
    element = own.loc[i, "element"]
    return f" [{element}]" if element else ""


def elements(tree) -> pd.DataFrame:
    """R-hat and bulk and tail ESS of every varying element of the ``posterior`` group.

    The values `check` reduces per variable (same rules, same variables left out).

    Returns
    -------
    pandas.DataFrame
        One row per element: ``variable``, ``element`` (its coordinates as a string, ``""``
        for a scalar), ``rhat``, ``ess_bulk``, ``ess_tail``; a variable with no varying
        element has no row.
    """
    import arviz_stats as azs

    posterior = tree["posterior"].to_dataset()
    columns = {"variable": [], "element": [], "rhat": [], "ess_bulk": [], "ess_tail": []}
    for name in _checked(posterior):
        da = _varying(posterior[name])
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            # a stuck chain (zero within-chain variance) divides by zero; it shows as inf
            warnings.simplefilter("ignore", RuntimeWarning)
            stats = {
                m: np.atleast_1d(
                    np.asarray(azs.ess(da, sample_dims=SAMPLE_DIMS, method=m), dtype=float)
                )
                for m in ("bulk", "tail")
            }
            rhat = np.atleast_1d(
                np.asarray(azs.rhat(da, sample_dims=SAMPLE_DIMS, method="rank"), dtype=float)
            )
        labels = [
            ", ".join(map(str, e))
            if isinstance(e, tuple)
            else ("" if posterior[name].ndim == 2 else str(e))
            for e in da["element"].values
        ]
        columns["variable"] += [name] * len(labels)
        columns["element"] += labels
        columns["rhat"] += list(rhat)
        columns["ess_bulk"] += list(stats["bulk"])
        columns["ess_tail"] += list(stats["tail"])
    return pd.DataFrame(columns).astype({"rhat": float, "ess_bulk": float, "ess_tail": float})


def check(tree, thresholds: Thresholds | None = None) -> Diagnostics:
    """Convergence diagnostics of a fit (see the module docstring for the rules).

    Parameters
    ----------
    tree
        A posterior `xarray.DataTree` (`teachermodel.model.posterior.load`, or `fit.fit_study`).
    thresholds
        Defaults: R-hat ≤ 1.01, bulk/tail ESS ≥ 100 per chain, no divergences, E-BFMI ≥ 0.3.
    """
    import arviz_stats as azs

    thresholds = Thresholds() if thresholds is None else thresholds
    posterior = tree["posterior"].to_dataset()
    n_chains, n_draws = int(posterior.sizes["chain"]), int(posterior.sizes["draw"])
    ess_min = thresholds.ess_min(n_chains)
    per_element = elements(tree)
    rows, problems = [], []
    for name in _checked(posterior):
        own = per_element[per_element["variable"] == name]
        rhat, bulk, tail = (
            _worst(own["rhat"], np.max),
            _worst(own["ess_bulk"], np.min),
            _worst(own["ess_tail"], np.min),
        )
        size = len(own)
        ok = size == 0 or (rhat <= thresholds.rhat_max and bulk >= ess_min and tail >= ess_min)
        rows.append(
            {
                "variable": name,
                "size": size,
                "rhat": rhat,
                "ess_bulk": bulk,
                "ess_tail": tail,
                "ok": bool(ok),
            }
        )
        if not ok:
            at = {
                c: _at(own, c, pick)
                for c, pick in (("rhat", "idxmax"), ("ess_bulk", "idxmin"), ("ess_tail", "idxmin"))
            }
            problems.append(
                f"{name}: R-hat {rhat:.3f}{at['rhat']} (≤ {thresholds.rhat_max}), "
                f"ESS bulk {bulk:.0f}{at['ess_bulk']} / tail {tail:.0f}"
                f"{at['ess_tail']} (≥ {ess_min})"
            )
    table = pd.DataFrame(rows, columns=["variable", "size", "rhat", "ess_bulk", "ess_tail", "ok"])

    stats = tree["sample_stats"].to_dataset()
    divergences = int(stats["diverging"].sum()) if "diverging" in stats else 0
    if divergences > thresholds.max_divergences:
        problems.append(
            f"{divergences} divergent transition(s) of {n_chains * n_draws} "
            f"(≤ {thresholds.max_divergences})"
        )
    bfmi: tuple[float, ...] = ()
    if "energy" in stats:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            values = azs.bfmi(stats["energy"], sample_dims=SAMPLE_DIMS)
        bfmi = tuple(float(v) for v in np.atleast_1d(np.asarray(values)))
        low = [f"chain {c}: {v:.2f}" for c, v in enumerate(bfmi) if not v >= thresholds.bfmi_min]
        if low:
            problems.append(f"E-BFMI below {thresholds.bfmi_min} ({', '.join(low)})")
    if "lp" in stats:
        problems += minor_modes(stats["lp"], thresholds)
    return Diagnostics(
        table=table,
        divergences=divergences,
        bfmi=bfmi,
        n_chains=n_chains,
        n_draws=n_draws,
        thresholds=thresholds,
        problems=tuple(problems),
    )


def minor_modes(lp, thresholds: Thresholds | None = None) -> list[str]:
    """One line per chain whose log density ``lp`` (chain, draw) sits in a minor mode: its
    median more than ``minor_mode_sd`` within-chain standard deviations and
    ``minor_mode_nats`` below the median of the other chains' medians."""
    thresholds = Thresholds() if thresholds is None else thresholds
    values = np.asarray(lp.transpose(*SAMPLE_DIMS).values, dtype=float)
    chains = list(lp["chain"].values) if "chain" in lp.coords else list(range(len(values)))
    if len(values) < 2:
        return []
    medians = np.median(values, axis=1)
    spread = float(np.sqrt(np.mean(np.var(values, axis=1))))
    out = []
    for c, median in enumerate(medians):
        gap = float(np.median(np.delete(medians, c)) - median)
        if gap > max(thresholds.minor_mode_nats, thresholds.minor_mode_sd * spread):
            out.append(
                f"chain {chains[c]} is in a minor mode: its log density is {gap:.0f} "
                "below the other chains' (median over draws); its draws describe "
                "another, worse explanation of the data: rerun with another --seed "
                "or a longer --warmup, or compare that chain's attributes with the "
                "others'"
            )
    return out
