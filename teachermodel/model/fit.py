"""Fit `teacher_v2` to a study with NUTS: ``fit_study(study, config, seed) -> DataTree``.

One call runs, from one seed (``jax.random.key(seed)`` split once per consumer):

1. MCMC (`numpyro.infer.MCMC`), ``chains`` chains, each started at the median of 15 prior
   draws of its own (`init_to_median`: dispersed, but away from the prior's far corners where
   a chain started uniformly in [−2, 2] could settle in a minor mode), with one progress bar
   over all chains (`teachermodel.model.progress`).  The likelihood (``likelihood="auto"``):
   the exact `attribution` whenever some press could answer more than one action (its
   recursion's band exceeds 1), else `latest`, exact there.  `attribution` is sampled by
   `teachermodel.model.kernel.AssignmentGibbs` (NUTS within Gibbs over the press → action
   assignment; ``sampler="gibbs"``) or by NUTS on the marginal (``sampler="nuts"``, slow);
   `latest` by NUTS;
2. `arviz_base.from_numpyro` → ``posterior``, ``sample_stats``, ``log_likelihood``:
   ``feedback`` (dims chain, draw, participant: the log-likelihood of each participant's
   feedback, for leave-one-participant-out) and ``feedback_session`` (dims chain, draw,
   session: each session's, for leave-one-session-out, whose PSIS is reliable when each
   participant has many actions);
3. ``prior``: `numpyro.infer.Predictive` draws of every latent and deterministic site;
4. ``posterior_predictive`` / ``prior_predictive``: the §4a statistics (frequency, delay,
   strictness, bias, accuracy per participant) of presses simulated with
   `teachermodel.feedback.sample_presses` on the study's own action sequences
   (`teachermodel.model.predictive`), for
   ``predictive_draws`` posterior draws (evenly spaced in each chain; the ``draw``
   coordinate holds their indices) and ``prior_draws`` prior draws;
5. ``observed_data``: the same §4a statistics of the observed presses, the `latest`
   sufficient statistics, the padded presses and (when present) the self-reports;
   ``constant_data``: the padded action sequences (rank, optimal, times) and session ids;
6. root attributes (see `teachermodel.model.posterior`).

Same study + same config + same seed ⇒ identical draws.

Parallel chains.  NumPyro runs chains in parallel on CPU only when XLA exposes several host
devices, which must be requested before JAX first touches a device:
``teachermodel.configure(cpu_devices=4)`` (the CLI's ``fit`` asks for ``max(4, cores)``).
When fewer devices than chains exist, `fit_study` draws the chains sequentially and records
``chain_method`` in the file: slower, and not the same draws (XLA compiles another program,
whose last-bit round-off NUTS amplifies; both are valid draws).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from datetime import UTC, datetime
from functools import partial
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
from numpyro.infer import MCMC, NUTS, Predictive, init_to_median
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from teachermodel import __version__, runtime
from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError, from_validation
from teachermodel.model import predictive, progress
from teachermodel.model.kernel import AssignmentGibbs
from teachermodel.model.spec import MODEL_NAME, MODEL_VERSION, ModelConfig
from teachermodel.model.spec import load as load_priors
from teachermodel.model.teacher_v2 import DIMS, feedback_log_likelihood, for_prior, teacher_v2
from teachermodel.study import arrays

__all__ = ["FitConfig", "chain_devices", "fit_study", "make_config"]

#: NUTS statistics kept in ``sample_stats`` (ArviZ renames them: lp, step_size, n_steps, …)
_EXTRA_FIELDS = ("diverging", "accept_prob", "energy", "potential_energy", "num_steps",
                 "adapt_state.step_size")
#: sites left out of the file: the standard normals (and their centred versions), which
#: ``theta``, ``kappa`` and ``delay_shape`` determine given the population draws
_NOT_SAVED = ("z", "z_rest", "theta_centred", "kappa_z", "delay_shape_z", "delay_shape_eta")



class FitConfig(BaseModel):
    """Everything that determines a fit besides the study and the seed (recorded in the file).

    ``model`` defaults to ``models/fit/teacher_v2.toml``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    prior: Literal["population", "self-report", "calibrated"] = "population"
    likelihood: Literal["auto", "latest", "attribution"] = Field(
        "auto", description="auto: attribution where some press can answer several actions")
    sampler: Literal["gibbs", "nuts"] = Field(
        "gibbs", description="for attribution: NUTS within Gibbs over the assignment, or "
        "NUTS on the marginal")
    chains: int = Field(4, ge=1)
    warmup: int = Field(1000, ge=1)
    draws: int = Field(1000, ge=1, description="kept draws per chain")
    target_accept: float = Field(0.9, gt=0.0, lt=1.0)
    max_tree_depth: int = Field(10, ge=1, le=15)
    predictive_draws: int = Field(200, ge=1, description="posterior draws simulated for PPC")
    prior_draws: int = Field(500, ge=1)
    model: ModelConfig = Field(default_factory=load_priors)


