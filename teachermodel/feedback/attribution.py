"""The `attribution` log-likelihood (JAX, jit-able): presses summed over which action each
answers. Inputs and conventions as in `teachermodel.feedback.likelihood` (padded batches of
sessions, strays, spans).

**attribution** (`log_density_attribution`): the assignment press -> action marginalised
exactly over all first-in-first-out assignments: each action is answered by at most one press,
assignments are monotone (a later press answers a later action), a press answers only an action
with ``t_i < tau <= t_i + max_delay``, unassigned presses are strays. A banded forward
recursion over presses (``scan``, the batch of sessions vectorised) whose state is the last
answered action: one of the ``band`` latest actions that started before the press, or an
aggregate of all earlier ones (with the silent actions up to the band folded in), so the sum
is exact for the given ``max_delay`` (``inf``: no limit, the band grows to the session).
Cost O(M · band²) per session, memory O(M · band).

The recursion is split in three so that a fit pays for each part only as often as it
changes: `teachermodel.feedback.candidates.prepare_attribution` (what depends only on the
data: which actions each press can answer, their delays, the recursion's indices; once per
fit; with `attribution_band`, the band the data need), `attribution_weights` (the
log-weights of every answer, silent action and stray under one teacher) and
`forward_filter` (the recursion; with ``keep_states`` it also returns the state after every
press, from which `teachermodel.feedback.assignment` samples an assignment backwards).

The latest assignment is one of the FIFO assignments (when its delays are at most
``max_delay``), so then ``attribution >= latest``. They
are equal exactly when no other FIFO assignment has positive weight, e.g. with no presses at
all, or with ``stray_rate = 0`` (strays cost e^-1000, i.e. 0 in float64) and exactly one press
in every interval ``(t_i, t_{i+1}]`` (then the only full matching is the latest one). They are
close when delays are far shorter than the spacing of actions and strays are rare: the
difference is the log of one plus the other assignments' weight relative to the latest one.
(Independent delays in the sampler can also cross, a later action answered first; the FIFO sum
leaves those orders out, which is negligible in the same regime.)
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from teachermodel.attributes import Attributes
from teachermodel.feedback.candidates import (
    AttributionData,
    attribution_band,
    prepare_attribution,
)
from teachermodel.feedback.likelihood import (
    DEFAULT_STRAY_RATE,
    delay_log_cdf,
    delay_log_density_of_log,
    per_session,
    prepare_presses,
    session_outcome_log_probabilities,
    stray_log_probability,
)

__all__ = [
    "AttributionWeights",
    "Recursion",
    "attribution_weights",
    "forward_filter",
    "log_density_attribution",
]

Array = Any
_TINY = 1e-300  # floor of linear-space sums (log ≈ -690)
NEG = -1e30  # "impossible" inside the recursion (finite: no NaN gradients)


class AttributionWeights(NamedTuple):
    """Log-weights of one teacher per session: ``answer`` [B, M, K] (press j answers
    candidate k: outcome probability of its sign times the truncated delay density; about
    -1e30 where not allowed), ``silent`` [B, N] (an action nobody answers; 0 for padding),
    ``stray`` [B, M] (press j answers nothing; 0 for padding)."""

    answer: Array
    silent: Array
    stray: Array


def attribution_weights(
    data: AttributionData,
    attributes,
    kappa,
    delay_shape,
    n_actions,
    *,
    stray_rate=DEFAULT_STRAY_RATE,
    stray_plus=0.5,
    rates=None,
) -> AttributionWeights:
    """`AttributionWeights` of one teacher per session (attributes, ``kappa``,
    ``delay_shape``, ``rates`` broadcast against [B]; ``stray_rate`` and ``stray_plus`` are
    scalars or [B]). The delay density of an answer is the LogNormal truncated to
    ``data.max_delay``."""
    lp_plus, lp_minus, lp_none = session_outcome_log_probabilities(
        attributes, data.rank, kappa, n_actions, rates
    )

    def gather(x):  # per action [B, N] -> per candidate [B, M, K]
        x = jnp.broadcast_to(x, data.rank.shape)
        return jnp.take_along_axis(x[:, None, :], data.candidate, -1)

    mean = per_session(Attributes(*attributes).delay)[..., None]  # [B, 1, 1]
    shape = per_session(delay_shape)[..., None]
    log_delay = delay_log_density_of_log(data.log_delay, mean, shape) - delay_log_cdf(
        data.max_delay, mean, shape
    )
    lp = jnp.where(data.value[..., None] > 0, gather(lp_plus), gather(lp_minus))
    answer = jnp.maximum(jnp.where(data.allowed, lp + log_delay, NEG), NEG)
    silent = jnp.where(data.action_mask, jnp.maximum(lp_none, NEG), 0.0)
    stray = jnp.where(
        data.press_mask,
        stray_log_probability(data.value, per_session(stray_rate), per_session(stray_plus)),
        0.0,
    )
    return AttributionWeights(answer, silent, jnp.broadcast_to(stray, data.value.shape))


class Recursion(NamedTuple):
    """What `forward_filter` computes per session: ``log_likelihood`` [B] (exposure term
    included), and with ``keep_states`` the states ``alpha`` [M, K + 1, B] after every
    press (``None`` otherwise), the cumulative silent log-weights ``silent_total`` at the
    states of each press ``at_states`` [B, M, K + 1], and ``final`` [K + 1, B], the log-weight
    of ending in each state after the last press."""

    log_likelihood: Array
    alpha: Array | None
    at_states: Array
    final: Array


def forward_filter(
    data: AttributionData, weights: AttributionWeights, stray_rate=0.0, *, keep_states: bool = False
) -> Recursion:
    """log Σ over FIFO assignments of each session, by a forward recursion over presses.

    The state after press j is the last answered action c, kept for the K candidates
    ``b_j < c <= h_j`` (``b_j = h_j - K``) plus one aggregate for ``c <= b_j`` (every action
    up to ``b_j`` resolved, the silent ones included). With P[c] = Σ_{l<=c} log silent[l],
    press j first moves the states that leave the band into the aggregate (the actions up to
    ``b_j`` they pass are silent: P[b_j] - P[c]), then either is a stray (c unchanged) or
    answers a candidate c' > c (the actions between are silent: P[c'-1] - P[c], a cumulative
    logsumexp over c). Padded presses leave the state unchanged. The scan runs over presses
    with the batch as the last (vectorised) axis. ``stray_rate`` (scalar or [B]) gives the
    exposure term ``-stray_rate · span``.
    """
    band = data.band
    lw, log_s = weights.answer, weights.stray
    cum = jnp.concatenate([jnp.zeros((lw.shape[0], 1)), jnp.cumsum(weights.silent, -1)], -1)
    p_new = jnp.take_along_axis(cum, data.state_index.reshape(lw.shape[0], -1), -1).reshape(
        data.state_index.shape
    )  # [B, M, K+1] P at the states after each press
    # P at the previous states: the previous press's new states (all c <= 0 before the first)
    p_old = jnp.concatenate([jnp.zeros_like(p_new[:, :1]), p_new[:, :-1]], 1)
    log_answer = lw + p_new[..., :-1]  # [B, M, K] with P[c' - 1]
    offs = jnp.arange(band + 1)

    def step(alpha, press):  # alpha [K+1, B]
        shift, p_new, p_old, log_answer, log_s = press
        src = offs[1:, None] + shift
        kept = jnp.where(src <= band, jnp.take_along_axis(alpha, jnp.minimum(src, band), 0), NEG)
        pooled = jax.nn.logsumexp(
            jnp.where(offs[:, None] <= shift, alpha + p_new[0] - p_old, NEG), axis=0
        )
        beta = (jnp.concatenate([pooled[None], kept]) - p_new)[:-1]
        top = jax.lax.stop_gradient(jnp.max(beta, 0))
        # Σ over c < c' in linear space relative to the largest term (a term below e^-690 of
        # it underflows to the floor: negligible, and the gradient stays finite)
        before = top + jnp.log(jnp.maximum(jnp.cumsum(jnp.exp(beta - top), 0), _TINY))
        answered = jnp.logaddexp(log_s + kept, log_answer + before)
        alpha = jnp.maximum(jnp.concatenate([(log_s + pooled)[None], answered]), NEG)
        return alpha, (alpha if keep_states else None)

    def major(x):  # [B, M, ...] -> [M, ..., B]
        return jnp.moveaxis(x, 0, -1)

    alpha0 = jnp.broadcast_to(
        jnp.where(offs == band, 0.0, NEG)[:, None], (band + 1, lw.shape[0])
    )  # before any press: c = 0
    alpha, states = jax.lax.scan(
        step, alpha0, tuple(map(major, (data.shift, p_new, p_old, log_answer, log_s)))
    )
    final = (cum[:, -1:] - p_new[:, -1]).T + alpha
    ll = jax.nn.logsumexp(final, 0) - jnp.asarray(stray_rate, dtype=float) * data.span
    return Recursion(ll, states, p_new, final)


def log_density_attribution(
    attributes,
    kappa,
    delay_shape,
    rank,
    t_start,
    press_time,
    press_value,
    n_actions,
    *,
    action_mask=None,
    press_mask=None,
    stray_rate=DEFAULT_STRAY_RATE,
    stray_plus=0.5,
    span=None,
    max_delay=math.inf,
    band=None,
    rates=None,
):
    """The `attribution` log-likelihood of each session, shape [...]: the press -> action
    assignment summed exactly over FIFO assignments (see the module docstring) in which every
    answer's delay is at most ``max_delay`` seconds. ``band`` (static) is the number of
    candidate actions per press the recursion holds; it must be at least
    `attribution_band` of the data, which is what ``None`` computes (needs concrete times).
    With ``max_delay = inf`` the band is the whole session (cost O(M · N²)), so prefer the
    longest delay you believe in. Data that no assignment explains give about -1e30 rather
    than -inf. ``rates`` (logit ρ₊, logit ρ₋) replace frequency and bias, as in
    `teachermodel.feedback.log_density_latest`.

    With a finite ``max_delay`` the delay density of an answer is the LogNormal truncated to
    (0, max_delay], i.e. renormalised by its CDF there, so that a wide delay shape σ_δ is not
    penalised for the mass beyond the window that the sum cannot attribute (the sampler's
    delays are not truncated: the two agree while P(δ > max_delay) is negligible)."""
    if band is None:
        if any(
            isinstance(x, jax.core.Tracer) for x in (t_start, press_time, action_mask, press_mask)
        ):
            raise ValueError("log_density_attribution under jit needs band (see attribution_band)")
        band = attribution_band(
            t_start, press_time, action_mask=action_mask, press_mask=press_mask, max_delay=max_delay
        )
    teacher = (attributes, kappa, delay_shape, stray_rate, stray_plus, rates)
    sessions = (rank, t_start, press_time, press_value, action_mask, press_mask, span)
    return _log_density_attribution(teacher, sessions, max_delay, n_actions=n_actions, band=band)


@partial(jax.jit, static_argnames=("n_actions", "band"))
def _log_density_attribution(teacher, sessions, max_delay, *, n_actions, band):
    """`log_density_attribution` under ``jit``: ``teacher`` is ``(attributes, kappa,
    delay_shape, stray_rate, stray_plus, rates)``, ``sessions`` what `prepare_presses`
    takes."""
    attributes, kappa, delay_shape, stray_rate, stray_plus, rates = teacher
    rank, t, amask, tau, phi, pmask, span = prepare_presses(*sessions)
    params = [
        Attributes(*map(jnp.asarray, attributes)),
        kappa,
        delay_shape,
        stray_rate,
        stray_plus,
        None if rates is None else tuple(map(jnp.asarray, rates)),
    ]
    batch = jnp.broadcast_shapes(
        rank.shape[:-1], tau.shape[:-1], *(jnp.shape(x) for x in jax.tree_util.tree_leaves(params))
    )
    n, m = rank.shape[-1], tau.shape[-1]

    def flat(x, width=None):
        x = jnp.asarray(x)
        shape = batch if width is None else (*batch, width)
        return jnp.broadcast_to(x, shape).reshape(-1, *shape[len(batch) :])

    data = prepare_attribution(
        flat(rank, n),
        flat(t, n),
        flat(tau, m),
        flat(phi, m),
        action_mask=flat(amask, n),
        press_mask=flat(pmask, m),
        span=flat(span),
        max_delay=max_delay,
        band=band,
    )
    attributes, kappa, delay_shape, stray_rate, stray_plus = (
        jax.tree_util.tree_map(flat, x) for x in params[:5]
    )
    rates = None if rates is None else tuple(map(flat, params[5]))
    weights = attribution_weights(
        data,
        attributes,
        kappa,
        delay_shape,
        n_actions,
        stray_rate=stray_rate,
        stray_plus=stray_plus,
        rates=rates,
    )
    return forward_filter(data, weights, stray_rate).log_likelihood.reshape(batch)
