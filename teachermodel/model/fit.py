"""Fit `teacher_v2` to a study: ``fit_study(study, config, seed) -> DataTree``.

One call runs, from one seed (``jax.random.key(seed)`` split once per consumer):

1. MCMC (`teachermodel.model.sampling`).  The likelihood (``likelihood="auto"``): the exact
   `attribution` whenever some press could answer more than one action (its recursion's
   band exceeds 1), else `latest`, exact there.  `attribution` is sampled by
   `teachermodel.model.kernel.AssignmentGibbs` (NUTS within Gibbs over the press → action
   assignment; ``sampler="gibbs"``) or by NUTS on the marginal (``sampler="nuts"``, slow);
   `latest` by NUTS;
2. `arviz_base.from_numpyro` → ``posterior``, ``sample_stats``, ``log_likelihood``:
   ``feedback`` (dims chain, draw, participant: the log-likelihood of each participant's
   feedback, for leave-one-participant-out) and ``feedback_session`` (dims chain, draw,
   session: each session's, for leave-one-session-out, whose PSIS is reliable when each
   participant has many actions);
3. ``prior``: `numpyro.infer.Predictive` draws of every latent and deterministic site
   (drawn, with the prior predictive check, in a second thread while MCMC compiles);
4. ``posterior_predictive`` / ``prior_predictive``: the §4a statistics (frequency, delay,
   strictness, bias, accuracy per participant) of presses simulated with
   `teachermodel.feedback.sample_presses` on the study's own action sequences
   (`teachermodel.model.predictive`), for
   ``predictive_draws`` posterior draws (evenly spaced in each chain; the ``draw``
   coordinate holds their indices) and ``prior_draws`` prior draws;
5. ``observed_data``: the same §4a statistics of the observed presses, the `latest`
   sufficient statistics, the padded presses and (when present) the self-reports;
   ``constant_data``: the padded action sequences (rank, optimal, times) and session ids;
6. root attributes; `teachermodel.model.posterior.assemble` builds the tree.

Same study + same config + same seed ⇒ identical draws.

Parallel chains.  NumPyro runs chains in parallel on CPU only when XLA exposes several host
devices, which must be requested before JAX first touches a device:
``teachermodel.configure(cpu_devices=4)`` (the CLI's ``fit`` asks for ``max(4, cores)``).
When fewer devices than chains exist, `fit_study` draws the chains sequentially and records
``chain_method`` in the file: slower, and not the same draws (XLA compiles another program,
whose last-bit round-off NUTS amplifies; both are valid draws).
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from functools import partial

import jax
import numpy as np

from teachermodel import runtime
from teachermodel.errors import StudyError
from teachermodel.model import posterior, predictive, sampling
from teachermodel.model.config import FitConfig
from teachermodel.model.teacher_v2 import for_drawing, for_prior, teacher_v2
from teachermodel.study import arrays

__all__ = ["fit_study"]


def fit_study(study, config: FitConfig | None = None, seed: int = 0, *, progress_bar: bool = True):
    """Fit `teacher_v2` to ``study``; returns an `xarray.DataTree` (see the module docstring).

    Parameters
    ----------
    study
        A validated `teachermodel.study.logs.Study`.
    config
        `teachermodel.model.config.FitConfig` (default: population prior, the exact
        likelihood where presses can answer several actions, 4 × (1000 + 1000)).
    seed
        The one seed of the fit.
    progress_bar
        Show the progress bar (`teachermodel.model.progress`) on stderr.

    Raises
    ------
    StudyError
        The prior mode needs self-reports the study lacks, or the data cannot be fitted.
    """
    runtime.ensure_configured()
    config = FitConfig() if config is None else config
    if config.prior != "population" and study.self_reports is None:
        raise StudyError(
            f"prior mode '{config.prior}' needs self-reports; the study has none", file=study.path
        )
    # the spec as the model uses it under this prior mode (what the file records)
    config = config.model_copy(update={"model": for_prior(config.model, config.prior)})
    data = arrays.from_study(study)
    band = data.attribution_band(config.model.attribution.max_delay)
    if config.likelihood == "auto":
        likelihood = "attribution" if band > 1 else "latest"
        config = config.model_copy(update={"likelihood": likelihood})
    actions = data.actions
    model = partial(
        teacher_v2, config=config.model, prior=config.prior, likelihood=config.likelihood
    )
    k_mcmc, k_prior, k_prior_pc, k_post_pc = jax.random.split(jax.random.key(seed), 4)

    forward = partial(model, config=for_drawing(config.model))
    draw_prior = predictive.prior_sampler(forward, k_prior, actions, config.prior_draws)

    def prior_and_its_check():  # runs no NumPyro handler (their stack is global)
        prior = draw_prior()
        prior = {k: prior[k] for k in posterior.saved_sites(prior)}
        room = predictive.max_strays(actions, prior["stray_rate"])
        return (
            prior,
            room,
            predictive.statistics(k_prior_pc, actions, prior, np.arange(config.prior_draws), room),
        )

    # the prior and its predictive check do not depend on the posterior: a second thread
    # compiles and draws them (and so compiles the press simulator) while MCMC compiles,
    # which XLA does on one core
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="teachermodel-prior") as pool:
        prior_job = pool.submit(prior_and_its_check)
        sampled = sampling.sample(data, config, model, k_mcmc, progress_bar=progress_bar)
        prior, room, prior_pc = prior_job.result()
    samples = {k: np.asarray(v) for k, v in sampled.mcmc.get_samples(group_by_chain=True).items()}
    per_chain = max(1, min(config.draws, math.ceil(config.predictive_draws / config.chains)))
    picks = np.unique(np.linspace(0, config.draws - 1, per_chain).round().astype(int))
    posterior_picks = {k: v[:, picks] for k, v in samples.items()}
    # the same room as the prior's (one compiled simulator) unless the posterior needs more
    room = max(room, predictive.max_strays(actions, posterior_picks["stray_rate"]))
    return posterior.assemble(
        study=study,
        data=data,
        config=config,
        sampled=sampled,
        prior={k: v for k, v in prior.items() if k in samples},
        prior_predictive=prior_pc,
        posterior_predictive=predictive.statistics(
            k_post_pc, actions, posterior_picks, picks, room
        ),
        seed=seed,
        band=band,
    )
