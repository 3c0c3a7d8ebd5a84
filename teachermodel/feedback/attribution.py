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
`attribution_band` computes the band from the data. Cost O(M · band²) per session, memory
O(M · band).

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

import jax
import jax.numpy as jnp
import numpy as np

from teachermodel.feedback.likelihood import (
    DEFAULT_STRAY_RATE,
    delay_log_cdf,
    delay_log_density,
    outcome_log_probabilities,
    per_session,
    per_session_rates,
    prepare_presses,
    stray_log_probability,
)
from teachermodel.feedback.process import Attributes

__all__ = ["attribution_band", "log_density_attribution"]

_TINY = 1e-300  # floor of linear-space sums (log ≈ -690)
_NEG = -1e30  # "impossible" inside the recursion (finite: no NaN gradients)


def attribution_band(t_start, press_time, *, action_mask=None, press_mask=None,
                     max_delay=math.inf) -> int:
    """The band the `attribution` recursion needs for these (concrete) sessions: the largest
    number of actions any valid press can answer (started before it, at most ``max_delay``
    seconds before it); at least 1. Pass it as ``band`` when calling under ``jit``."""
    t = np.atleast_2d(np.asarray(t_start, dtype=float))
    tau = np.atleast_2d(np.asarray(press_time, dtype=float))
    amask = np.ones(t.shape, bool) if action_mask is None else np.atleast_2d(action_mask)
    pmask = np.ones(tau.shape, bool) if press_mask is None else np.atleast_2d(press_mask)
    delta = tau[..., None, :] - t[..., :, None]
    ok = (amask[..., :, None] & pmask[..., None, :] & (delta > 0)
          & (delta <= max_delay))
    return max(1, int(ok.sum(-2).max(initial=0)))


def _banded(lw, log_p_none, log_s, h, band):
    """log Σ over FIFO assignments of a batch of sessions [B], by a forward recursion over
    presses.

    ``lw`` [B, M, K]: log-weight of press j answering action ``c = h[j] - K + k + 1``
    (1-based, k = 0..K-1; about -1e30 where not allowed), ``log_p_none`` [B, N]
    silent-action log-weights (0 for padding), ``log_s`` [B, M] stray log-weights (0 for
    padding), ``h`` [B, M] the number of actions started before each press (non-decreasing;
    padding repeats the last value), ``band`` K.

    The state after press j is the last answered action c, kept for the K candidates
    ``b_j < c <= h_j`` (``b_j = h_j - K``) plus one aggregate for ``c <= b_j`` (every action
    up to ``b_j`` resolved, the silent ones included). With P[c] = Σ_{l<=c} log p_none[l],
    press j first moves the states that leave the band into the aggregate (the actions up to
    ``b_j`` they pass are silent: P[b_j] - P[c]), then either is a stray (c unchanged) or
    answers a candidate c' > c (the actions between are silent: P[c'-1] - P[c], a cumulative
    logsumexp over c). Padded presses leave the state unchanged. Cost O(M · K²), memory
    O(M · K); the scan runs over presses with the batch as the last (vectorised) axis.
    """
    cum = jnp.concatenate([jnp.zeros((*h.shape[:-1], 1)), jnp.cumsum(log_p_none, -1)], -1)

    def p_at(c):  # P[c] per session, c [B, M, ...] (P[c] = 0 for c <= 0)
        idx = jnp.clip(c, 0, cum.shape[-1] - 1)
        return jnp.take_along_axis(cum[:, None, :], idx.reshape(*idx.shape[:2], -1),
                                   -1).reshape(idx.shape)

    offs = jnp.arange(band + 1)
    b = h - band
    b_prev = jnp.concatenate([jnp.full((*b.shape[:-1], 1), -band), b[..., :-1]], -1)
    p_new = p_at(b[..., None] + offs)  # [B, M, K+1] P at the new states
    # P at the previous states: the previous press's new states (all c <= 0 before the first)
    p_old = jnp.concatenate([jnp.zeros_like(p_new[:, :1]), p_new[:, :-1]], 1)
    log_answer = lw + p_new[..., :-1]  # [B, M, K] with P[c' - 1]
    shift = b - b_prev

    def step(alpha, press):  # alpha [K+1, B]
        shift, p_new, p_old, log_answer, log_s = press
        src = offs[1:, None] + shift
        kept = jnp.where(src <= band, jnp.take_along_axis(alpha, jnp.minimum(src, band), 0),
                         _NEG)
        pooled = jax.nn.logsumexp(
            jnp.where(offs[:, None] <= shift, alpha + p_new[0] - p_old, _NEG), axis=0)
        beta = (jnp.concatenate([pooled[None], kept]) - p_new)[:-1]
        top = jax.lax.stop_gradient(jnp.max(beta, 0))
        # Σ over c < c' in linear space relative to the largest term (a term below e^-690 of
        # it underflows to the floor: negligible, and the gradient stays finite)
        before = top + jnp.log(jnp.maximum(jnp.cumsum(jnp.exp(beta - top), 0), _TINY))
        answered = jnp.logaddexp(log_s + kept, log_answer + before)
        return jnp.maximum(jnp.concatenate([(log_s + pooled)[None], answered]), _NEG), None

    def major(x):  # [B, M, ...] -> [M, ..., B]
        return jnp.moveaxis(x, 0, -1)

    alpha0 = jnp.broadcast_to(jnp.where(offs == band, 0.0, _NEG)[:, None],
                              (band + 1, h.shape[0]))  # before any press: c = 0
    alpha, _ = jax.lax.scan(step, alpha0, tuple(map(major, (shift, p_new, p_old, log_answer,
                                                           log_s))))
    final = cum[:, -1:] - p_new[:, -1]
    return jax.nn.logsumexp(alpha.T + final, -1)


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
        if any(isinstance(x, jax.core.Tracer) for x in (t_start, press_time, action_mask,
                                                         press_mask)):
            raise ValueError("log_density_attribution under jit needs band "
                             "(see attribution_band)")
        band = attribution_band(t_start, press_time, action_mask=action_mask,
                                press_mask=press_mask, max_delay=max_delay)
    return _log_density_attribution(
        attributes, kappa, delay_shape, rank, t_start, press_time, press_value, action_mask,
        press_mask, stray_rate, stray_plus, span, max_delay, rates, n_actions=n_actions,
        band=band)


