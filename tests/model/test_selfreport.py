"""The calibrated mode's measurement model: the bias link, its inverse and the
report-informed parameterization of the bias slot."""

from __future__ import annotations

from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from teachermodel.model import spec
from teachermodel.model.selfreport import bias_link, bias_slot, report_informed_bias
from teachermodel.model.teacher_v2 import link_attributes

CONFIG = spec.load()


def test_bias_link_is_the_derived_attributes_link_and_bias_slot_inverts_it():
    eta, delta = (a.ravel() for a in np.meshgrid(np.linspace(-8, 12, 21), np.linspace(-15, 15, 31)))
    link = bias_link(jnp.asarray(eta), jnp.asarray(delta))
    theta = np.zeros((eta.size, 5))
    theta[:, 0], theta[:, 3] = eta, delta
    np.testing.assert_allclose(link, link_attributes(jnp.asarray(theta))[:, 3], atol=1e-12)
    np.testing.assert_allclose(bias_slot(jnp.asarray(eta), link), delta, atol=1e-9)
    # smooth through logit B = 0 (B = ½): the derivative there is 1 / (d logit B / dΔ)
    forward = float(jax.grad(lambda d: bias_link(1.0, d))(0.0))
    backward = float(jax.grad(lambda u: bias_slot(1.0, u))(0.0))
    assert forward > 0 and backward == pytest.approx(1.0 / forward, rel=1e-9)


def _design(value, observed=True):
    reports = np.full((1, 5), 0.5)
    reports[0, 3] = value
    return SimpleNamespace(
        report_value=jnp.asarray(reports),
        report_observed=jnp.asarray(np.full((1, 5), observed)),
    )


@pytest.mark.parametrize(
    "eta, loc, sd, report, beta, omega, observed",
    [
        (3.0, 0.8, 1.2, 0.6, 1.0, 0.1, True),  # a precise report, F ≈ 0.95
        (0.0, -0.5, 0.7, 0.4, 0.8, 0.5, True),
        (5.0, 1.5, 1.0, 0.7, 0.0, 0.1, True),  # β = 0: the report says nothing
        (1.0, 0.3, 0.9, 0.6, 1.0, 0.2, False),  # no report
        (2.0, 0.3, 0.9, 1.0, 1.0, 0.2, True),  # at the slider bound (censored)
    ],
)
def test_report_informed_bias_keeps_the_prior_of_delta(eta, loc, sd, report, beta, omega, observed):
    """Under ξ ~ N(0, 1) reweighted by the correction, Δ has its prior N(loc, sd): the
    map ξ → Δ is onto and its Jacobian is right (quadrature over ξ)."""
    xi = np.linspace(-40.0, 40.0, 400_001)
    n = xi.size
    delta, log_correction = report_informed_bias(
        jnp.full(n, eta),
        jnp.full(n, loc),
        sd,
        jnp.asarray(xi),
        SimpleNamespace(
            **{k: jnp.repeat(v, n, 0) for k, v in vars(_design(report, observed)).items()}
        ),
        0.1,
        beta,
        omega,
        CONFIG,
    )
    weight = np.exp(stats.norm.logpdf(xi) + np.asarray(log_correction))
    step = xi[1] - xi[0]
    delta = np.asarray(delta)
    assert np.all(np.diff(delta) > 0)
    assert weight.sum() * step == pytest.approx(1.0, abs=1e-6)
    assert (weight * delta).sum() * step == pytest.approx(loc, abs=1e-5)
    assert (weight * (delta - loc) ** 2).sum() * step == pytest.approx(sd**2, rel=1e-5)
