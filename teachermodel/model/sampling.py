"""Sampling a fit's posterior: ``sample(data, config, model, key) -> Sampled``.

``chains`` chains, each started at the median of 15 prior draws of its own
(``init="median"``, `init_to_median`: dispersed, but away from the prior's far corners where a
chain started uniformly in [−2, 2] (``init="uniform"``) could settle in a minor mode), with
one progress bar over all chains
(`teachermodel.model.progress`).  `attribution` is sampled by
`teachermodel.model.kernel.AssignmentGibbs` (NUTS within Gibbs over the press → action
assignment; ``sampler="gibbs"``), which also yields each draw's exact per-session
log-likelihood, or by NUTS on the marginal (``sampler="nuts"``, slow); `latest` by NUTS.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
from numpyro.infer import MCMC, NUTS, init_to_median, init_to_uniform

from teachermodel.model import progress
from teachermodel.model.kernel import AssignmentGibbs
from teachermodel.model.teacher_v2 import feedback_log_likelihood

__all__ = ["Sampled", "sample"]

#: NUTS statistics kept in ``sample_stats`` (ArviZ renames them: lp, step_size, n_steps, …)
EXTRA_FIELDS = (
    "diverging",
    "accept_prob",
    "energy",
    "potential_energy",
    "num_steps",
    "adapt_state.step_size",
)


@dataclass(frozen=True, kw_only=True)
class Sampled:
    """A finished MCMC run.

    Attributes
    ----------
    mcmc
        The `numpyro.infer.MCMC` object (samples, extra fields).
    sampler
        ``"assignment-gibbs"`` or ``"nuts"``.
    chain_method
        ``"parallel"`` or ``"sequential"`` (fewer CPU devices than chains).
    sampling_time
        Seconds of sampling without compiling (from the first reported iteration; without
        the progress bar, including compiling).
    session_log_likelihood
        The feedback log-likelihood of each session at every draw [chain, draw, session]
        (for `attribution` the exact marginal over assignments).
    """

    mcmc: MCMC
    sampler: str
    chain_method: str
    sampling_time: float
    session_log_likelihood: np.ndarray


def sample(data, config, model, key, *, progress_bar: bool = True) -> Sampled:
    """Run MCMC for ``model`` on ``data``.

    Parameters
    ----------
    data
        The study's `teachermodel.study.arrays.StudyData`.
    config
        `teachermodel.model.config.FitConfig` with its likelihood resolved (not ``"auto"``).
    model
        `teacher_v2` with its config, prior mode and likelihood bound.
    key
        JAX key of the run.
    progress_bar
        Show the progress bar on stderr.
    """
    actions = data.actions
    max_delay = config.model.attribution.max_delay
    sampler = (
        "assignment-gibbs"
        if (config.likelihood == "attribution" and config.sampler == "gibbs")
        else "nuts"
    )
    observed = (
        data.latest
        if sampler == "assignment-gibbs"
        else data.observations(config.likelihood, max_delay)
    )
    chain_method = "parallel" if jax.local_device_count() >= config.chains else "sequential"
    bar = progress.FitProgress(config.chains, config.warmup, config.draws)
    init = init_to_median(num_samples=15) if config.init == "median" else init_to_uniform()
    options = dict(
        init_strategy=init,
        target_accept_prob=config.target_accept,
        max_tree_depth=config.max_tree_depth,
    )
    kernel = (
        progress.ReportingNUTS(model, report=bar.report, **options)
        if progress_bar
        else NUTS(model, **options)
    )
    extra_fields, args = EXTRA_FIELDS, (actions, observed)
    if sampler == "assignment-gibbs":
        # starts from the latest assignment's statistics; every iteration draws a new one
        kernel = AssignmentGibbs(kernel)
        # ... and reads each draw's exact per-session log-likelihood off its recursion
        extra_fields = (*EXTRA_FIELDS, "shift_accepted", "log_likelihood")
        args = (*args, data.attribution(max_delay))
    mcmc = MCMC(
        kernel,
        num_warmup=config.warmup,
        num_samples=config.draws,
        num_chains=config.chains,
        chain_method=chain_method,
        progress_bar=False,
    )
    start = time.monotonic()
    with bar if progress_bar else contextlib.nullcontext():
        mcmc.run(key, *args, extra_fields=extra_fields)
    sampling_time = time.monotonic() - (bar.first_report or start)
    if sampler == "assignment-gibbs":
        per_session = np.asarray(mcmc.get_extra_fields(group_by_chain=True)["log_likelihood"])
    else:
        per_session = _session_log_likelihood(mcmc.get_samples(group_by_chain=True), data, config)
    return Sampled(
        mcmc=mcmc,
        sampler=sampler,
        chain_method=chain_method,
        sampling_time=float(sampling_time),
        session_log_likelihood=per_session,
    )


def _session_log_likelihood(samples, data, config) -> np.ndarray:
    """The feedback log-likelihood of each session at every posterior draw [C, D, S]."""
    actions = data.actions
    observed = (
        data.session_statistics()
        if config.likelihood == "latest"
        else data.observations("attribution", config.model.attribution.max_delay)
    )

    @jax.jit
    def one(theta, kappa, delay_shape, stray_rate):
        return feedback_log_likelihood(
            actions,
            observed,
            theta,
            kappa,
            delay_shape,
            stray_rate,
            likelihood=config.likelihood,
            config=config.model,
            per_session=True,
        )

    names = ("theta", "kappa", "delay_shape", "stray_rate")
    chains, draws = np.shape(samples["theta"])[:2]
    flat = [jnp.reshape(samples[k], (chains * draws, *np.shape(samples[k])[2:])) for k in names]
    out = jax.lax.map(lambda x: one(*x), tuple(flat), batch_size=64)
    return np.asarray(out).reshape(chains, draws, -1)