@partial(jax.jit, static_argnames=("n_actions", "band"))
def _log_density_attribution(attributes, kappa, delay_shape, rank, t_start, press_time,
                             press_value, action_mask, press_mask, stray_rate, stray_plus, span,
                             max_delay, rates, *, n_actions, band):
    rank, t, amask, tau, phi, pmask, span = prepare_presses(
        rank, t_start, press_time, press_value, action_mask, press_mask, span)
    attrs = Attributes(*map(per_session, attributes))
    lp_plus, lp_minus, lp_none = outcome_log_probabilities(
        attrs, rank, per_session(kappa), n_actions, rates=per_session_rates(rates))
    log_s = jnp.where(pmask, stray_log_probability(phi, per_session(stray_rate),
                                        per_session(stray_plus)), 0.0)
    n = t.shape[-1]
    t_key = jnp.where(amask, t, jnp.inf)
    h = jnp.vectorize(partial(jnp.searchsorted, side="left"), signature="(n),(m)->(m)")(
        t_key, jnp.where(pmask, tau, -jnp.inf))
    h = jax.lax.cummax(jnp.where(pmask, h, 0), axis=h.ndim - 1)  # padding repeats the last
    c = h[..., None] - band + jnp.arange(band)  # 0-based candidate actions [..., M, K]
    ci = jnp.clip(c, 0, max(n - 1, 0))

    def gather(x):
        return jnp.take_along_axis(x[..., None, :], ci, -1)

    delta = tau[..., None] - gather(t)
    ok = pmask[..., None] & (c >= 0) & (c < h[..., None]) & (delta <= max_delay)
    shape = per_session(delay_shape)[..., None]
    log_delay = delay_log_density(jnp.where(ok, delta, 1.0), attrs.delay[..., None], shape)
    log_delay = log_delay - delay_log_cdf(max_delay, attrs.delay[..., None], shape)
    lp = jnp.where(phi[..., None] > 0, gather(lp_plus), gather(lp_minus))
    lw = jnp.maximum(jnp.where(ok, lp + log_delay, _NEG), _NEG)
    lp0 = jnp.where(amask, jnp.maximum(lp_none, _NEG), 0.0)
    batch = jnp.broadcast_shapes(lw.shape[:-2], lp0.shape[:-1], log_s.shape[:-1])
    lw = jnp.broadcast_to(lw, (*batch, *lw.shape[-2:]))
    h = jnp.broadcast_to(h, (*batch, h.shape[-1]))
    lp0 = jnp.broadcast_to(lp0, (*batch, n))
    log_s = jnp.broadcast_to(log_s, (*batch, log_s.shape[-1]))
    flat = [x.reshape(-1, *x.shape[len(batch):]) for x in (lw, lp0, log_s, h)]
    ll = _banded(*flat, band=band).reshape(batch)
    return ll - jnp.asarray(stray_rate, dtype=float) * span
