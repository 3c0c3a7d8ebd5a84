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

from teachermodel.attributes import IS_LOGIT
from teachermodel.model.spec import ModelConfig

__all__ = ["log_likelihood", "report_link"]


def report_link(value, config: ModelConfig):
    """Self-reports [..., 5] (natural scale) → link scale, clipped away from 0/1 (and delays
    to at least ``self_report.delay_floor`` seconds) so the link is finite."""
    eps, floor = config.self_report.clip, config.self_report.delay_floor
    logit = jax.scipy.special.logit(jnp.clip(value, eps, 1.0 - eps))
    log = jnp.log(jnp.maximum(value, floor))
    return jnp.where(np.array(IS_LOGIT), logit, log)


def log_likelihood(design, theta, alpha, beta, omega, config):
    """Per participant Σ_k log p(report_pk | θ_pk) of the calibrated measurement model.

    Reports at or beyond ``report_lower`` (``report_upper``) are left- (right-) censored at
    that bound's link value: log Φ((c − m)/ω) (log Φ((m − c)/ω)).
    """
    attrs_cfg = config.attributes
    value = design.report_value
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
    return jnp.sum(jnp.where(design.report_observed, terms, 0.0), -1)