def chain_devices() -> int:
    """The CPU devices a fit asks for: ``max(4, cores)``, so 4 chains run in parallel."""
    return max(4, os.cpu_count() or 1)


def make_config(model_file=None, **settings) -> FitConfig:
    """A `FitConfig` from keyword settings and an optional model spec file; bad values
    raise `StudyError`."""
    try:
        return FitConfig(model=load_priors(model_file), **settings)
    except ValidationError as exc:
        raise from_validation(exc, "fit setting") from None


def fit_study(study, config: FitConfig | None = None, seed: int = 0, *, progress_bar: bool = True):
    """Fit `teacher_v2` to ``study``; returns an `xarray.DataTree` (see the module docstring).

    Parameters
    ----------
    study
        A validated `teachermodel.study.logs.Study`.
    config
        `FitConfig` (default: population prior, latest likelihood, 4 × (1000 + 1000)).
    seed
        The one seed of the fit.
    progress_bar
        Show the progress bar (`teachermodel.model.progress`) on stderr.

    Raises
    ------
    StudyError
        The prior mode needs self-reports the study lacks, or the data cannot be fitted.
    """
    import arviz_base

    runtime.ensure_configured()
    config = FitConfig() if config is None else config
    if config.prior != "population" and study.self_reports is None:
        raise StudyError(f"prior mode '{config.prior}' needs self-reports; the study has none",
                         file=study.path)
    # the spec as the model uses it under this prior mode (what the file records)
    config = config.model_copy(update={"model": for_prior(config.model, config.prior)})
    data = arrays.from_study(study)
    max_delay = config.model.attribution.max_delay
    band = data.attribution_band(max_delay)
    if config.likelihood == "auto":
        likelihood = "attribution" if band > 1 else "latest"
        config = config.model_copy(update={"likelihood": likelihood})
    design = data.design
    sampler = "assignment-gibbs" if (config.likelihood == "attribution"
                                     and config.sampler == "gibbs") else "nuts"
    observed = (data.latest if sampler == "assignment-gibbs"
                else data.observations(config.likelihood, max_delay))
    model = partial(teacher_v2, config=config.model, prior=config.prior,
                    likelihood=config.likelihood)
    keys = jax.random.split(jax.random.key(seed), 4)
    k_mcmc, k_prior, k_prior_pc, k_post_pc = keys

    chain_method = "parallel" if jax.local_device_count() >= config.chains else "sequential"
    bar = progress.FitProgress(config.chains, config.warmup, config.draws)
    options = dict(init_strategy=init_to_median(num_samples=15),
                   target_accept_prob=config.target_accept,
                   max_tree_depth=config.max_tree_depth)
    kernel = (progress.ReportingNUTS(model, report=bar.report, **options) if progress_bar
              else NUTS(model, **options))
    extra_fields, args = _EXTRA_FIELDS, (design, observed)
    if sampler == "assignment-gibbs":
        # starts from the latest assignment's statistics; every iteration draws a new one
        kernel = AssignmentGibbs(kernel)
        # ... and reads each draw's exact per-session log-likelihood off its recursion
        extra_fields = (*_EXTRA_FIELDS, "shift_accepted", "log_likelihood")
        args = (*args, data.attribution(max_delay))
    mcmc = MCMC(kernel, num_warmup=config.warmup, num_samples=config.draws,
                num_chains=config.chains, chain_method=chain_method, progress_bar=False)
    start = time.monotonic()
    with bar if progress_bar else contextlib.nullcontext():
        mcmc.run(k_mcmc, *args, extra_fields=extra_fields)
    # seconds of sampling without compiling: from the first iteration reported (without the
    # progress bar nothing is reported, and the time includes compiling)
    sampling_time = time.monotonic() - (bar.first_report or start)

    coords = _coords(design)
    # ArviZ's converter would trace the model once with values drawn from the prior (to
    # find observed sites), which compiles NumPyro's LKJ sampler (≈ 8 s CPU) for nothing:
    # we hand it an adapter without the model and add the log-likelihood ourselves.
    from arviz_base.io_numpyro import MCMCAdapter

    adapter = MCMCAdapter(mcmc)
    adapter.model = None
    tree = arviz_base.from_numpyro(adapter, coords=coords, dims=DIMS)
    samples = mcmc.get_samples(group_by_chain=True)
    if sampler == "assignment-gibbs":
        per_session = np.asarray(mcmc.get_extra_fields(group_by_chain=True)["log_likelihood"])
    else:
        per_session = _session_log_likelihood(samples, data, config)
    # each participant's feedback log-likelihood is the sum over their sessions
    sessions_of = np.asarray(design.session_participant)[:, None] == np.arange(
        design.n_participants)
    per_participant = per_session @ sessions_of
    samples = {k: np.asarray(v) for k, v in samples.items()}

    prior = _prior_draws(model, k_prior, design, config.prior_draws,
                         [name for name in samples if name not in _NOT_SAVED])
    per_chain = max(1, min(config.draws, math.ceil(config.predictive_draws / config.chains)))
    picks = np.unique(np.linspace(0, config.draws - 1, per_chain).round().astype(int))
    posterior_picks = {k: np.asarray(v)[:, picks] for k, v in samples.items()}
    room = predictive.max_strays(design, prior["stray_rate"], posterior_picks["stray_rate"])
    prior_pc = predictive.statistics(k_prior_pc, design, prior, np.arange(config.prior_draws),
                                     room)
    post_pc = predictive.statistics(k_post_pc, design, posterior_picks, picks, room)

    def dataset(values, sample_dims=None, **kw):
        return arviz_base.dict_to_dataset(
            values, coords=coords, dims=DIMS, inference_library=numpyro,
            sample_dims=sample_dims, **kw)

    groups = {name: tree[name].to_dataset() for name in ("posterior", "sample_stats")}
    groups["posterior"] = groups["posterior"].drop_vars(_NOT_SAVED, errors="ignore")
    groups["sample_stats"] = groups["sample_stats"].drop_vars(
        [v for v in groups["sample_stats"].data_vars if v.startswith("log_likelihood")])
    groups["posterior"].attrs["sampling_time"] = float(sampling_time)
    groups["log_likelihood"] = dataset({"feedback": per_participant,
                                        "feedback_session": per_session},
                                       skip_event_dims=True)
    groups["prior"] = dataset(prior)
    groups["prior_predictive"] = prior_pc
    groups["posterior_predictive"] = post_pc
    groups["observed_data"] = _observed_data(data, coords)
    groups["constant_data"] = _constant_data(design, coords)

    import xarray as xr

    out = xr.DataTree.from_dict(groups)
    out.attrs = {
        "teachermodel_version": __version__,
        "model_name": MODEL_NAME,
        "model_version": MODEL_VERSION,
        "prior_mode": config.prior,
        "likelihood": config.likelihood,
        "sampler": sampler,
        "attribution_band": int(band),
        "data_sha256": study.sha256,
        "config": json.dumps(config.model_dump(mode="json"), sort_keys=True),
        "seed": int(seed),
        "created_at": datetime.now(UTC).isoformat(timespec="seconds"),
        "study": str(study.path),
        "chain_method": chain_method,
        "divergences": int(np.asarray(tree["sample_stats"]["diverging"]).sum()),
    }
    return out


