"""The `latest` likelihood from sufficient statistics, shared by both likelihoods' fits.

`latest_statistics` reduces a batch of sessions to `LatestStatistics` per participant (counts
per rank level × outcome, the delays' count, Σ log δ and Σ (log δ)², strays by sign, the
exposure) under the `latest` assignment (`teachermodel.feedback.likelihood`);
`log_density_latest_from_statistics` is the log-likelihood of any assignment's statistics —
`latest`'s, or one drawn by `teachermodel.feedback.assignment` (then with the delays truncated
at ``max_delay``, as the `attribution` recursion's are).
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from teachermodel.attributes import Attributes
from teachermodel.feedback.likelihood import (
    DEFAULT_STRAY_RATE,
    assign_latest,
    delay_log_cdf,
    prepare_batch,
    session_outcome_log_probabilities,
    stray_log_probability,
)

__all__ = ["LatestStatistics", "latest_statistics", "log_density_latest_from_statistics"]

Array = Any

_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


class LatestStatistics(NamedTuple):
    """Sufficient statistics of the `latest` likelihood, per participant (P) — a JAX pytree.

    counts: [P, L, 3] actions per rank level ``k/(L-1)`` (L = n_actions) by outcome
        (0: +1, 1: -1, 2: none).
    n_delay: [P] answered actions (each has one delay δ > 0, from its first press);
        sum_log_delay, sum_sq_log_delay: [P] their Σ log δ and Σ (log δ)².
    n_stray_plus, n_stray_minus: [P] stray presses by sign.
    exposure: [P] Σ over the participant's sessions of the span (seconds).
    """

    counts: Array
    n_delay: Array
    sum_log_delay: Array
    sum_sq_log_delay: Array
    n_stray_plus: Array
    n_stray_minus: Array
    exposure: Array


def latest_statistics(
    rank,
    t_start,
    press_time,
    press_value,
    n_actions,
    *,
    action_mask=None,
    press_mask=None,
    participant=None,
    n_participants=None,
    span=None,
) -> LatestStatistics:
    """Sufficient statistics of the `latest` likelihood from sessions [S, N] / [S, M].

    ``participant`` [S] (int, default ``arange(S)``) maps sessions to participants 0..P-1,
    ``n_participants`` P (default ``max + 1``; must be given under ``jit``). Ranks must lie on
    the grid k/(n_actions - 1) (checked when the ranks are concrete; ValueError otherwise).
    A 1-D session is treated as [1, N].
    """
    arrays = [rank, t_start, press_time, press_value, action_mask, press_mask]
    if any(isinstance(x, jax.core.Tracer) for x in [*arrays, participant]):
        if n_participants is None:
            raise ValueError("latest_statistics under jit needs n_participants")
    else:  # validate on the host
        arrays = [None if x is None else np.atleast_2d(np.asarray(x)) for x in arrays]
        rank_np, amask_np = arrays[0].astype(float), arrays[4]
        amask_np = np.ones(rank_np.shape, bool) if amask_np is None else amask_np.astype(bool)
        level = rank_np * (n_actions - 1)
        off = amask_np & ~(np.abs(level - np.round(level)) <= 1e-6)
        if off.any() or (amask_np & ((rank_np < 0) | (rank_np > 1))).any():
            raise ValueError(f"ranks must lie on the grid k/{n_actions - 1} for latest_statistics")
        if participant is None:
            participant = np.arange(rank_np.shape[0])
        participant = np.asarray(participant, dtype=int)
        if n_participants is None:
            n_participants = int(participant.max()) + 1 if participant.size else 0
    sessions = (*arrays, None if span is None else jnp.atleast_1d(span))
    return _latest_statistics(
        sessions, participant, n_actions=n_actions, n_participants=n_participants
    )


@partial(jax.jit, static_argnames=("n_actions", "n_participants"))
def _latest_statistics(sessions, participant, *, n_actions, n_participants):
    """`latest_statistics` under ``jit``: ``sessions`` is what `prepare_batch` takes."""
    rank, t, amask, tau, phi, pmask, span = prepare_batch(*sessions)
    if participant is None:
        participant = jnp.arange(rank.shape[0])
    participant = jnp.asarray(participant, dtype=int)
    level = jnp.clip(jnp.round(rank * (n_actions - 1)).astype(int), 0, n_actions - 1)
    outcome, first, stray, delay = assign_latest(t, amask, tau, phi, pmask)
    p_actions = jnp.broadcast_to(participant[:, None], rank.shape)
    counts = (
        jnp.zeros((n_participants, n_actions, 3))
        .at[p_actions, level, outcome]
        .add(amask.astype(float))
    )
    pos = first  # delays are > 0 by the t_i < tau rule
    log_delay = jnp.log(jnp.where(pos, delay, 1.0))

    def per_participant(x):
        return jax.ops.segment_sum(jnp.sum(x, -1), participant, n_participants)

    return LatestStatistics(
        counts=counts,
        n_delay=per_participant(pos.astype(float)),
        sum_log_delay=per_participant(jnp.where(pos, log_delay, 0.0)),
        sum_sq_log_delay=per_participant(jnp.where(pos, log_delay**2, 0.0)),
        n_stray_plus=per_participant((stray & (phi > 0)).astype(float)),
        n_stray_minus=per_participant((stray & (phi < 0)).astype(float)),
        exposure=jax.ops.segment_sum(span, participant, n_participants),
    )


@partial(jax.jit, static_argnames=("n_actions",))
def log_density_latest_from_statistics(
    stats: LatestStatistics,
    attributes,
    kappa,
    delay_shape,
    n_actions,
    *,
    stray_rate=DEFAULT_STRAY_RATE,
    stray_plus=0.5,
    rates=None,
    max_delay=math.inf,
):
    """The log-likelihood per participant [P] of presses under the assignment that
    `LatestStatistics` summarise; attributes, ``kappa``, ``delay_shape`` (and ``rates``, as
    in `log_density_latest`) broadcast against [P].

    With the statistics of `latest_statistics` and the default ``max_delay`` this equals
    summing `log_density_latest` over each participant's sessions. With those of a sampled
    FIFO assignment (`teachermodel.feedback.assignment_statistics`) and the `attribution`
    likelihood's ``max_delay``, every delay density is truncated to (0, max_delay] as there,
    and the value is log p(presses, assignment | teacher)."""
    levels = jnp.arange(n_actions) / (n_actions - 1)
    lp = jnp.stack(
        session_outcome_log_probabilities(attributes, levels, kappa, n_actions, rates), -1
    )
    ll = jnp.sum(jnp.where(stats.counts > 0, stats.counts * lp, 0.0), (-2, -1))
    mean = jnp.asarray(Attributes(*attributes).delay, dtype=float)
    sigma = jnp.asarray(delay_shape, dtype=float)
    pos_m = mean > 0
    mu = jnp.log(jnp.where(pos_m, mean, 1.0)) - 0.5 * sigma**2
    n, s1, s2 = stats.n_delay, stats.sum_log_delay, stats.sum_sq_log_delay
    lognormal = (
        -s1
        - n * (jnp.log(sigma) + _HALF_LOG_2PI)
        - (s2 - 2.0 * mu * s1 + n * mu**2) / (2.0 * sigma**2)
    )
    atom = jnp.where(n > 0, -jnp.inf, 0.0)
    ll += jnp.where(pos_m, lognormal, atom) - n * delay_log_cdf(max_delay, mean, sigma)
    ll += stats.n_stray_plus * stray_log_probability(1, stray_rate, stray_plus)
    ll += stats.n_stray_minus * stray_log_probability(-1, stray_rate, stray_plus)
    return ll - jnp.asarray(stray_rate, dtype=float) * stats.exposure
