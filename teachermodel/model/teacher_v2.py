"""`teacher_v2`: the hierarchical Bayesian model of human teachers (docs/model.md).

A plain NumPyro model function: no classes, no state, no I/O.  The observed feedback is an
optional argument (``feedback=None`` gives the prior), so the same function serves `MCMC`,
`Predictive` and `numpyro.infer.log_likelihood`.  The likelihood is the one §4b process of
`teachermodel.feedback` (never re-implemented here).

**Coordinates.**  In the attributes (F, B) the likelihood has a corner at B = ½ (k₊ = min(1,
2B), k₋ = min(1, 2(1 − B))), which for a person who answers (nearly) every action is a spike
or a valley that NUTS samples with a step size near 0.005.  teacher_v2 therefore samples the
per-sign response rates ρ₊ = F·k₊, ρ₋ = F·k₋ (the same family of teachers: (F, B) ↔ (ρ₊, ρ₋)
is a bijection of the unit square) as

    η = ½ (logit ρ₊ + logit ρ₋)   (responsiveness; θ's "frequency" slot)
    Δ = logit ρ₊ − logit ρ₋       (sign preference; θ's "bias" slot)

in which every outcome probability is smooth (`teachermodel.feedback.outcome_log_probabilities`
with ``rates``), and reports F = max(ρ₊, ρ₋) and B = ½ + ½ (ρ₊ − ρ₋)/F as derived values.
There is no point mass at F = 1: a person who answers every action has a large η, and
``P(F > 0.99)`` (`teachermodel.analysis.summary`) says how sure the fit is of that.

Per participant p (plate ``participant``; plate ``attribute`` over the five slots)::

    θ_p = (η, log D, logit S, Δ, logit A) ~ MultivariateNormal(mu, diag(tau) L Lᵀ diag(tau))
    mu_k ~ Normal(mu_loc_k, mu_scale_k),  tau_k ~ HalfNormal(tau_scale_k),  L ~ LKJCholesky
    log κ_p = log κ_max − softplus(log κ_max − ε_p),  ε_p ~ Normal(kappa_mean, kappa_sd)
    log σ_δp ~ Normal(delay_shape_mean, delay_shape_sd)          (σ_δ: delay shape)
    stray_rate λ [1/s] ~ LogNormal                                (shared by everyone)

θ_p is sampled non-centred (θ_p = mu + diag(tau) L z_p, z_p ~ N(0, I)) except for the
attributes in ``hierarchy.centred`` (by default delay), which are sampled directly from
their normal given the others (site ``theta_centred``, the others from
``z_rest``; all five: ``theta`` itself).  The self-report mode samples all five non-centred
(`for_prior`).  κ's hierarchy is non-centred (``kappa_z``), and so is σ_δ's by default
(``delay_shape_z``; centred: ``delay_shape_eta``).

Prior modes (``prior``):

- ``"population"``: the hierarchy above;
- ``"self-report"``: θ_pk = m_pk + w_k z_pk where participant p reported attribute k,
  m_pk the report in θ's coordinates (`report_centre`) and w_k = ``report_width``; no
  pooling of the location (η and Δ need both the frequency and the bias report);
- ``"calibrated"``: the population hierarchy plus the measurement model
  ``report_pk ~ Normal(alpha_k + beta_k ℓ_pk, omega_k)`` where ℓ_p = (logit F, log D,
  logit S, logit B, logit A) are the *derived* attributes on their link scale (so a report
  of frequency is measured against F, with the kink of F at Δ = 0), censored at the slider
  bounds.

Sites (all but the standard normals ``z``, ``z_rest``, ``theta_centred``, ``kappa_z``,
``delay_shape_z`` and ``delay_shape_eta``, which ``theta``, ``kappa`` and ``delay_shape``
determine, become variables in the posterior file):

==================  =============================  =========================================
site                dims                           meaning
==================  =============================  =========================================
mu, tau             attribute                      population mean / sd of θ
L, corr             attribute, attribute2          correlation of θ across people
theta               participant, attribute         θ = (η, log D, logit S, Δ, logit A)
attributes          participant, attribute         the derived attributes (F, D [s], S, B, A)
kappa_mean/sd       —                              hierarchy of ε (log κ before the cap)
kappa               participant                    decision sharpness
delay_shape_mean/sd —                              hierarchy of log σ_δ
delay_shape         participant                    σ_δ: log-sd of the LogNormal delay
stray_rate          —                              stray presses per second
report_alpha/beta/  attribute                      calibrated mode only
report_omega
feedback            participant                    log-likelihood of the feedback (factor)
self_report         participant                    calibrated mode: log-likelihood of reports
==================  =============================  =========================================
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist

from teachermodel import feedback as fb
from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError
from teachermodel.model import hierarchy, selfreport
from teachermodel.model.selfreport import report_centre, report_link
from teachermodel.model.spec import MODEL_NAME, MODEL_VERSION, ModelConfig

__all__ = [
    "LIKELIHOODS",
    "MODEL_NAME",
    "MODEL_VERSION",
    "PRIOR_MODES",
    "DIMS",
    "feedback_log_likelihood",
    "for_drawing",
    "link_attributes",
    "report_centre",
    "report_link",
    "session_teachers",
    "teacher_v2",
    "to_natural",
]

PRIOR_MODES = ("population", "self-report", "calibrated")
LIKELIHOODS = ("latest", "attribution")
STRAY_PLUS = 0.5  # stray presses are +1 or −1 with equal probability (not fitted)
_F, _B = ATTRIBUTES.index("frequency"), ATTRIBUTES.index("bias")

#: dims of every site beyond (chain, draw), for `arviz_base.from_numpyro`
DIMS = {
    "mu": ["attribute"],
    "tau": ["attribute"],
    "L": ["attribute", "attribute2"],
    "corr": ["attribute", "attribute2"],
    "z": ["participant", "attribute"],
    "z_rest": ["participant", "attribute_rest"],
    "theta_centred": ["participant", "attribute_centred"],
    "theta": ["participant", "attribute"],
    "attributes": ["participant", "attribute"],
    "kappa_z": ["participant"],
    "kappa": ["participant"],
    "delay_shape_z": ["participant"],
    "delay_shape_eta": ["participant"],
    "delay_shape": ["participant"],
    "report_alpha": ["attribute"],
    "report_beta": ["attribute"],
    "report_omega": ["attribute"],
    "bias_xi": ["participant"],
    "bias_jacobian": ["participant"],
    "feedback": ["participant"],
    "feedback_session": ["session"],  # the fit's leave-one-session-out log-likelihood
    "self_report": ["participant"],
}


def _rates(theta):
    """(logit ρ₊, logit ρ₋) of θ [..., 5]."""
    eta, delta = theta[..., _F], theta[..., _B]
    return eta + 0.5 * delta, eta - 0.5 * delta


def to_natural(theta):
    """θ [..., 5] → the attributes (F, D, S, B, A) [..., 5]: F and B from the per-sign rates
    (`teachermodel.feedback.frequency_bias`), exp for delay, sigmoid for the other two."""
    f, b = fb.frequency_bias(*map(jax.nn.sigmoid, _rates(theta)))
    return (
        jax.nn.sigmoid(theta)
        .at[..., 1]
        .set(jnp.exp(theta[..., 1]))
        .at[..., _F]
        .set(f)
        .at[..., _B]
        .set(b)
    )


def link_attributes(theta):
    """θ [..., 5] → the derived attributes on their link scale (logit F, log D, logit S,
    logit B, logit A), computed in log space (finite while θ is)."""
    plus, minus = _rates(theta)
    bias = selfreport.bias_link(theta[..., _F], theta[..., _B])
    return theta.at[..., _F].set(jnp.maximum(plus, minus)).at[..., _B].set(bias)


def _vector(values):
    return jnp.asarray(values, dtype=float)


def for_prior(config: ModelConfig, prior: str) -> ModelConfig:
    """``config`` as the model uses it under ``prior``: the self-report mode samples θ
    non-centred whatever ``hierarchy.centred`` says (a reported attribute's prior is centred
    on the report, not the population normal a centred site is drawn from), so its
    ``hierarchy.centred`` is emptied.  `teachermodel.model.fit.fit_study` records this config."""
    if prior == "self-report" and config.hierarchy.centred:
        return config.model_copy(
            update={"hierarchy": config.hierarchy.model_copy(update={"centred": ()})}
        )
    return config


def for_drawing(config: ModelConfig) -> ModelConfig:
    """``config`` for drawing from the prior (`numpyro.infer.Predictive`, which ignores
    factors): the report-informed bias slot, whose ξ a factor reweights, drawn plainly from
    the same prior (``calibration.bias = "plain"``)."""
    if config.calibration.bias == "plain":
        return config
    return config.model_copy(
        update={"calibration": config.calibration.model_copy(update={"bias": "plain"})}
    )


def teacher_v2(
    actions,
    feedback=None,
    *,
    config: ModelConfig,
    prior: str = "population",
    likelihood: str = "latest",
):
    """The `teacher_v2` NumPyro model.

    Parameters
    ----------
    actions
        `teachermodel.study.arrays.SessionActions` (ranks, times, self-reports).
    feedback
        The observations for ``likelihood`` (`feedback_log_likelihood`):
        `teachermodel.feedback.LatestStatistics` (``"latest"``, or ``"attribution"`` given a
        sampled assignment) or `teachermodel.feedback.AttributionData` (``"attribution"``,
        the exact marginal); ``None`` samples the prior only.
    config
        Priors (`teachermodel.model.spec.ModelConfig`).
    prior
        ``"population"``, ``"self-report"`` or ``"calibrated"``.
    likelihood
        ``"latest"`` or ``"attribution"``.
    """
    if prior not in PRIOR_MODES:
        raise ValueError(f"unknown prior mode {prior!r}; choose from {PRIOR_MODES}")
    if likelihood not in LIKELIHOODS:
        raise ValueError(f"unknown likelihood {likelihood!r}; choose from {LIKELIHOODS}")
    if prior != "population" and not actions.has_reports:
        raise StudyError(f"prior mode '{prior}' needs self-reports; the study has none")
    config = for_prior(config, prior)
    attrs_cfg = config.attributes
    n_p, n_k = actions.n_participants, len(ATTRIBUTES)

    with numpyro.plate("attribute", n_k):
        mu = numpyro.sample(
            "mu",
            dist.Normal(_vector(attrs_cfg.column("mu_loc")), _vector(attrs_cfg.column("mu_scale"))),
        )
        tau = numpyro.sample("tau", dist.HalfNormal(_vector(attrs_cfg.column("tau_scale"))))
    chol = numpyro.sample("L", dist.LKJCholesky(n_k, config.correlation.lkj_concentration))
    numpyro.deterministic("corr", chol @ chol.T)

    k_cfg, d_cfg = config.kappa, config.delay_shape
    kappa_mean = numpyro.sample("kappa_mean", dist.Normal(k_cfg.mean_loc, k_cfg.mean_scale))
    kappa_sd = numpyro.sample("kappa_sd", dist.HalfNormal(k_cfg.sd_scale))
    shape_mean = numpyro.sample("delay_shape_mean", dist.Normal(d_cfg.mean_loc, d_cfg.mean_scale))
    shape_sd = numpyro.sample("delay_shape_sd", dist.HalfNormal(d_cfg.sd_scale))
    stray_rate = numpyro.sample(
        "stray_rate", dist.LogNormal(config.stray.rate_loc, config.stray.rate_scale)
    )

    bias = None
    if prior == "calibrated":
        c_cfg = config.calibration
        with numpyro.plate("attribute", n_k):
            alpha = numpyro.sample("report_alpha", dist.Normal(0.0, c_cfg.alpha_scale))
            beta = numpyro.sample("report_beta", dist.Normal(c_cfg.beta_loc, c_cfg.beta_scale))
            omega = numpyro.sample("report_omega", dist.Gamma(c_cfg.omega_shape, c_cfg.omega_rate))
        if c_cfg.bias == "report-informed":

            def bias(eta, loc, sd, xi):
                k = _B
                return selfreport.report_informed_bias(
                    eta, loc, sd, xi, actions, alpha[k], beta[k], omega[k], config
                )

    theta = hierarchy.theta(actions, mu, tau[:, None] * chol, config, prior, bias)
    with numpyro.plate("participant", n_p):
        kappa_z = numpyro.sample("kappa_z", dist.Normal(0.0, 1.0))
        if d_cfg.parameterization == "centred":
            log_shape = numpyro.sample("delay_shape_eta", dist.Normal(shape_mean, shape_sd))
        else:
            shape_z = numpyro.sample("delay_shape_z", dist.Normal(0.0, 1.0))
            log_shape = shape_mean + shape_sd * shape_z
    log_max = jnp.log(k_cfg.max)
    kappa = numpyro.deterministic(
        "kappa", jnp.exp(log_max - jax.nn.softplus(log_max - (kappa_mean + kappa_sd * kappa_z)))
    )
    delay_shape = numpyro.deterministic("delay_shape", jnp.exp(log_shape))
    numpyro.deterministic("attributes", to_natural(theta))

    if prior == "calibrated":
        with numpyro.plate("participant", n_p):
            numpyro.factor(
                "self_report",
                selfreport.log_likelihood(
                    actions, link_attributes(theta), alpha, beta, omega, config
                ),
            )
    if feedback is None:
        return
    ll = feedback_log_likelihood(
        actions,
        feedback,
        theta,
        kappa,
        delay_shape,
        stray_rate,
        likelihood=likelihood,
        config=config,
    )
    with numpyro.plate("participant", n_p):
        numpyro.factor("feedback", ll)


def session_teachers(actions, theta, kappa, delay_shape):
    """Each session's teacher from the participants' θ [P, 5], κ [P], σ_δ [P]: the derived
    attributes, κ, σ_δ and the per-sign rates (logit ρ₊, logit ρ₋), each indexed by session."""
    sp = actions.session_participant
    natural = to_natural(theta)
    attributes = fb.Attributes(*(natural[sp, k] for k in range(len(ATTRIBUTES))))
    return attributes, kappa[sp], delay_shape[sp], tuple(r[sp] for r in _rates(theta))


def feedback_log_likelihood(
    actions,
    feedback,
    theta,
    kappa,
    delay_shape,
    stray_rate,
    *,
    likelihood,
    config,
    per_session: bool = False,
):
    """Log-likelihood of the feedback at θ [P, 5], per participant [P] (or per session [S]).

    ``feedback`` is one of

    - `teachermodel.feedback.LatestStatistics`: the statistics of one assignment, per
      participant — or per session with ``per_session``
      (`teachermodel.study.arrays.StudyData.session_statistics`). Under ``"latest"`` the
      latest assignment; under ``"attribution"`` one drawn by
      `teachermodel.model.kernel.AssignmentGibbs`, its delays truncated at
      ``config.attribution.max_delay`` (the value is log p(presses, assignment | θ));
    - `teachermodel.feedback.AttributionData` (``"attribution"``): the exact marginal over
      assignments (`teachermodel.study.arrays.StudyData.attribution`).
    """
    if isinstance(feedback, fb.AttributionData):
        attributes, kappa, delay_shape, rates = session_teachers(actions, theta, kappa, delay_shape)
        teacher = (attributes, kappa, delay_shape, actions.n_actions)
        weights = fb.attribution_weights(feedback, *teacher, **_strays(stray_rate), rates=rates)
        per = fb.forward_filter(feedback, weights, stray_rate).log_likelihood
        return (
            per
            if per_session
            else jax.ops.segment_sum(per, actions.session_participant, actions.n_participants)
        )
    natural = to_natural(theta)
    attributes = fb.Attributes(*(natural[..., k] for k in range(len(ATTRIBUTES))))
    rates = _rates(theta)
    if per_session:
        attributes, kappa, delay_shape, rates = session_teachers(actions, theta, kappa, delay_shape)
    max_delay = config.attribution.max_delay if likelihood == "attribution" else np.inf
    teacher = (attributes, kappa, delay_shape, actions.n_actions)
    return fb.log_density_latest_from_statistics(
        feedback, *teacher, **_strays(stray_rate), rates=rates, max_delay=max_delay
    )


def _strays(stray_rate) -> dict:
    """The stray presses' keywords of feedback's likelihoods (rate λ, sign fixed at ½)."""
    return {"stray_rate": stray_rate, "stray_plus": STRAY_PLUS}