def _session_log_likelihood(samples, data, config) -> np.ndarray:
    """The feedback log-likelihood of each session at every posterior draw [C, D, S]: for
    `attribution` the exact marginal over assignments (the assignment sampler computes it as
    it goes, `AssignmentGibbsState.log_likelihood`)."""
    design = data.design
    observed = (data.session_statistics() if config.likelihood == "latest"
                else data.observations("attribution", config.model.attribution.max_delay))

    @jax.jit
    def one(theta, kappa, delay_shape, stray_rate):
        return feedback_log_likelihood(
            design, observed, theta, kappa, delay_shape, stray_rate,
            likelihood=config.likelihood, config=config.model, per_session=True)

    names = ("theta", "kappa", "delay_shape", "stray_rate")
    chains, draws = np.shape(samples["theta"])[:2]
    flat = [jnp.reshape(samples[k], (chains * draws, *np.shape(samples[k])[2:])) for k in names]
    out = jax.lax.map(lambda x: one(*x), tuple(flat), batch_size=64)
    return np.asarray(out).reshape(chains, draws, -1)


def _coords(design) -> dict:
    n = design.n_actions
    return {
        "participant": list(design.participants),
        "attribute": list(ATTRIBUTES),
        "attribute2": list(ATTRIBUTES),
        "session": np.arange(len(design.sessions)),
        "action": np.arange(design.rank.shape[-1]),
        "rank_level": np.arange(n) / (n - 1),
        "outcome": ["+1", "-1", "none"],
    }


