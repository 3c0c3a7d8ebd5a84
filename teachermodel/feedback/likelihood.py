"""Log-densities of observed presses given actions under the §4b process (JAX, jit-able).

Inputs are padded batches of sessions: actions ``rank``, ``t_start`` of shape [..., N] with
``action_mask`` (valid actions a prefix of each row, strictly increasing ``t_start``), presses
``press_time``, ``press_value`` (+1/-1) of shape [..., M] with ``press_mask`` (valid presses a
prefix, sorted by time). Attributes, ``kappa``, ``delay_shape`` broadcast against the batch
shape [...] (one teacher per session). Each function returns one log-likelihood per session
(or per participant, from statistics), as the fit's ``log_likelihood`` for LOO needs.
Differentiable w.r.t. attributes, ``kappa`` (finite; ``inf`` gives values only) and
``delay_shape``; NaN-free gradients inside the open parameter ranges (0 < F, S, B, A < 1,
D > 0), including B = 1/2 exactly.

**Which action a press can answer.** Only one that started strictly before it, ``t_i < tau``
(the paper's delay definition), so every delay is ``delta = tau - t_i > 0`` and its density is
the lognormal with mean D and shape σ_δ. The likelihoods need D > 0 (the fit's log D); tiny D
is fine numerically. D = 0 (the sampler's perfect teacher) is a point mass at delta = 0, which
no press satisfies: every answer then has density 0. A press exactly at an action's start
(tied timestamps) thus answers an earlier action or is a stray, never -inf on its own.

**Stray presses** (a lapse process, so several presses per action or presses before the first
action have non-zero likelihood): presses that answer no action form a Poisson process of
``stray_rate`` λ per second (default ``DEFAULT_STRAY_RATE`` = 1e-3/s; the sampler's default is
0), each +1 with probability ``stray_plus`` (default 1/2). Each stray contributes
``log λ + log P(sign)``, floored at ``STRAY_LOG_FLOOR`` = -1000 (so λ = 0 stays finite and
differentiable: a stray then costs e^-1000), and each session ``-λ · span``, where ``span``
defaults to the observed window ``max(last t_start, last press) - min(first t_start, first
press)``. The exposure term is what keeps a fitted λ (`teachermodel.model.teacher_v2` fits one rate
for everyone) from growing to explain presses: it is Poisson, λ·span expected strays per session.

**latest** (`log_density_latest`; from sufficient statistics: `teachermodel.feedback.statistics`):
each press answers the latest action with ``t_i < tau``; the first press assigned to an action
gives its outcome (+1/-1) and its delay; later presses assigned to the same action, and presses
before (or at) the first action's start, are strays; actions with no press have outcome "none".

`teachermodel.feedback.attribution` holds the other likelihood, summed over assignments.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp

from teachermodel.attributes import Attributes

__all__ = [
    "DEFAULT_STRAY_RATE",
    "STRAY_LOG_FLOOR",
    "outcome_log_probabilities",
    "delay_log_cdf",
    "delay_log_density",
    "delay_log_density_of_log",
    "log_density_latest",
    "prepare_batch",
]

Array = Any

DEFAULT_STRAY_RATE = 1e-3
STRAY_LOG_FLOOR = -1000.0
_LOG2 = math.log(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def _log(x):
    """log x with log 0 = -inf and a zero (not NaN) gradient there."""
    pos = x > 0
    return jnp.where(pos, jnp.log(jnp.where(pos, x, 1.0)), -jnp.inf)


def _log1m(x):
    """log(1 - x) with log 0 = -inf and a zero (not NaN) gradient there."""
    ok = x < 1
    return jnp.where(ok, jnp.log1p(-jnp.where(ok, x, 0.0)), -jnp.inf)


def _log_rates(attributes, rates):
    """(log ρ₊, log ρ₋, log(1 − ρ₊), log(1 − ρ₋)): the per-sign response rates ρ₊ = F·k₊,
    ρ₋ = F·k₋ (docs/model.md §2), from ``rates`` = (logit ρ₊, logit ρ₋) when given (smooth
    everywhere: the coordinates of `teacher_v2`), else from frequency and bias (which have a
    corner at B = ½)."""
    if rates is not None:
        logit_plus, logit_minus = (jnp.asarray(r, dtype=float) for r in rates)
        return (
            jax.nn.log_sigmoid(logit_plus),
            jax.nn.log_sigmoid(logit_minus),
            jax.nn.log_sigmoid(-logit_plus),
            jax.nn.log_sigmoid(-logit_minus),
        )
    f, b = jnp.asarray(attributes.frequency, dtype=float), jnp.asarray(attributes.bias, float)
    log_f = _log(f)
    log_plus = log_f + jnp.minimum(0.0, _LOG2 + _log(b))
    log_minus = log_f + jnp.minimum(0.0, _LOG2 + _log1m(b))
    return log_plus, log_minus, _log1m(jnp.exp(log_plus)), _log1m(jnp.exp(log_minus))


def outcome_log_probabilities(attributes, rank, kappa, n_actions, *, rates=None):
    """(log p_plus, log p_minus, log p_none), computed in log space; broadcasts like
    `outcome_probabilities`. ``kappa`` may be ``inf`` (values only; no gradient there).

    With u = P(emits +1) = A q + (1 − A)(1 − q) and the per-sign response rates ρ± (see
    `teachermodel.feedback.sign_rates`): P(+1) = ρ₊ u, P(−1) = ρ₋ (1 − u),
    P(0) = (1 − ρ₊) u + (1 − ρ₋)(1 − u), a sum of non-negative terms.  ``rates`` =
    (logit ρ₊, logit ρ₋) replaces ``attributes``' frequency and bias (which are then unused).
    """
    _, _, s, _, a = attributes
    s, a = jnp.asarray(s, dtype=float), jnp.asarray(a, dtype=float)
    x = jnp.asarray(rank, dtype=float) - s + 0.5 / (n_actions - 1)
    kappa = jnp.asarray(kappa, dtype=float)
    sharp = jnp.isinf(kappa)
    kx = jnp.where(sharp, 1.0, kappa) * x
    half = jnp.log(0.5)
    log_q = jnp.where(
        sharp, jnp.where(x > 0, 0.0, jnp.where(x < 0, -jnp.inf, half)), jax.nn.log_sigmoid(kx)
    )
    log_1mq = jnp.where(
        sharp, jnp.where(x < 0, 0.0, jnp.where(x > 0, -jnp.inf, half)), jax.nn.log_sigmoid(-kx)
    )
    log_a, log_1ma = _log(a), _log1m(a)
    log_u = jnp.logaddexp(log_a + log_q, log_1ma + log_1mq)  # P(emits +1)
    log_1mu = jnp.logaddexp(log_a + log_1mq, log_1ma + log_q)
    log_plus, log_minus, log_1m_plus, log_1m_minus = _log_rates(attributes, rates)
    lp_none = jnp.logaddexp(log_1m_plus + log_u, log_1m_minus + log_1mu)
    return log_plus + log_u, log_minus + log_1mu, lp_none


def delay_log_density_of_log(log_delay, mean, shape):
    """log density of a delay δ > 0 given as ``log_delay`` = log δ, under the LogNormal of
    `delay_log_density` (-inf where ``mean <= 0``)."""
    mean = jnp.asarray(mean, dtype=float)
    pos_m = mean > 0
    mu = jnp.log(jnp.where(pos_m, mean, 1.0)) - 0.5 * shape**2
    z = (log_delay - mu) / shape
    return jnp.where(pos_m, -log_delay - jnp.log(shape) - _HALF_LOG_2PI - 0.5 * z**2, -jnp.inf)


def delay_log_density(delay, mean, shape):
    """log density of a delay (s) under LogNormal(mean ``mean``, shape ``shape``):
    ``log delay ~ Normal(log mean - shape²/2, shape)``.

    ``mean == 0`` is a point mass at 0 (0 where ``delay == 0``, -inf elsewhere); a delay <= 0
    under ``mean > 0`` gives -inf.
    """
    delay = jnp.asarray(delay, dtype=float)
    mean = jnp.asarray(mean, dtype=float)
    pos_d, pos_m = delay > 0, mean > 0
    lognormal = delay_log_density_of_log(jnp.log(jnp.where(pos_d, delay, 1.0)), mean, shape)
    atom = jnp.where(delay == 0, 0.0, -jnp.inf)
    return jnp.where(pos_m, jnp.where(pos_d, lognormal, -jnp.inf), atom)


def delay_log_cdf(limit, mean, shape):
    """log P(δ ≤ ``limit``) under the LogNormal of `delay_log_density` (0 for an infinite
    ``limit``; ``mean == 0``: the point mass at 0, so 0 for any ``limit`` ≥ 0)."""
    limit, mean = jnp.asarray(limit, dtype=float), jnp.asarray(mean, dtype=float)
    finite, pos_m = jnp.isfinite(limit), mean > 0
    mu = jnp.log(jnp.where(pos_m, mean, 1.0)) - 0.5 * shape**2
    z = (jnp.log(jnp.where(finite, limit, 1.0)) - mu) / shape
    return jnp.where(finite & pos_m, jax.scipy.special.log_ndtr(z), 0.0)


def stray_log_probability(value, stray_rate, stray_plus):
    """Log-density of a stray press of sign ``value``: rate ``stray_rate`` per second, sign +1
    with probability ``stray_plus``."""
    stray_plus = jnp.asarray(stray_plus, dtype=float)
    log_sign = jnp.where(value > 0, _log(stray_plus), _log1m(stray_plus))
    return jnp.maximum(_log(jnp.asarray(stray_rate, dtype=float)) + log_sign, STRAY_LOG_FLOOR)


def _masks(rank, press_time, action_mask, press_mask):
    rank, press_time = jnp.asarray(rank, dtype=float), jnp.asarray(press_time, dtype=float)
    if action_mask is None:
        action_mask = jnp.ones(rank.shape, dtype=bool)
    if press_mask is None:
        press_mask = jnp.ones(press_time.shape, dtype=bool)
    return (
        jnp.broadcast_to(jnp.asarray(action_mask, dtype=bool), rank.shape),
        jnp.broadcast_to(jnp.asarray(press_mask, dtype=bool), press_time.shape),
    )


def _session_span(t, amask, tau, pmask):
    """The observed window of one session (1-D arrays)."""
    inf = jnp.inf
    lo = jnp.minimum(
        jnp.min(jnp.where(amask, t, inf), initial=inf),
        jnp.min(jnp.where(pmask, tau, inf), initial=inf),
    )
    hi = jnp.maximum(
        jnp.max(jnp.where(amask, t, -inf), initial=-inf),
        jnp.max(jnp.where(pmask, tau, -inf), initial=-inf),
    )
    return jnp.where(jnp.isfinite(lo) & jnp.isfinite(hi), hi - lo, 0.0)


def _latest_assign(t, amask, tau, phi, pmask):
    """Latest-action assignment of one session (1-D). Returns per action the outcome index
    (0: +1, 1: -1, 2: none) and per press (first, stray, delay)."""
    n = t.shape[-1]
    t_key = jnp.where(amask, t, jnp.inf)
    tau_safe = jnp.where(pmask, tau, -jnp.inf)
    idx = jnp.where(pmask, jnp.searchsorted(t_key, tau_safe, side="left") - 1, -1)
    prev = jnp.concatenate([jnp.full((1,), -1), idx[:-1]])
    first = pmask & (idx >= 0) & (idx != prev)
    stray = pmask & ~first
    t_padded = jnp.concatenate([t, jnp.zeros((1,))])  # safe to index when n == 0
    delay = jnp.where(first, tau_safe - t_padded[jnp.clip(idx, 0, n)], 0.0)
    outcome = (
        jnp.full((n,), 2).at[jnp.where(first, idx, n)].set(jnp.where(phi > 0, 0, 1), mode="drop")
    )
    return outcome, first, stray, delay


_ASSIGN = jnp.vectorize(_latest_assign, signature="(n),(n),(m),(m),(m)->(n),(m),(m),(m)")
_SPAN = jnp.vectorize(_session_span, signature="(n),(n),(m),(m)->()")


def assign_latest(t, amask, tau, phi, pmask):
    """The `latest` assignment of a batch of prepared sessions (`prepare_batch`): per action
    [..., N] the outcome index (0: +1, 1: -1, 2: none), per press [..., M] whether it is
    its action's first, whether it is a stray, and its delay."""
    return _ASSIGN(t, amask, tau, phi, pmask)


