"""Posterior summaries of the five attributes (``teachermodel summary``).

`participants` gives one row per fitted participant: the posterior **mean** of each attribute
on its natural scale (frequency, delay in seconds, strictness, bias, accuracy) and the
**90% equal-tailed interval** (the 5% and 95% posterior quantiles, `arviz_stats.eti` with
``prob=0.9``; note that ArviZ's own default is 89%).  Columns::

    participant, frequency, delay, strictness, bias, accuracy,        (posterior means)
    frequency_lo, frequency_hi, delay_lo, delay_hi, ..., accuracy_hi  (90% interval)

— the same attribute names as `teachermodel.extract.extract`, so the two tables line up.
Two rows follow the participants:

- ``population``: the population median of each attribute, ``link⁻¹(mu_k)`` (θ_k is normal
  on the link scale across people, so its median maps to the natural-scale median); for
  frequency the median of the mixture of the point mass at 1 (share π) and the
  logit-normal, ``logit⁻¹(mu + tau·Φ⁻¹(0.5 / (1 − π)))`` while π < 0.5, else 1;
- ``new_participant``: the posterior predictive of a person not in the study — per posterior
  draw a fresh ``z ~ N(0, I)`` through the model itself (`new_participant`).  Its interval
  is wide by design: it is the spread of people, not an uncertainty about one person.

`new_participant` is shared with `teachermodel.teacher.SimulatedTeacher.from_posterior`: it
runs `teachermodel.model.teacher_v1` (prior ``"population"``, no data) with the posterior
draws of every population-level site fixed, so the hierarchy (θ = μ + diag(τ)·L·z, the
bounded κ) is never re-implemented here.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from teachermodel.errors import StudyError
from teachermodel.priors import ATTRIBUTES, ModelConfig

__all__ = ["PROB", "POPULATION_ROWS", "columns", "model_config", "n_actions", "new_participant",
           "participants"]

PROB = 0.9
"""Probability of the equal-tailed interval every summary reports."""

POPULATION_ROWS = ("population", "new_participant")
"""Participant labels of the rows after the fitted participants."""

SAMPLE_DIMS = ("chain", "draw")


def columns() -> list[str]:
    """The columns of `participants`, in order."""
    bounds = [f"{a}_{b}" for a in ATTRIBUTES for b in ("lo", "hi")]
    return ["participant", *ATTRIBUTES, *bounds]


def model_config(tree) -> ModelConfig:
    """The priors (`teachermodel.priors.ModelConfig`) recorded in a posterior file."""
    try:
        return ModelConfig.model_validate(json.loads(tree.attrs["config"])["model"])
    except (KeyError, TypeError, ValueError) as exc:
        raise StudyError(f"the posterior file's config attribute is not readable ({exc})") \
            from None


def n_actions(tree) -> int:
    """The task's action count recorded in a posterior file (``constant_data.n_actions``)."""
    try:
        return int(tree["constant_data"]["n_actions"].values)
    except KeyError:
        raise StudyError("the posterior file records no n_actions in constant_data") from None


def _one_person_design(n: int):
    """A `teachermodel.studydata.Design` of one participant and one action (no reports):
    all the prior needs to draw a new person."""
    import jax.numpy as jnp

    from teachermodel.studydata import Design

    one = jnp.ones((1, 1))
    return Design(
        rank=one, t_start=0.0 * one, duration=one, optimal=one > 0, action_mask=one > 0,
        session_participant=jnp.zeros(1, dtype=int),
        report_value=jnp.full((1, len(ATTRIBUTES)), 0.5),
        report_observed=jnp.zeros((1, len(ATTRIBUTES)), dtype=bool),
        participants=("new",), sessions=("new",), n_actions=n, has_reports=False,
    )


