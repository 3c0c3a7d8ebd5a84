"""Fits side by side, and how well people know their own teaching (docs/model.md §5, paper §6.2.3).

Four tables, each a function returning a `pandas.DataFrame`; `fits` computes all of them
for a set of posterior files (``teachermodel compare``):

- `elpd`: PSIS-LOO (`arviz_stats.loo`, `arviz_stats.compare`, stacking weights) on the
  ``log_likelihood`` group, leaving out one *session* (``unit="session"``, variable
  ``feedback_session``, the default) or one *participant* (``"participant"``, variable
  ``feedback``).  Leaving out a participant removes everything the fit knows about their
  θ_p, so with ~200 actions per person the importance weights are heavy-tailed and most
  Pareto k̂ exceed 0.7: those estimates are unreliable.  A session is a small part of a
  person's data, so its k̂ are mostly fine.  The table reports the largest k̂ and how many
  exceed 0.7, and a note says in plain words when they do.  Fits compared together must be
  fits of the same data (same ``data_sha256``).
- `shift`: per participant and attribute the prior → posterior shift, from the file's
  ``prior`` group (draws of the fit's own prior: the hierarchy, or the self-report centred
  prior): ``shift = posterior_mean − prior_mean`` and ``sd_ratio = posterior_sd / prior_sd``
  (≪ 1: the data taught the fit a lot; ≈ 1: the attribute is prior-dominated).
- `spearman`: the paper's §6.2.3 table — per attribute Spearman's ρ and its two-sided p
  (`scipy.stats.spearmanr`) of the self-reports against the fitted values (posterior means)
  and against the §4a extracted values (`teachermodel.study.extract.extract`).  Needs the study
  the file was fitted to (its SHA-256 must match).  Pairs with a missing value are dropped
  (``n_*`` counts the pairs used); fewer than 3 pairs, or a constant column, give NaN.  The
  paper left frequency out (a slider floor); it is reported here and can be ignored.
- `self_knowledge`: for a ``calibrated`` fit, the measurement model ``report_pk ~
  Normal(α_k + β_k θ_pk, ω_k)`` per attribute: posterior mean and 90% equal-tailed interval
  of β_k (1: people know themselves; 0: reports unrelated to behaviour) and ω_k (scatter),
  the mean of α_k and ``P(β_k > 0)`` — the Bayesian version of the Spearman table.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from teachermodel.analysis.summary import PROB
from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError
from teachermodel.model.posterior import SAMPLE_DIMS

__all__ = ["Comparison", "elpd", "fits", "self_knowledge", "shift", "spearman"]

#: the log-likelihood variable of each unit left out
LOG_LIKELIHOOD = {"session": "feedback_session", "participant": "feedback"}
#: Pareto k̂ above which a PSIS-LOO term is unreliable (Vehtari et al. 2024)
K_HIGH = 0.7
ELPD_COLUMNS = [
    "fit",
    "rank",
    "elpd",
    "se",
    "p",
    "elpd_diff",
    "dse",
    "weight",
    "diag_elpd",
    "pareto_k_max",
    "n_k_high",
    "n_units",
]
SHIFT_COLUMNS = [
    "participant",
    "attribute",
    "prior_mean",
    "posterior_mean",
    "shift",
    "prior_sd",
    "posterior_sd",
    "sd_ratio",
]
SPEARMAN_COLUMNS = [
    "attribute",
    "n_fitted",
    "rho_fitted",
    "p_fitted",
    "n_extracted",
    "rho_extracted",
    "p_extracted",
]
SELF_KNOWLEDGE_COLUMNS = [
    "attribute",
    "alpha_mean",
    "beta_mean",
    "beta_lo",
    "beta_hi",
    "beta_positive",
    "omega_mean",
    "omega_lo",
    "omega_hi",
]


@dataclass(frozen=True)
class Comparison:
    """All tables of `fits`; each per-fit table has a leading ``fit`` column.

    ``spearman`` is None without a study; ``self_knowledge`` is None when no fit is
    ``calibrated``.  ``notes``: warnings ArviZ raised (e.g. high Pareto k̂), one line each.
    """

    elpd: pd.DataFrame
    shift: pd.DataFrame
    spearman: pd.DataFrame | None
    self_knowledge: pd.DataFrame | None
    notes: tuple[str, ...] = ()


def _same_data(trees: Mapping[str, object]) -> None:
    shas = {name: str(t.attrs.get("data_sha256")) for name, t in trees.items()}
    if len(set(shas.values())) > 1:
        listed = ", ".join(f"{n} ({s[:12]})" for n, s in shas.items())
        raise StudyError(f"fits of different data cannot be compared by ELPD: {listed}")


def elpd(
    trees: Mapping[str, object], *, unit: str = "session"
) -> tuple[pd.DataFrame, tuple[str, ...]]:
    """PSIS-LOO of each fit and their comparison, best first.

    Parameters
    ----------
    trees
        ``{name: DataTree}``.
    unit
        What one LOO term leaves out: ``"session"`` or ``"participant"``.

    Returns
    -------
    table : pandas.DataFrame
        Columns ``fit, rank, elpd, se, p, elpd_diff, dse, weight, diag_elpd, pareto_k_max,
        n_k_high, n_units`` (from `arviz_stats.compare`; for one fit its LOO alone, weight 1;
        ``n_k_high`` terms of ``n_units`` have k̂ > `K_HIGH`).
    notes : tuple of str
        A plain-words warning per fit with high k̂, then the warnings ArviZ raised,
        deduplicated.

    Raises
    ------
    StudyError
        The fits are of different data, or a file has no log-likelihood for ``unit``.
    """
    import arviz_stats as azs

    if not trees:
        raise ValueError("no fits to compare")
    if unit not in LOG_LIKELIHOOD:
        raise StudyError(f"unit must be one of {', '.join(LOG_LIKELIHOOD)}, got {unit!r}")
    _same_data(trees)
    var = LOG_LIKELIHOOD[unit]
    for name, tree in trees.items():
        if var not in tree["log_likelihood"].data_vars:
            raise StudyError(f"{name} has no per-{unit} log-likelihood ({var})")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loos = {name: azs.loo(tree, var_name=var, pointwise=True) for name, tree in trees.items()}
        if len(trees) > 1:
            table = azs.compare(loos, round_to="none")
        else:
            ((name, one),) = loos.items()
            k = np.asarray(one.pareto_k)
            n_bad = int(np.sum(k > one.good_k))
            table = pd.DataFrame(
                {
                    "rank": [0],
                    "elpd": [one.elpd],
                    "se": [one.se],
                    "p": [one.p],
                    "elpd_diff": [0.0],
                    "dse": [0.0],
                    "weight": [1.0],
                    "diag_elpd": [f"{n_bad} k̂ > {one.good_k:.2f}" if n_bad else ""],
                },
                index=[name],
            )
    table = table.rename_axis("fit").reset_index()
    k = {f: np.asarray(loos[f].pareto_k).ravel() for f in table["fit"]}
    table["pareto_k_max"] = [float(np.max(k[f])) for f in table["fit"]]
    table["n_k_high"] = [int(np.sum(k[f] > K_HIGH)) for f in table["fit"]]
    table["n_units"] = [k[f].size for f in table["fit"]]
    plain = [
        f"{f}: {n} of {m} {unit}s have Pareto k̂ > {K_HIGH}, so its ELPD is unreliable"
        + (" (leave one session out instead: --unit session)" if unit == "participant" else "")
        for f, n, m in zip(table["fit"], table["n_k_high"], table["n_units"], strict=True)
        if n
    ]
    notes = tuple(dict.fromkeys([*plain, *(" ".join(str(w.message).split()) for w in caught)]))
    return table[ELPD_COLUMNS], notes


def shift(tree, *, scale: str = "natural") -> pd.DataFrame:
    """Prior → posterior shift of each participant's attributes (long table, one row per
    participant × attribute; columns ``participant, attribute, prior_mean, posterior_mean,
    shift, prior_sd, posterior_sd, sd_ratio``).

    ``scale``: ``"natural"`` (variable ``attributes``: delay in seconds) or ``"link"``
    (``theta``: logit/log scale, where the sd ratio is less driven by the long tail of the
    log-normal delay prior).
    """
    var = {"natural": "attributes", "link": "theta"}.get(scale)
    if var is None:
        raise ValueError(f"scale must be 'natural' or 'link', got {scale!r}")
    post = tree["posterior"][var].sel(attribute=list(ATTRIBUTES))
    prior = tree["prior"][var].sel(attribute=list(ATTRIBUTES))
    stats = {
        "prior_mean": prior.mean(SAMPLE_DIMS),
        "posterior_mean": post.mean(SAMPLE_DIMS),
        "prior_sd": prior.std(SAMPLE_DIMS),
        "posterior_sd": post.std(SAMPLE_DIMS),
    }
    frame = pd.DataFrame(
        {k: v.transpose("participant", "attribute").values.ravel() for k, v in stats.items()}
    )
    ids = [str(p) for p in post["participant"].values]
    frame.insert(0, "participant", np.repeat(ids, len(ATTRIBUTES)))
    frame.insert(1, "attribute", np.tile(list(ATTRIBUTES), len(ids)))
    frame["shift"] = frame["posterior_mean"] - frame["prior_mean"]
    frame["sd_ratio"] = frame["posterior_sd"] / frame["prior_sd"]
    return frame[SHIFT_COLUMNS]


def _check_study(tree, study) -> None:
    fitted = str(tree.attrs.get("data_sha256"))
    if fitted != study.sha256:
        raise StudyError(
            f"this study's data (sha256 {study.sha256[:12]}…) are not the data "
            f"the posterior file was fitted to (sha256 {fitted[:12]}…)",
            file=study.path,
        )
    if study.self_reports is None:
        raise StudyError(
            "the study has no self-reports (self_reports.csv) to compare", file=study.path
        )


def _spearman(x, y) -> tuple[int, float, float]:
    from scipy.stats import spearmanr

    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(x) & np.isfinite(y)
    x, y = x[keep], y[keep]
    n = int(keep.sum())
    if n < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return n, float("nan"), float("nan")
    result = spearmanr(x, y)
    return n, float(result.statistic), float(result.pvalue)


def spearman(tree, study) -> pd.DataFrame:
    """The paper's §6.2.3 table: self-reports vs fitted and vs extracted values.

    Parameters
    ----------
    tree
        A posterior `xarray.DataTree`.
    study
        The `teachermodel.study.logs.Study` it was fitted to.

    Returns
    -------
    pandas.DataFrame
        One row per attribute: ``attribute, n_fitted, rho_fitted, p_fitted, n_extracted,
        rho_extracted, p_extracted``.

    Raises
    ------
    StudyError
        The study's SHA-256 differs from the file's ``data_sha256``, or it has no
        self-reports.

    Warns
    -----
    teachermodel.study.extract.ExtractionWarning
        From the §4a extraction (undefined values are NaN and dropped).
    """
    from teachermodel.study.extract import extract

    _check_study(tree, study)
    ids = [str(p) for p in tree["posterior"]["participant"].values]
    fitted = tree["posterior"]["attributes"].sel(attribute=list(ATTRIBUTES)).mean(SAMPLE_DIMS)
    fitted = pd.DataFrame(
        fitted.transpose("participant", "attribute").values, index=ids, columns=list(ATTRIBUTES)
    )
    reports = study.self_reports.set_index("participant").reindex(ids)
    extracted = extract(study).set_index("participant").reindex(ids)
    rows = []
    for a in ATTRIBUTES:
        nf, rf, pf = _spearman(reports[a], fitted[a])
        ne, re, pe = _spearman(reports[a], extracted[a])
        rows.append((a, nf, rf, pf, ne, re, pe))
    return pd.DataFrame(rows, columns=SPEARMAN_COLUMNS)


def self_knowledge(tree) -> pd.DataFrame:
    """Self-knowledge parameters of a ``calibrated`` fit, one row per attribute (columns
    ``attribute, alpha_mean, beta_mean, beta_lo, beta_hi, beta_positive, omega_mean,
    omega_lo, omega_hi``; intervals 90% equal-tailed).

    Raises
    ------
    StudyError
        The fit is not ``calibrated`` (it has no measurement model).
    """
    import arviz_stats as azs

    mode = tree.attrs.get("prior_mode")
    post = tree["posterior"]
    if mode != "calibrated" or "report_beta" not in post:
        raise StudyError(
            f"self-knowledge parameters need a calibrated fit (this one is "
            f"'{mode}'); refit with --prior calibrated"
        )
    frame = pd.DataFrame({"attribute": list(ATTRIBUTES)})
    for short, var in (
        ("alpha", "report_alpha"),
        ("beta", "report_beta"),
        ("omega", "report_omega"),
    ):
        da = post[var].sel(attribute=list(ATTRIBUTES))
        frame[f"{short}_mean"] = da.mean(SAMPLE_DIMS).values
        if short != "alpha":
            eti = azs.eti(da, prob=PROB, dim=list(SAMPLE_DIMS))
            frame[f"{short}_lo"] = eti.sel(ci_bound="lower").values
            frame[f"{short}_hi"] = eti.sel(ci_bound="upper").values
    beta = post["report_beta"].sel(attribute=list(ATTRIBUTES))
    frame["beta_positive"] = (beta > 0).mean(SAMPLE_DIMS).values
    return frame[SELF_KNOWLEDGE_COLUMNS]


def _with_fit(name: str, frame: pd.DataFrame) -> pd.DataFrame:
    frame = frame.copy()
    frame.insert(0, "fit", name)
    return frame


def fits(trees: Mapping[str, object], study=None, *, unit: str = "session") -> Comparison:
    """Every table of this module for the named fits (``{name: DataTree}``).

    ``study`` (the `teachermodel.study.logs.Study` the fits were fitted to) adds the Spearman
    table of each fit; every fit must match it (see `spearman`).  ``unit``: see `elpd`.
    """
    table, notes = elpd(trees, unit=unit)
    shifts = pd.concat([_with_fit(n, shift(t)) for n, t in trees.items()], ignore_index=True)
    ranks = None
    if study is not None:
        for tree in trees.values():
            _check_study(tree, study)
        ranks = pd.concat(
            [_with_fit(n, spearman(t, study)) for n, t in trees.items()], ignore_index=True
        )
    calibrated = {n: t for n, t in trees.items() if t.attrs.get("prior_mode") == "calibrated"}
    knowledge = None
    if calibrated:
        knowledge = pd.concat(
            [_with_fit(n, self_knowledge(t)) for n, t in calibrated.items()], ignore_index=True
        )
    return Comparison(
        elpd=table, shift=shifts, spearman=ranks, self_knowledge=knowledge, notes=notes
    )