def prepare_presses(rank, t_start, press_time, press_value, action_mask, press_mask, span):
    """Masked, padded session arrays as both likelihoods read them (padding made harmless)."""
    amask, pmask = _masks(rank, press_time, action_mask, press_mask)
    rank = jnp.where(amask, jnp.asarray(rank, dtype=float), 1.0)
    t = jnp.where(amask, jnp.asarray(t_start, dtype=float), 0.0)
    tau = jnp.where(pmask, jnp.asarray(press_time, dtype=float), 0.0)
    phi = jnp.where(pmask, jnp.asarray(press_value), 1)
    if span is None:
        span = _SPAN(t, amask, tau, pmask)
    return rank, t, amask, tau, phi, pmask, jnp.asarray(span, dtype=float)


def prepare_batch(rank, t_start, press_time, press_value, action_mask, press_mask, span):
    """`prepare_presses` of sessions given as [S, ...] (1-D: one session, as [1, ...])."""
    rank, t_start, press_time, press_value = map(
        jnp.atleast_2d, (rank, t_start, press_time, press_value)
    )
    action_mask, press_mask = (
        None if m is None else jnp.atleast_2d(m) for m in (action_mask, press_mask)
    )
    return prepare_presses(rank, t_start, press_time, press_value, action_mask, press_mask, span)