def new_participant(tree, seed, *, draws=None):
    """A new person from the population for each posterior draw.

    Parameters
    ----------
    tree
        A posterior `xarray.DataTree`.
    seed
        Seed (int, or a `numpy.random.Generator` that supplies it) of the new ``z`` and
        ``kappa_z`` (and the other per-person draws: σ_δ and ``answers_all``).
    draws
        Flat draw indices into ``chain × draw`` (C-order) to use; all when None.

    Returns
    -------
    dict of str to numpy.ndarray
        ``attributes`` [n, 5] (natural scale, `ATTRIBUTES` order), ``kappa`` [n],
        ``delay_shape`` [n], for the ``n`` draws.
    """
    import jax
    from numpyro.infer import Predictive

    from teachermodel.model import teacher_v1

    post = tree["posterior"].to_dataset()
    total = int(post.sizes["chain"]) * int(post.sizes["draw"])
    index = np.arange(total) if draws is None else np.atleast_1d(np.asarray(draws, dtype=int))
    population = {}
    for name, da in post.data_vars.items():
        if "participant" in da.dims:
            continue
        values = da.transpose(*SAMPLE_DIMS, ...).values
        population[name] = values.reshape(total, *values.shape[2:])[index]
    if isinstance(seed, np.random.Generator):
        seed = int(seed.integers(2**63))
    predictive = Predictive(teacher_v1, posterior_samples=population,
                            return_sites=["attributes", "kappa", "delay_shape"], parallel=True)
    out = predictive(jax.random.key(int(seed)), _one_person_design(n_actions(tree)),
                     config=model_config(tree), prior="population")
    return {"attributes": np.asarray(out["attributes"])[:, 0, :],
            "kappa": np.asarray(out["kappa"])[:, 0],
            "delay_shape": np.asarray(out["delay_shape"])[:, 0]}


def participants(tree, *, seed: int = 0) -> pd.DataFrame:
    """Posterior means and 90% intervals of each participant's attributes (see module doc).

    Parameters
    ----------
    tree
        A posterior `xarray.DataTree`.
    seed
        Seed of the ``new_participant`` row's draws (the table is deterministic given it).

    Returns
    -------
    pandas.DataFrame
        Columns `columns`; the fitted participants in file order, then ``population`` and
        ``new_participant``.
    """
    import arviz_stats as azs

    post = tree["posterior"].to_dataset()
    ids = [str(p) for p in post["participant"].values]
    clash = sorted(set(ids) & set(POPULATION_ROWS))
    if clash:
        raise StudyError(f"participant id(s) {', '.join(clash)} clash with the summary's "
                         "population rows; rename them in the study")
    attrs = post["attributes"].transpose(*SAMPLE_DIMS, "participant", "attribute")
    attrs = attrs.sel(attribute=list(ATTRIBUTES))
    mean = attrs.mean(SAMPLE_DIMS).values
    eti = azs.eti(attrs, prob=PROB, dim=list(SAMPLE_DIMS))
    lo = eti.sel(ci_bound="lower").values
    hi = eti.sel(ci_bound="upper").values
    rows = [(p, mean[i], lo[i], hi[i]) for i, p in enumerate(ids)]

    rows.append(_interval_row("population", _population_median(post)))
    rows.append(_interval_row("new_participant", new_participant(tree, seed)["attributes"]))

    records = []
    for label, m, low, high in rows:
        record = {"participant": label}
        record.update(dict(zip(ATTRIBUTES, map(float, m), strict=True)))
        for k, a in enumerate(ATTRIBUTES):
            record[f"{a}_lo"], record[f"{a}_hi"] = float(low[k]), float(high[k])
        records.append(record)
    return pd.DataFrame.from_records(records, columns=columns())


def _population_median(post) -> np.ndarray:
    """Per draw [n, 5]: the population median of each attribute on the natural scale."""
    from scipy.special import expit, ndtri

    from teachermodel.model import to_natural

    def flat(name):
        return post[name].transpose(*SAMPLE_DIMS, ...).values.reshape(
            -1, *post[name].shape[2:])

    order = [list(post["attribute"].values).index(a) for a in ATTRIBUTES]
    mu = flat("mu")[:, order]
    median = np.array(to_natural(mu))
    if "answers_all_share" in post:
        share = flat("answers_all_share")
        quantile = 0.5 / np.maximum(1.0 - share, 0.5)  # = 1 (→ median 1) once π ≥ 0.5
        skipping = expit(mu[:, 0] + flat("tau")[:, order][:, 0] * ndtri(quantile))
        median[:, 0] = np.where(share < 0.5, skipping, 1.0)
    return median


def _interval_row(label, draws):
    """(label, mean, lower, upper) over draws [n, 5], the interval by `arviz_stats.eti`."""
    import arviz_stats as azs
    import xarray as xr

    da = xr.DataArray(np.asarray(draws, dtype=float)[None], dims=("chain", "draw", "attribute"))
    eti = azs.eti(da, prob=PROB, dim=list(SAMPLE_DIMS))
    return (label, da.mean(SAMPLE_DIMS).values, eti.sel(ci_bound="lower").values,
            eti.sel(ci_bound="upper").values)
