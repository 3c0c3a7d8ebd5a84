"""The press → action assignment as a latent variable: draw it from its exact conditional
given one teacher per session, and summarise it as sufficient statistics (JAX, jit-able).

`sample_assignment` is the backward pass of forward filtering–backward sampling over the
`teachermodel.feedback.attribution` recursion: from the states that `forward_filter` keeps
after every press, it draws the last state, then, press by press from the last, whether the
press was a stray or which candidate it answered, together with the state before it — each
choice in proportion to its weight, so the whole assignment is an exact draw from
p(assignment | presses, teacher) over the first-in-first-out assignments with delays up to
``max_delay``. Values only (no gradient); O(M · band) per session.

`assignment_statistics` turns an assignment into `teachermodel.feedback.LatestStatistics`
(counts per rank level × outcome, the answers' delays, strays by sign, exposure), so that
``log_density_latest_from_statistics(..., max_delay=max_delay)`` is log p(presses,
assignment | teacher) — the same function `latest` uses with its one fixed assignment.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from teachermodel.feedback.attribution import NEG, AttributionWeights, Recursion
from teachermodel.feedback.candidates import AttributionData
from teachermodel.feedback.statistics import LatestStatistics

__all__ = ["Assignment", "assignment_statistics", "sample_assignment"]

Array = Any


class Assignment(NamedTuple):
    """One assignment of B sessions' presses [B, M]: ``answered`` (the press answers an
    action; False for strays and padding) and ``action`` (the 0-based action it answers;
    meaningless where not answered), ``candidate`` (its candidate index k, for
    ``data.log_delay``)."""

    answered: Array
    action: Array
    candidate: Array


def sample_assignment(
    key, data: AttributionData, weights: AttributionWeights, recursion: Recursion
) -> Assignment:
    """Draw each session's assignment from p(assignment | presses, teacher).

    Parameters
    ----------
    key
        A JAX random key.
    data, weights
        The sessions and one teacher's log-weights (`prepare_attribution`,
        `attribution_weights`).
    recursion
        `forward_filter` of the same ``data`` and ``weights`` with ``keep_states=True``.
    """
    band = data.band
    offs = jnp.arange(band + 1)
    n_batch, n_press = data.value.shape
    # one uniform per choice, never 0 (a zero-weight first option is never picked)
    uniform = jax.random.uniform(key, (n_press + 1, n_batch), minval=1e-12)
    state = _categorical(uniform[-1], recursion.final)  # [B]
    alpha0 = jnp.broadcast_to(jnp.where(offs == band, 0.0, NEG)[:, None], (band + 1, n_batch))
    # the state before press j: after press j - 1 (alpha0 before the first)
    alpha_prev = jnp.concatenate([alpha0[None], recursion.alpha[:-1]], 0)  # [M, K+1, B]
    p_new = recursion.at_states
    p_old = jnp.concatenate([jnp.zeros_like(p_new[:, :1]), p_new[:, :-1]], 1)

    def major(x):  # [B, M, ...] -> [M, ..., B]
        return jnp.moveaxis(x, 0, -1)

    def step(state, press):  # state [B]: index of the state after this press
        u, alpha, shift, p_new, p_old, lw, log_s = press
        answering = state >= 1
        k = jnp.maximum(state - 1, 0)  # the candidate an answer would be
        base = alpha - p_old  # [K+1, B] per previous state
        # a stray keeps the state: the same action (state + shift), or, from the aggregate,
        # any previous state that left the band
        stray = jnp.where(
            answering,
            jnp.where(offs[:, None] == state + shift, alpha, NEG),
            jnp.where(offs[:, None] <= shift, base + p_new[0], NEG),
        )
        lw_k = jnp.take_along_axis(lw, k[None], 0)[0]
        p_k = jnp.take_along_axis(p_new, k[None], 0)[0]
        answer = jnp.where(answering & (offs[:, None] <= k + shift), base + lw_k + p_k, NEG)
        logits = jnp.concatenate([log_s + stray, answer])  # [2(K+1), B]
        pick = _categorical(u, logits)
        answered = pick > band
        return jnp.where(answered, pick - band - 1, pick), (answered, k)

    inputs = (
        uniform[:-1],
        alpha_prev,
        *map(major, (data.shift, p_new, p_old, weights.answer, weights.stray)),
    )
    _, (answered, k) = jax.lax.scan(step, state, inputs, reverse=True)
    answered, k = answered.T & data.press_mask, k.T
    action = jnp.take_along_axis(data.candidate, k[..., None], -1)[..., 0]
    return Assignment(answered, action, k)


def _categorical(u, logits):
    """Index along axis 0 drawn in proportion to ``exp(logits)`` by inverting the cumulative
    sum at the uniforms ``u`` [B] (one uniform per draw: cheaper than Gumbel noise per
    option)."""
    weights = jnp.exp(logits - jnp.max(logits, 0))
    total = jnp.cumsum(weights, 0)
    return jnp.minimum(jnp.sum(total < u * total[-1], 0), logits.shape[0] - 1)


def assignment_statistics(
    data: AttributionData, assignment: Assignment, n_actions: int, participant, n_participants: int
) -> LatestStatistics:
    """`LatestStatistics` per participant of an assignment of B sessions; ``participant``
    [B] maps sessions to participants 0..P-1 (ranks on the grid k/(n_actions - 1))."""
    n_batch, n = data.rank.shape
    level = jnp.clip(jnp.round(data.rank * (n_actions - 1)).astype(int), 0, n_actions - 1)
    rows = jnp.broadcast_to(jnp.arange(n_batch)[:, None], assignment.action.shape)
    outcome = (
        jnp.full((n_batch, n), 2)
        .at[rows, jnp.where(assignment.answered, assignment.action, n)]
        .set(jnp.where(data.value > 0, 0, 1), mode="drop")
    )
    p_actions = jnp.broadcast_to(participant[:, None], (n_batch, n))
    counts = (
        jnp.zeros((n_participants, n_actions, 3))
        .at[p_actions, level, outcome]
        .add(data.action_mask.astype(float))
    )
    log_delay = jnp.take_along_axis(data.log_delay, assignment.candidate[..., None], -1)[..., 0]
    log_delay = jnp.where(assignment.answered, log_delay, 0.0)
    stray = data.press_mask & ~assignment.answered

    def per_participant(x):
        return jax.ops.segment_sum(jnp.sum(jnp.asarray(x, float), -1), participant, n_participants)

    return LatestStatistics(
        counts=counts,
        n_delay=per_participant(assignment.answered),
        sum_log_delay=per_participant(log_delay),
        sum_sq_log_delay=per_participant(log_delay**2),
        n_stray_plus=per_participant(stray & (data.value > 0)),
        n_stray_minus=per_participant(stray & (data.value < 0)),
        exposure=jax.ops.segment_sum(data.span, participant, n_participants),
    )