def per_session(x):
    """A per-session parameter as a float array with a trailing axis (broadcasts over actions)."""
    return jnp.asarray(x, dtype=float)[..., None]


def per_session_rates(rates):
    """`per_session` of each per-sign response rate, or ``None``."""
    return None if rates is None else tuple(map(per_session, rates))


def session_outcome_log_probabilities(attributes, rank, kappa, n_actions, rates=None):
    """`outcome_log_probabilities` of one teacher per session: ``attributes``, ``kappa``
    and ``rates`` [...] (`per_session`) against ``rank`` [..., N] (or the rank levels)."""
    return outcome_log_probabilities(
        Attributes(*map(per_session, attributes)),
        rank,
        per_session(kappa),
        n_actions,
        rates=per_session_rates(rates),
    )


@partial(jax.jit, static_argnames=("n_actions",))
def log_density_latest(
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
    rates=None,
):
    """The `latest` log-likelihood of each session, computed from the presses: shape [...].
    ``rates`` (logit ρ₊, logit ρ₋) replace frequency and bias (`outcome_log_probabilities`)."""
    rank, t, amask, tau, phi, pmask, span = prepare_presses(
        rank, t_start, press_time, press_value, action_mask, press_mask, span
    )
    outcome, first, stray, delay = _ASSIGN(t, amask, tau, phi, pmask)
    lp = jnp.stack(session_outcome_log_probabilities(attributes, rank, kappa, n_actions, rates), -1)
    lp_actions = jnp.take_along_axis(lp, outcome[..., None], -1)[..., 0]
    ll = jnp.sum(jnp.where(amask, lp_actions, 0.0), -1)
    log_delay = delay_log_density(
        delay, per_session(Attributes(*attributes).delay), per_session(delay_shape)
    )
    ll += jnp.sum(jnp.where(first, log_delay, 0.0), -1)
    log_stray = stray_log_probability(phi, per_session(stray_rate), per_session(stray_plus))
    ll += jnp.sum(jnp.where(stray, log_stray, 0.0), -1)
    return ll - jnp.asarray(stray_rate, dtype=float) * span
