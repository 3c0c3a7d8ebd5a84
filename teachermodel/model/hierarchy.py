"""θ's population hierarchy and its parameterizations (`teachermodel.model.teacher_v2`).

θ_p ~ MultivariateNormal(mu, scale·scaleᵀ) for every participant p, sampled

- non-centred (site ``z``: θ_p = mu + scale·z_p), the default for every slot not in
  ``hierarchy.centred``;
- partly centred: the slots in ``hierarchy.centred`` drawn directly from their normal given
  the others (site ``theta_centred``), the others non-centred (site ``z_rest``); all five
  centred: site ``theta`` itself;
- under the self-report prior mode: a reported slot θ_pk = m_pk + w_k z_pk (the report in θ's
  coordinates, `teachermodel.model.selfreport.report_centre`);
- under the calibrated mode with ``calibration.bias = "report-informed"`` (the default): the
  bias slot Δ through its report (site ``bias_xi``, `teachermodel.model.selfreport.
  report_informed_bias`), after the non-centred slots and before the centred ones (delay).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist

from teachermodel.attributes import ATTRIBUTES
from teachermodel.model.selfreport import report_centre

__all__ = ["theta"]

_F, _B = ATTRIBUTES.index("frequency"), ATTRIBUTES.index("bias")


def theta(actions, mu, scale, config, prior, bias=None):
    """θ [P, 5] under the hierarchy's parameterization (the module docstring).

    ``bias``, where given, is ``bias(eta, loc, sd, xi) -> (delta, log_correction)``: the
    bias slot from a standard normal ξ given the prior normal N(loc, sd) of Δ given the
    non-centred slots (`teachermodel.model.selfreport.report_informed_bias` with the
    calibration's α, β, ω); ``hierarchy.centred`` must then hold delay but not frequency.
    """
    n_p, n_k = actions.n_participants, len(ATTRIBUTES)
    centred = [ATTRIBUTES.index(a) for a in config.hierarchy.centred]  # () under self-report
    if bias is not None:
        return numpyro.deterministic("theta", _partly_centred(mu, scale, centred, n_p, bias))
    if len(centred) == n_k:
        with numpyro.plate("participant", n_p):
            return numpyro.sample("theta", dist.MultivariateNormal(mu, scale_tril=scale))
    if centred:
        return numpyro.deterministic("theta", _partly_centred(mu, scale, centred, n_p))
    with numpyro.plate("participant", n_p):
        z = numpyro.sample("z", dist.Normal(0.0, 1.0).expand([n_k]).to_event(1))
    values = mu + z @ scale.T
    if prior == "self-report":
        observed = actions.report_observed
        # η and Δ both come from the reported frequency and bias
        both = observed[:, _F] & observed[:, _B]
        observed = observed.at[:, _F].set(both).at[:, _B].set(both)
        centre = report_centre(actions.report_value, config)
        width = jnp.asarray(config.attributes.column("report_width"), dtype=float)
        values = jnp.where(observed, centre + width * z, values)
    return numpyro.deterministic("theta", values)


def _conditional(mu, cov, values, known: list[int], wanted: list[int]):
    """Mean [P, len(wanted)] and Cholesky factor of the normal of the slots ``wanted`` given
    the slots ``known`` at ``values`` [P, len(known)]."""
    k, w = np.array(known), np.array(wanted)
    chol = jnp.linalg.cholesky(cov[np.ix_(k, k)])
    gain = jax.scipy.linalg.cho_solve((chol, True), cov[np.ix_(k, w)])
    loc = mu[w] + (values - mu[k]) @ gain
    return loc, jnp.linalg.cholesky(cov[np.ix_(w, w)] - cov[np.ix_(w, k)] @ gain)


def _partly_centred(mu, scale, centred: list[int], n_p: int, bias=None):
    """θ [P, 5]: the slots not in ``centred`` non-centred (site ``z_rest``), then with
    ``bias`` the bias slot (site ``bias_xi``, factor ``bias_jacobian``), then the ``centred``
    slots from their normal given all before (site ``theta_centred``)."""
    if bias is not None:
        if _F in centred or ATTRIBUTES.index("delay") not in centred:
            raise ValueError(
                'calibration.bias = "report-informed" needs delay in hierarchy.centred and '
                'frequency not; set calibration.bias = "plain" for this hierarchy'
            )
        centred = [k for k in centred if k != _B]
    first = [k for k in range(len(ATTRIBUTES)) if k not in centred and (bias is None or k != _B)]
    cov = scale @ scale.T
    chol = jnp.linalg.cholesky(cov[np.ix_(first, first)])
    with numpyro.plate("participant", n_p):
        z = numpyro.sample("z_rest", dist.Normal(0.0, 1.0).expand([len(first)]).to_event(1))
    values = (
        jnp.zeros((n_p, len(ATTRIBUTES)))
        .at[:, np.array(first)]
        .set(mu[np.array(first)] + z @ chol.T)
    )
    if bias is not None:
        loc, sd = _conditional(mu, cov, values[:, np.array(first)], first, [_B])
        with numpyro.plate("participant", n_p):
            xi = numpyro.sample("bias_xi", dist.Normal(0.0, 1.0))
            delta, log_correction = bias(values[:, _F], loc[:, 0], sd[0, 0], xi)
            numpyro.factor("bias_jacobian", log_correction)
        values = values.at[:, _B].set(delta)
        first = [*first, _B]
    loc, chol_c = _conditional(mu, cov, values[:, np.array(first)], first, centred)
    with numpyro.plate("participant", n_p):
        theta_c = numpyro.sample("theta_centred", dist.MultivariateNormal(loc, scale_tril=chol_c))
    return values.at[:, np.array(centred)].set(theta_c)
