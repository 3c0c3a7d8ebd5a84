"""The calibrated mode's measurement model of self-reports (docs/model.md §5).

``report_pk ~ Normal(alpha_k + beta_k θ_pk, omega_k)`` on the link scale, with reports at or
beyond a slider bound (``report_lower``/``report_upper`` of the fit spec) censored there.
`report_link` is also the self-report prior mode's centre.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpyro.distributions as dist
from jax.scipy.special import log_ndtr

from teachermodel import feedback as fb
from teachermodel.attributes import ATTRIBUTES, IS_LOGIT
from teachermodel.model.spec import ModelConfig

__all__ = [
    "bias_link",
    "bias_slot",
    "log_likelihood",
    "report_centre",
    "report_informed_bias",
    "report_link",
]

_LOG2 = float(np.log(2.0))
_F, _B = ATTRIBUTES.index("frequency"), ATTRIBUTES.index("bias")


def report_link(value, config: ModelConfig):
    """Self-reports [..., 5] (natural scale) → link scale, clipped away from 0/1 (and delays
    to at least ``self_report.delay_floor`` seconds) so the link is finite."""
    eps, floor = config.self_report.clip, config.self_report.delay_floor
    logit = jax.scipy.special.logit(jnp.clip(value, eps, 1.0 - eps))
    log = jnp.log(jnp.maximum(value, floor))
    return jnp.where(np.array(IS_LOGIT), logit, log)


def report_centre(value, config: ModelConfig):
    """Self-reports [..., 5] (natural scale) → θ's coordinates (η and Δ from the reported F
    and B via the per-sign rates), clipped away from 0 and 1 like `report_link`."""
    link = report_link(value, config)
    eps = config.self_report.clip
    f = jnp.clip(value[..., _F], eps, 1.0 - eps)
    b = jnp.clip(value[..., _B], eps, 1.0 - eps)
    plus, minus = (jax.scipy.special.logit(r) for r in fb.sign_rates(f, b))
    return link.at[..., _F].set(0.5 * (plus + minus)).at[..., _B].set(plus - minus)


def log_likelihood(actions, theta, alpha, beta, omega, config):
    """Per participant Σ_k log p(report_pk | θ_pk) of the calibrated measurement model.

    Reports at or beyond ``report_lower`` (``report_upper``) are left- (right-) censored at
    that bound's link value: log Φ((c − m)/ω) (log Φ((m − c)/ω)).
    """
    attrs_cfg = config.attributes
    value = actions.report_value
    y = report_link(value, config)
    bound_lo = jnp.asarray(attrs_cfg.column("report_lower"), dtype=float)
    bound_hi = jnp.asarray(attrs_cfg.column("report_upper"), dtype=float)
    lower, upper = report_link(bound_lo, config), report_link(bound_hi, config)
    left, right = value <= bound_lo, value >= bound_hi
    loc = alpha + beta * theta
    exact = dist.Normal(loc, omega).log_prob(y)
    terms = jnp.where(
        left,
        log_ndtr((lower - loc) / omega),
        jnp.where(right, log_ndtr((loc - upper) / omega), exact),
    )
    return jnp.sum(jnp.where(actions.report_observed, terms, 0.0), -1)


def bias_link(eta, delta):
    """logit B of the per-sign rates (logit ρ± = η ± Δ/2), in log space (finite while η
    and Δ are): with r = ρ_low/ρ_high, 1 − B = ½ r for B ≥ ½ and B = ½ r below."""
    sign = jnp.where(delta < 0, -1.0, 1.0)  # not jnp.sign: its derivative at 0 would be lost
    half = 0.5 * sign * delta
    log_r = jax.nn.log_sigmoid(eta - half) - jax.nn.log_sigmoid(eta + half)
    return sign * (jnp.log1p(-0.5 * jnp.exp(log_r)) - (log_r - _LOG2))


def bias_slot(eta, link):
    """The inverse of `bias_link` in Δ at fixed η: the Δ whose logit B is ``link``.

    With d = |Δ|/2 and r = 2σ(−|logit B|), σ(η − d) = r σ(η + d) is a quadratic in e^{η+d},
    so d = η + log(q + √(q² + 4r e^{−2η})) − log 2r with q = 1 − r = tanh(|logit B|/2).
    """
    sign = jnp.where(link < 0, -1.0, 1.0)
    size = sign * link
    log_r = _LOG2 + jax.nn.log_sigmoid(-size)
    q = jnp.tanh(0.5 * size)
    w = jnp.exp(jnp.minimum(2.0 * _LOG2 + log_r - 2.0 * eta, 600.0))
    half = eta + jnp.log(q + jnp.sqrt(q * q + w)) - _LOG2 - log_r
    return sign * 2.0 * half


def report_informed_bias(eta, loc, sd, xi, actions, alpha, beta, omega, config: ModelConfig):
    """Δ [P] from a standard normal ξ [P] through the bias report, and the log-density
    correction that keeps Δ's prior N(loc, sd) (the population normal given θ's other slots).

    The bias report pins logit B = `bias_link` (η, Δ) to a band of width ω/β, a thin curved
    ridge in (η, Δ) that narrows with ω (a funnel NUTS diverges in).  Here logit B itself is
    sampled, ``m + s ξ``, with (m, s) the normal posterior of a normal prior (logit B
    linearised at Δ = loc) and an exactly observed report: where the report is precise,
    s ≈ ω/|β| and the ridge is axis-aligned in ξ; at β = 0 or with no (or a censored)
    report, ξ follows the prior.  Δ = `bias_slot` (η, logit B).

    Returns
    -------
    delta : [P]
    log_correction : [P]
        log N(Δ; loc, sd) + log |dΔ/dξ| − log N(ξ; 0, 1): add it to the log density.
    """
    k = _B
    lo, hi = (float(config.attributes.column(c)[k]) for c in ("report_lower", "report_upper"))
    value = actions.report_value[:, k]
    exact = actions.report_observed[:, k] & (value > lo) & (value < hi)
    y = report_link(actions.report_value, config)[:, k]
    centre, slope = jax.jvp(lambda d: bias_link(eta, d), (loc,), (jnp.ones_like(loc),))
    precision = 1.0 / (sd * slope) ** 2 + jnp.where(exact, (beta / omega) ** 2, 0.0)
    pull = jnp.where(exact, beta * (y - alpha) / omega**2, 0.0)
    width = jax.lax.rsqrt(precision)
    link = (centre / (sd * slope) ** 2 + pull) / precision + width * xi
    delta, step = jax.jvp(lambda u: bias_slot(eta, u), (link,), (jnp.ones_like(link),))
    log_correction = (
        dist.Normal(loc, sd).log_prob(delta)
        + jnp.log(width * jnp.abs(step))
        - dist.Normal(0.0, 1.0).log_prob(xi)
    )
    return delta, log_correction
