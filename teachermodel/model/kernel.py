"""`AssignmentGibbs`: the exact `attribution` posterior by data augmentation (HMC within Gibbs).

Marginalising which action each press answers inside every gradient costs hundreds of times
`latest`; treating the first-in-first-out assignment as a discrete latent variable costs one
recursion per iteration instead.  Each iteration of `AssignmentGibbs`, for every chain:

1. **shift** — (every iteration of warm-up, then every `SHIFT_EVERY`-th) a Metropolis move
   per person that crosses the one-action-off mode: a person whose presses are all read as
   answering the action before (D too large by the spacing of actions) sits behind a valley
   of ~100 nats along D that neither Gibbs nor NUTS crosses.
   It proposes D′ = D + s·u·(±1), with s the person's median action spacing and u ~ U(¾, 5⁄4),
   and σ_δ′ = σ_δ·D/D′ (the same spread on the log scale), keeping the other attributes
   fixed, and accepts on the exact marginal likelihood (`teachermodel.feedback.forward_filter`)
   times the prior, with the Jacobian D/D′.  Given the population parameters people are
   independent, so all people are proposed at once and accepted one by one;
2. **assignment** — one exact draw of every session's assignment given θ by forward
   filtering (the recursion at the current θ, which the state carries) and backward sampling
   (`teachermodel.feedback.sample_assignment`), summarised as per-person sufficient
   statistics (`teachermodel.feedback.assignment_statistics`);
3. **NUTS** — one transition of every continuous parameter given those statistics, whose
   likelihood is `latest`'s statistics likelihood with delays truncated at ``max_delay``
   (the model's ``feedback`` argument is the statistics); then the forward recursion at the
   new θ, for the next iteration and as this draw's exact per-session log-likelihood
   (``log_likelihood``, what the fit stores for LOO).

Each step leaves p(θ, assignment | data) invariant, so the draws of θ are draws of the
`attribution` posterior.  The move in step 1 works in whatever coordinates the model samples
(non-centred ``z``, partly or fully centred θ, the self-report mode's ``z``; centred or
non-centred σ_δ): given the population parameters each person's θ and log σ_δ are an affine
function of that person's sampled values, whose 6 × 6 matrix one forward-mode derivative per
column (vectorised) gives.
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from numpyro.handlers import substitute, trace
from numpyro.infer.mcmc import MCMCKernel

from teachermodel import feedback as fb
from teachermodel.model.teacher_v2 import STRAY_PLUS, session_teachers

__all__ = ["AssignmentGibbs", "AssignmentGibbsState"]

Array = Any
#: the per-person sites that determine θ (in this order) and σ_δ, whichever the model has
THETA_SITES = ("z", "z_rest", "bias_xi", "theta_centred", "theta")
SHAPE_SITES = ("delay_shape_eta", "delay_shape_z")
_DELAY = 1  # θ's delay slot (log D)
JITTER = 0.25  # the shift's size is the spacing times U(1 - JITTER, 1 + JITTER)
SHIFT_EVERY = 10  # after warm-up, the shift move at every SHIFT_EVERY-th iteration


class AssignmentGibbsState(NamedTuple):
    """State of `AssignmentGibbs`: the inner NUTS state, the statistics of the current
    assignment, the share of people whose shift was accepted at this iteration, each
    person's median action spacing [P] (the shift's size), the weights and forward
    recursion (states kept) at the current values ``z`` — the next iteration's assignment
    draw starts from them, and ``log_likelihood`` reads each session's exact marginal off
    them (the fit's pointwise log-likelihood, at no extra cost) — and the key.  ``z``,
    ``diverging``, ``adapt_state`` … read through to the NUTS state, so ``extra_fields``
    name the same fields as for NUTS."""

    hmc_state: Any
    statistics: fb.LatestStatistics
    shift_accepted: Array
    spacing: Array
    weights: fb.AttributionWeights
    recursion: fb.Recursion
    rng_key: Array

    @property
    def log_likelihood(self):
        """The exact marginal log-likelihood of each session [S] at ``z``."""
        return self.recursion.log_likelihood

    @property
    def z(self):
        """The unconstrained values (NUTS's)."""
        return self.hmc_state.z

    @property
    def i(self):
        """The iteration (NUTS's)."""
        return self.hmc_state.i

    @property
    def diverging(self):
        """Whether NUTS's transition diverged."""
        return self.hmc_state.diverging

    @property
    def accept_prob(self):
        """NUTS's acceptance probability."""
        return self.hmc_state.accept_prob

    @property
    def mean_accept_prob(self):
        """NUTS's mean acceptance probability so far."""
        return self.hmc_state.mean_accept_prob

    @property
    def energy(self):
        """NUTS's energy."""
        return self.hmc_state.energy

    @property
    def potential_energy(self):
        """NUTS's potential energy (given the assignment)."""
        return self.hmc_state.potential_energy

    @property
    def num_steps(self):
        """NUTS's leapfrog steps."""
        return self.hmc_state.num_steps

    @property
    def adapt_state(self):
        """NUTS's adaptation state (step size, mass matrix)."""
        return self.hmc_state.adapt_state


class AssignmentGibbs(MCMCKernel):
    """HMC within Gibbs over the press → action assignment (see the module docstring).

    `MCMC.run` takes ``(actions, statistics, data)``: the
    `teachermodel.study.arrays.SessionActions`, the statistics of any assignment to start
    from (e.g. `latest`'s), and the sessions prepared for the recursion
    (`teachermodel.study.arrays.StudyData.attribution`); the model sees the first two.  As
    arguments (``jit_model_args=True``) rather than constants, one compiled program serves
    every study of the same shapes.

    Parameters
    ----------
    inner
        A `numpyro.infer.NUTS` (or `teachermodel.model.progress.ReportingNUTS`) of the
        model with ``likelihood="attribution"``, whose ``feedback`` argument takes
        `teachermodel.feedback.LatestStatistics`.
    shift
        Whether to make the shift move (step 1); without it, one recursion per iteration
        less, and chains can stay in the one-action-off mode.
    shift_every
        After warm-up, the shift move is made at every ``shift_every``-th iteration only
        (during warm-up at every one): a chain leaves the one-action-off mode early in
        warm-up (afterwards the move is almost never accepted), and each move costs a
        second recursion.  Any schedule fixed in advance keeps the posterior invariant.
    """

    def __init__(self, inner, *, shift: bool = True, shift_every: int = SHIFT_EVERY):
        self.inner = inner
        self._shift = shift
        self._shift_every = shift_every
        self._num_warmup = 0

    @property
    def model(self):
        """The inner kernel's model."""
        return self.inner.model

    @property
    def sample_field(self):
        """The field of the state MCMC collects: the unconstrained values ``z``."""
        return "z"

    @property
    def default_fields(self):
        """The fields MCMC collects by default."""
        return ("z", "diverging")

    @property
    def _sample_fn(self):  # MCMC re-initialises a kernel whose `_sample_fn` is None
        return self.inner._sample_fn

    def get_diagnostics_str(self, state):
        """NUTS's diagnostics of the inner state."""
        return self.inner.get_diagnostics_str(state.hmc_state)

    def postprocess_fn(self, model_args, model_kwargs):
        """Unconstrained values → constrained and deterministic sites (the inner kernel's)."""
        return self.inner.postprocess_fn(model_args[:2], model_kwargs)

    def init(self, rng_key, num_warmup, init_params, model_args, model_kwargs):
        """Initialise NUTS on the model given the statistics in ``model_args``."""
        key, k_inner = jax.random.split(rng_key)
        self._num_warmup = num_warmup
        hmc_state = self.inner.init(k_inner, num_warmup, init_params, model_args[:2], model_kwargs)
        actions, statistics, data = model_args
        weights, recursion = self._filter_at(hmc_state.z, actions, data)
        return AssignmentGibbsState(
            hmc_state, statistics, jnp.zeros(()), median_spacing(actions), weights, recursion, key
        )

    def sample(self, state, model_args, model_kwargs):
        """One iteration: shift, assignment, NUTS (see the module docstring)."""
        actions, _, data = model_args
        key, k_shift, k_draw = jax.random.split(state.rng_key, 3)
        i = state.hmc_state.i
        current = (state.hmc_state.z, state.weights, state.recursion, jnp.zeros(()))
        if self._shift:
            due = (i < self._num_warmup) | (i % self._shift_every == 0)
            z, weights, recursion, accepted = jax.lax.cond(
                due,
                partial(self._shift_move, spacing=state.spacing, actions=actions, data=data),
                lambda key, *current: current,
                k_shift,
                *current,
            )
        else:
            z, weights, recursion, accepted = current
        assignment = fb.sample_assignment(k_draw, data, weights, recursion)
        statistics = fb.assignment_statistics(
            data, assignment, actions.n_actions, actions.session_participant, actions.n_participants
        )
        args = (actions, statistics)
        hmc_state = self.inner.refresh(state.hmc_state._replace(z=z), args, model_kwargs)
        hmc_state = self.inner.sample(hmc_state, args, model_kwargs)
        weights, recursion = self._filter_at(hmc_state.z, actions, data)
        return state._replace(
            hmc_state=hmc_state,
            statistics=statistics,
            shift_accepted=accepted,
            weights=weights,
            recursion=recursion,
            rng_key=key,
        )

    # -- the pieces -------------------------------------------------------------------------

    def _local(self, z, actions):
        """θ [P, 5], log σ_δ [P], κ [P], λ and each person's log prior density [P] (every
        site in the participant plate) at the unconstrained values ``z``."""
        values = self.inner.get_constrain_fn()(z)
        sites = trace(substitute(self.model, data=values)).get_trace(actions, None)
        local = jnp.zeros(actions.n_participants)
        for site in sites.values():
            if site["type"] == "sample" and any(
                f.name == "participant" for f in site["cond_indep_stack"]
            ):
                local = local + site["fn"].log_prob(site["value"])
        return (
            sites["theta"]["value"],
            jnp.log(sites["delay_shape"]["value"]),
            sites["kappa"]["value"],
            sites["stray_rate"]["value"],
            local,
        )

    def _filter(self, actions, data, theta, log_shape, kappa, stray_rate):
        """Weights and forward recursion (states kept) of every session at θ."""
        attrs, k, shape, rates = session_teachers(actions, theta, kappa, jnp.exp(log_shape))
        weights = fb.attribution_weights(
            data,
            attrs,
            k,
            shape,
            actions.n_actions,
            stray_rate=stray_rate,
            stray_plus=STRAY_PLUS,
            rates=rates,
        )
        return weights, fb.forward_filter(data, weights, stray_rate, keep_states=True)

    def _filter_at(self, z, actions, data):
        """Weights and forward recursion (states kept) of every session at ``z``."""
        theta, log_shape, kappa, stray_rate, _ = self._local(z, actions)
        return self._filter(actions, data, theta, log_shape, kappa, stray_rate)

    def _shift_move(self, key, z, weights, recursion, accepted, *, spacing, actions, data):
        """The shift move from ``z`` (whose weights and recursion are given), and the
        weights and recursion at the state it leaves."""
        theta, log_shape, kappa, stray_rate, local = self._local(z, actions)
        k_sign, k_size, k_accept = jax.random.split(key, 3)
        n_p = actions.n_participants
        participant = actions.session_participant
        v, unflatten = _person_block(z)
        matrix = self._affine_matrix(z, actions, v, unflatten)  # [P, 6, 6]
        delay = jnp.exp(theta[:, _DELAY])
        size = jax.random.uniform(k_size, (n_p,), minval=1 - JITTER, maxval=1 + JITTER)
        proposed = (
            delay + jnp.where(jax.random.bernoulli(k_sign, 0.5, (n_p,)), 1.0, -1.0) * size * spacing
        )
        valid = proposed > 0
        step = jnp.log(jnp.where(valid, proposed, delay)) - theta[:, _DELAY]
        target = jnp.zeros((n_p, 6)).at[:, _DELAY].set(step).at[:, 5].set(-step)
        v_new = v + jnp.linalg.solve(matrix, target[..., None])[..., 0]
        z_new = unflatten(v_new)
        theta_new, log_shape_new, _, _, local_new = self._local(z_new, actions)
        weights_new, recursion_new = self._filter(
            actions, data, theta_new, log_shape_new, kappa, stray_rate
        )

        def per_person(r):
            return jax.ops.segment_sum(r.log_likelihood, participant, n_p)

        # Jacobian D / D' = e^(-step)
        log_ratio = local_new + per_person(recursion_new) - local - per_person(recursion) - step
        accept = valid & (jnp.log(jax.random.uniform(k_accept, (n_p,))) < log_ratio)
        z = unflatten(jnp.where(accept[:, None], v_new, v))
        weights, recursion = _select(
            accept[participant], (weights, recursion), (weights_new, recursion_new)
        )
        return z, weights, recursion, jnp.mean(accept.astype(float))

    def _affine_matrix(self, z, actions, v, unflatten):
        """∂(θ, log σ_δ)/∂(the person's sampled values) [P, 6, 6] (affine given the rest)."""

        def person(v_):
            theta, log_shape, *_ = self._local(unflatten(v_), actions)
            return jnp.concatenate([theta, log_shape[:, None]], -1)

        tangents = jnp.broadcast_to(jnp.eye(v.shape[-1])[:, None, :], (v.shape[-1], *v.shape))
        columns = jax.vmap(lambda t: jax.jvp(person, (v,), (t,))[1])(tangents)  # [6, P, 6]
        return jnp.moveaxis(columns, 0, -1)


def _person_block(z):
    """Each person's sampled values of θ and σ_δ as one [P, 6] array, and its inverse
    (which puts them back into a copy of ``z``)."""
    names = [n for n in THETA_SITES if n in z] + [n for n in SHAPE_SITES if n in z]
    scalar = [n for n in names if z[n].ndim == 1]  # σ_δ's site, ``bias_xi``
    widths = [1 if n in scalar else z[n].shape[-1] for n in names]
    v = jnp.concatenate([z[n][:, None] if n in scalar else z[n] for n in names], -1)
    if v.shape[-1] != 6:
        raise ValueError(f"the shift move needs θ and σ_δ per person; found {names}")
    bounds = np.cumsum([0, *widths])

    def unflatten(v_):
        out = dict(z)
        for n, lo, hi in zip(names, bounds[:-1], bounds[1:], strict=True):
            out[n] = v_[:, lo] if n in scalar else v_[:, lo:hi]
        return out

    return v, unflatten


def _select(use_second, first, second):
    """Per session, the weights and recursion of ``second`` where ``use_second`` [B], else
    of ``first`` (the session axis is the first one, but the last of ``alpha``, ``final``)."""

    def pick(a, b, axis=0):
        shape = [1] * a.ndim
        shape[axis] = -1
        return jnp.where(use_second.reshape(shape), b, a)

    (weights, recursion), (weights_b, recursion_b) = first, second
    last = ("alpha", "final")
    return (
        fb.AttributionWeights(*map(pick, weights, weights_b)),
        recursion._replace(
            **{
                f: pick(getattr(recursion, f), getattr(recursion_b, f), -1 if f in last else 0)
                for f in recursion._fields
            }
        ),
    )


def median_spacing(actions) -> Array:
    """Each person's median time between consecutive action starts [P] (seconds; 1 for a
    person with no two consecutive actions), in JAX (sorted by person, then gap)."""
    n_p = actions.n_participants
    valid = actions.action_mask[:, 1:] & actions.action_mask[:, :-1]
    gap = jnp.diff(actions.t_start, axis=1).ravel()
    person = jnp.where(valid, actions.session_participant[:, None], n_p).ravel()
    order = jnp.lexsort((gap, person))
    gap, person = gap[order], person[order]
    count = jax.ops.segment_sum(jnp.ones_like(gap), person, n_p + 1)[:n_p].astype(int)
    start = jnp.cumsum(count) - count
    low, high = start + (count - 1) // 2, start + count // 2
    last = gap.shape[0] - 1
    median = 0.5 * (gap[jnp.clip(low, 0, last)] + gap[jnp.clip(high, 0, last)])
    return jnp.where(count > 0, median, 1.0)
