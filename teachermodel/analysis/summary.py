"""Posterior summaries of the five attributes (``teachermodel summary``).

`participants` gives one row per fitted participant: the posterior **mean** of each attribute
on its natural scale (frequency, delay in seconds, strictness, bias, accuracy) and the
**90% equal-tailed interval** (the 5% and 95% posterior quantiles, `arviz_stats.eti` with
``prob=0.9``; note that ArviZ's own default is 89%).  Columns::

    participant, frequency, delay, strictness, bias, accuracy,        (posterior means)
    frequency_lo, frequency_hi, delay_lo, delay_hi, ..., accuracy_hi  (90% interval)
    answers_all                                                       P(F > 0.99)

— the same attribute names as `teachermodel.study.extract.extract`, so the two tables line up.
``answers_all`` is the posterior probability that the person answers (nearly) every action,
``ANSWERS_ALL`` = 0.99 (teacher_v2 has no point mass at F = 1).  Two rows follow the
participants:

- ``population``: the attributes of the population's typical person, θ = mu (for delay,
  strictness and accuracy the population median; F and B are derived from η and Δ together);
- ``new_participant``: the posterior predictive of a person not in the study — per posterior
  draw a fresh ``z ~ N(0, I)`` through the model itself (`new_participant`).  Its interval
  is wide by design: it is the spread of people, not an uncertainty about one person.

`new_participant` is shared with `teachermodel.training.teacher.SimulatedTeacher.from_posterior`: it
runs `teachermodel.model.teacher_v2.teacher_v2` (prior ``"population"``, no data) with the posterior
draws of every population-level site fixed, so the hierarchy (θ = μ + diag(τ)·L·z, the
bounded κ) is never re-implemented here.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError
from teachermodel.model.posterior import SAMPLE_DIMS
from teachermodel.model.spec import ModelConfig

__all__ = [
    "ANSWERS_ALL",
    "PROB",
    "POPULATION_ROWS",
    "columns",
    "model_config",
    "n_actions",
    "new_participant",
    "participants",
]

PROB = 0.9
"""Probability of the equal-tailed interval every summary reports."""

ANSWERS_ALL = 0.99
"""Frequency above which a person counts as answering every action (the ``answers_all``
column)."""

POPULATION_ROWS = ("population", "new_participant")
"""Participant labels of the rows after the fitted participants."""


def columns() -> list[str]:
    """The columns of `participants`, in order."""
    bounds = [f"{a}_{b}" for a in ATTRIBUTES for b in ("lo", "hi")]
    return ["participant", *ATTRIBUTES, *bounds, "answers_all"]


def model_config(tree) -> ModelConfig:
    """The priors (`teachermodel.model.spec.ModelConfig`) recorded in a posterior file."""
    try:
        return ModelConfig.model_validate(json.loads(tree.attrs["config"])["model"])
    except (KeyError, TypeError, ValueError) as exc:
        raise StudyError(f"the posterior file's config attribute is not readable ({exc})") from None


def n_actions(tree) -> int:
    """The task's action count recorded in a posterior file (``constant_data.n_actions``)."""
    try:
        return int(tree["constant_data"]["n_actions"].values)
    except KeyError:
        raise StudyError("the posterior file records no n_actions in constant_data") from None


def _one_person_design(n: int):
    """A `teachermodel.study.arrays.SessionActions` of one participant and one action (no reports):
    all the prior needs to draw a new person."""
    import jax.numpy as jnp

    from teachermodel.study.arrays import SessionActions

    one = jnp.ones((1, 1))
    return SessionActions(
        rank=one,
        t_start=0.0 * one,
        duration=one,
        optimal=one > 0,
        action_mask=one > 0,
        session_participant=jnp.zeros(1, dtype=int),
        report_value=jnp.full((1, len(ATTRIBUTES)), 0.5),
        report_observed=jnp.zeros((1, len(ATTRIBUTES)), dtype=bool),
        participants=("new",),
        sessions=("new",),
        n_actions=n,
        has_reports=False,
    )


def new_participant(tree, seed, *, draws=None):
    """A new person from the population for each posterior draw.

    Parameters
    ----------
    tree
        A posterior `xarray.DataTree`.
    seed
        Seed (int, or a `numpy.random.Generator` that supplies it) of the new ``z`` and
        ``kappa_z`` (and σ_δ).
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

    from teachermodel import runtime
    from teachermodel.model.teacher_v2 import teacher_v2

    runtime.ensure_configured()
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
    predictive = Predictive(
        teacher_v2,
        posterior_samples=population,
        return_sites=["attributes", "kappa", "delay_shape"],
        parallel=True,
    )
    out = predictive(
        jax.random.key(int(seed)),
        _one_person_design(n_actions(tree)),
        config=model_config(tree),
        prior="population",
    )
    return {
        "attributes": np.asarray(out["attributes"])[:, 0, :],
        "kappa": np.asarray(out["kappa"])[:, 0],
        "delay_shape": np.asarray(out["delay_shape"])[:, 0],
    }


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
        raise StudyError(
            f"participant id(s) {', '.join(clash)} clash with the summary's "
            "population rows; rename them in the study"
        )
    attrs = post["attributes"].transpose(*SAMPLE_DIMS, "participant", "attribute")
    attrs = attrs.sel(attribute=list(ATTRIBUTES))
    mean = attrs.mean(SAMPLE_DIMS).values
    eti = azs.eti(attrs, prob=PROB, dim=list(SAMPLE_DIMS))
    lo = eti.sel(ci_bound="lower").values
    hi = eti.sel(ci_bound="upper").values
    above = (attrs.sel(attribute="frequency") > ANSWERS_ALL).mean(SAMPLE_DIMS).values
    rows = [(p, mean[i], lo[i], hi[i], above[i]) for i, p in enumerate(ids)]

    rows.append(_interval_row("population", _population_median(post)))
    rows.append(_interval_row("new_participant", new_participant(tree, seed)["attributes"]))

    records = []
    for label, m, low, high, share in rows:
        record = {"participant": label}
        record.update(dict(zip(ATTRIBUTES, map(float, m), strict=True)))
        for k, a in enumerate(ATTRIBUTES):
            record[f"{a}_lo"], record[f"{a}_hi"] = float(low[k]), float(high[k])
        record["answers_all"] = float(share)
        records.append(record)
    return pd.DataFrame.from_records(records, columns=columns())


def _population_median(post) -> np.ndarray:
    """Per draw [n, 5]: the attributes at θ = mu on the natural scale."""
    from teachermodel.model.teacher_v2 import to_natural

    mu = post["mu"].transpose(*SAMPLE_DIMS, "attribute").sel(attribute=list(ATTRIBUTES))
    return np.asarray(to_natural(mu.values.reshape(-1, len(ATTRIBUTES))))


def _interval_row(label, draws):
    """(label, mean, lower, upper, P(F > 0.99)) over draws [n, 5], the interval by
    `arviz_stats.eti`."""
    import arviz_stats as azs
    import xarray as xr

    da = xr.DataArray(np.asarray(draws, dtype=float)[None], dims=("chain", "draw", "attribute"))
    eti = azs.eti(da, prob=PROB, dim=list(SAMPLE_DIMS))
    return (
        label,
        da.mean(SAMPLE_DIMS).values,
        eti.sel(ci_bound="lower").values,
        eti.sel(ci_bound="upper").values,
        np.mean(np.asarray(draws)[:, 0] > ANSWERS_ALL),
    )