def _prior_draws(model, key, design, n: int, names) -> dict:
    """``n`` prior draws of the sites ``names``, shaped [1, n, ...].

    One jitted, vectorised call (``Predictive(parallel=True)`` under `jax.jit`): half the
    time of running it op by op (≈ 13 s against 26 s for the bundled study on 2 cores,
    mostly compiling NumPyro's LKJ sampler), and a compiled program that JAX's persistent
    cache keeps for the next fit of the same shapes.  The design is an argument of the
    program, not a constant in it, so that program serves every study of those shapes (and
    prior mode), whatever its actions.
    """
    predictive = Predictive(model, num_samples=n, parallel=True)
    draws = jax.jit(lambda k, d: predictive(k, d))(key, design)
    return {name: np.asarray(draws[name])[None] for name in names}


def _observed_data(data, coords) -> object:
    import xarray as xr

    design, presses, latest = data.design, data.presses, data.latest
    stats = arrays.section4a_statistics(design, presses.time, presses.value, presses.mask)
    p = ("participant",)
    data_vars = {name: (p, np.asarray(v)) for name, v in stats.items()}
    data_vars["latest_counts"] = (("participant", "rank_level", "outcome"),
                                  np.asarray(latest.counts))
    for field in latest._fields[1:]:
        data_vars[f"latest_{field}"] = (p, np.asarray(getattr(latest, field)))
    data_vars["press_time"] = (("session", "press"), np.asarray(presses.time))
    data_vars["press_value"] = (("session", "press"), np.asarray(presses.value))
    data_vars["press_mask"] = (("session", "press"), np.asarray(presses.mask))
    if design.has_reports:
        reports = np.where(np.asarray(design.report_observed),
                           np.asarray(design.report_value), np.nan)
        data_vars["self_report"] = (("participant", "attribute"), reports)
    keep = {k: coords[k] for k in ("participant", "attribute", "session", "rank_level",
                                   "outcome")}
    return xr.Dataset(data_vars, coords=keep)


def _constant_data(design, coords) -> object:
    import xarray as xr

    sa = ("session", "action")
    participants = np.asarray(design.participants, dtype=object)
    data_vars = {
        "rank": (sa, np.asarray(design.rank)),
        "optimal": (sa, np.asarray(design.optimal)),
        "t_start": (sa, np.asarray(design.t_start)),
        "duration": (sa, np.asarray(design.duration)),
        "action_mask": (sa, np.asarray(design.action_mask)),
        "session_participant": (("session",),
                                participants[np.asarray(design.session_participant)]),
        "session_id": (("session",), np.asarray(design.sessions, dtype=object)),
        "n_actions": ((), design.n_actions),
    }
    keep = {k: coords[k] for k in ("session", "action")}
    return xr.Dataset(data_vars, coords=keep)

