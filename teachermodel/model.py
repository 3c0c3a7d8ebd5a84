"""`teacher_v1`: the hierarchical Bayesian model of human teachers (DESIGN §4b, §5).

A plain NumPyro model function: no classes, no state, no I/O.  The observed feedback is an
optional argument (``feedback=None`` gives the prior), so the same function serves `MCMC`,
`Predictive` and `numpyro.infer.log_likelihood`.  The likelihood is the one §4b process of
`teachermodel.feedback` (never re-implemented here).

Per participant p (plate ``participant``), attributes on their link scale (plate
``attribute``: frequency, delay, strictness, bias, accuracy)::

    θ_p = (logit F, log D, logit S, logit B, logit A) = mu + tau ⊙ (L z_p),  z_p ~ N(0, I)
    mu_k ~ Normal(mu_loc_k, mu_scale_k),  tau_k ~ HalfNormal(tau_scale_k),  L ~ LKJCholesky(η)
    log κ_p = log κ_max − softplus(log κ_max − η_p),  η_p = kappa_mean + kappa_sd · kappa_z_p
    log σ_δp ~ Normal(delay_shape_mean, delay_shape_sd)   (σ_δ: delay shape; site
        delay_shape_eta, or delay_shape_z with delay_shape.parameterization = "non-centred")
    kappa_mean, delay_shape_mean ~ Normal; kappa_sd, delay_shape_sd ~ HalfNormal; z's ~ N(0, 1)
    stray_rate λ [1/s] ~ LogNormal   (shared by everyone)

People who answer every action (about half of them in the paper's §6.2.1) are a point
mass at F = 1 (``answers_all.enabled``): participant p answers all with probability
``answers_all_share`` ~ Beta, otherwise F_p = logit⁻¹ θ_p1.  The indicator is summed out of
the likelihood per participant,

    p(data_p | ·) = π · p(data_p | F = 1, ·) + (1 − π) · p(data_p | F_p, ·),

so NUTS sees no discrete site.  ``answers_all_prob`` is the indicator's full conditional
P(F_p = 1 | everything else), and `complete_posterior` draws the indicator ``answers_all``
from it after sampling (exact joint draws, as NumPyro's ``infer_discrete`` gives them) and
sets ``attributes`` frequency to 1 where it is 1 (with the sign of logit B, below); without
data (prior, `Predictive`) the model samples ``answers_all`` ~ Bernoulli(π) itself.  θ_p1
of a person who answers all is their latent frequency were they to skip, drawn there from the
population given the rest by `complete_posterior`.  With ``answers_all.pseudo_prior`` NUTS
sees it in that branch under a pseudo-prior near the other branch's posterior, so that it
moves between the branches faster (exact: `teachermodel.branches`).

Bias can drop one sign only (DESIGN §4b: k₊ = min(1, 2B), k₋ = min(1, 2(1 − B))), so a
person who answers every action and leaves a few silent has two modes of B, one either side
of ½ (which sign they drop), with a valley at ½ that NUTS chains do not cross.  With
``bias_sign.summed_out`` the sign of logit B is summed out too.
`teachermodel.branches` has the exact construction: the sampled density of θ_p is
reweighted to its fold over the sign (the factor ``branch_prior``), ``feedback`` is the
likelihood summed over the branches given the sampled θ_p, and the posterior of everything
else is the model's own (checked in the tests).  ``bias_positive_prob`` is P(B_p > ½ | the
rest); `complete_posterior` draws the sign and the ``answers_all`` indicator jointly from
``branch_prob``.  The fold needs θ's population normal, so the self-report mode samples the
sign.

With ``hierarchy.parameterization = "centred"`` the same distributions are sampled directly,
θ_p ~ MultivariateNormal(mu, diag(tau)·L) and η_p ~ Normal(kappa_mean, kappa_sd) (site
``kappa_eta``), which NUTS prefers when each person's log is long.  Within the non-centred
form, ``hierarchy.centred_attributes`` (e.g. bias) are sampled directly from their normal
given the other attributes (site ``theta_centred``; the others from ``z_rest``) for the people
whose data leave at most ``hierarchy.centred_silent_share`` of the actions silent: such a
person's B is pinned near ½.  log σ_δp is centred by
default whatever this setting (``delay_shape.parameterization``): every press's delay informs
it, so it is sharp even in short logs.

κ is smoothly bounded above by ``kappa.max`` (DESIGN §11: a sharp threshold near the rank
grid makes the posterior of strictness a step function and NUTS diverges).

Prior modes (``prior``):

- ``"population"``: the hierarchy above;
- ``"self-report"``: θ_pk = m_pk + w_k z_pk where participant p reported attribute k,
  m_pk = link(clip(report_pk)) and w_k = ``report_width``; no pooling of the location.
  Missing reports fall back to the population prior (the hierarchy is still sampled);
- ``"calibrated"``: the population hierarchy plus the measurement model
  ``report_pk ~ Normal(alpha_k + beta_k θ_pk, omega_k)`` on the link scale; a report at or
  beyond a slider bound (``report_lower``/``report_upper``) is censored there (its term is
  the Normal CDF / survival function at the bound).

Sites (the public interface; all but the standard normals ``z``, ``z_rest``,
``theta_centred``, ``kappa_z``, ``delay_shape_z``, their centred counterparts ``kappa_eta``,
``delay_shape_eta``, which ``theta``, ``kappa`` and ``delay_shape`` determine, and
``branch_prob`` become variables in the posterior file):

==================  =============================  =========================================
site                dims                           meaning
==================  =============================  =========================================
mu, tau             attribute                      population mean / sd (link scale)
L                   attribute, attribute2          Cholesky factor of the correlation
corr                attribute, attribute2          correlation of θ across people
z                   participant, attribute         standardised θ (non-centred only)
z_rest,             participant, —                 the same with centred_attributes: the
theta_centred                                      others standardised, those given them
theta               participant, attribute         θ on the link scale
attributes          participant, attribute         the attributes on the natural scale (F, D
                                                   [s], S, B, A); F = 1 where answers_all
kappa_mean/sd/z     — / — / participant            hierarchy of log κ (kappa_eta: centred)
kappa               participant                    decision sharpness
delay_shape_mean/   — / — / participant            hierarchy of log σ_δ (delay_shape_z:
sd/eta                                             non-centred)
delay_shape         participant                    σ_δ: log-sd of the LogNormal delay
answers_all_share   —                              π: population share with F = 1 exactly
answers_all_prob    participant                    P(F_p = 1 | the rest, as NUTS sees
                                                   them): π in the prior
answers_all         participant                    1 if F_p = 1 (the prior samples it;
                                                   `complete_posterior` draws it)
bias_positive_prob  participant                    P(B_p > ½ | the rest), sign summed out
branch_prob         participant, branch            P(sign, F = 1 or not | the rest): (+, 1),
                                                   (+, <1), (−, 1), (−, <1); not saved
branch_prior        participant                    factor: θ's sampled prior → its fold
                                                   and the pseudo-prior
stray_rate          —                              stray presses per second
report_alpha/beta/  attribute                      calibrated mode only
report_omega
feedback            participant                    log-likelihood of the feedback given θ
                                                   and the reports, summed over the branches
                                                   (factor)
self_report         participant                    calibrated mode: log-likelihood of reports
==================  =============================  =========================================

The three ``answers_all`` sites exist only with ``answers_all.enabled``, ``bias_positive_prob``
and ``branch_prior`` only with the sign summed out or the pseudo-prior, ``branch_prob`` with
either sum.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpyro
import numpyro.distributions as dist

from teachermodel import branches, reports, studydata
from teachermodel import feedback as fb
from teachermodel.errors import StudyError
from teachermodel.priors import ATTRIBUTES, IS_LOGIT, MODEL_NAME, MODEL_VERSION, ModelConfig
from teachermodel.reports import report_link

__all__ = [
    "LIKELIHOODS",
    "MODEL_NAME",
    "MODEL_VERSION",
    "PRIOR_MODES",
    "DIMS",
    "complete_posterior",
    "report_link",
    "teacher_v1",
    "to_natural",
]

PRIOR_MODES = ("population", "self-report", "calibrated")
LIKELIHOODS = ("latest", "attribution")
STRAY_PLUS = 0.5  # stray presses are +1 or −1 with equal probability (not fitted)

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
    "kappa_eta": ["participant"],
    "kappa": ["participant"],
    "delay_shape_z": ["participant"],
    "delay_shape_eta": ["participant"],
    "delay_shape": ["participant"],
    "answers_all_prob": ["participant"],
    "answers_all": ["participant"],
    "bias_positive_prob": ["participant"],
    "branch_prob": ["participant", "branch"],
    "report_alpha": ["attribute"],
    "report_beta": ["attribute"],
    "report_omega": ["attribute"],
    "branch_prior": ["participant"],
    "feedback": ["participant"],
    "self_report": ["participant"],
}


def to_natural(theta):
    """Link scale → natural scale along the last axis (sigmoid; exp for delay)."""
    return jnp.where(np.array(IS_LOGIT), jax.nn.sigmoid(theta), jnp.exp(theta))


def _vector(values):
    return jnp.asarray(values, dtype=float)


def teacher_v1(design, feedback=None, *, config: ModelConfig, prior: str = "population",
               likelihood: str = "latest", band: int | None = None):
    """The `teacher_v1` NumPyro model.

    Parameters
    ----------
    design
        `teachermodel.studydata.Design` (ranks, times, self-reports).
    feedback
        The observations for ``likelihood``: `teachermodel.feedback.LatestStatistics`
        (``"latest"``) or `teachermodel.studydata.SessionPresses` (``"attribution"``);
        ``None`` samples the prior only.
    config
        Priors (`teachermodel.priors.ModelConfig`).
    prior
        ``"population"``, ``"self-report"`` or ``"calibrated"``.
    likelihood
        ``"latest"`` or ``"attribution"``.
    band
        The `attribution` recursion's band: `teachermodel.feedback.attribution_band` of the
        data for ``config.attribution.max_delay`` (``None`` computes it, which needs concrete
        arrays, not tracers).
    """
    if prior not in PRIOR_MODES:
        raise ValueError(f"unknown prior mode {prior!r}; choose from {PRIOR_MODES}")
    if likelihood not in LIKELIHOODS:
        raise ValueError(f"unknown likelihood {likelihood!r}; choose from {LIKELIHOODS}")
    if prior != "population" and not design.has_reports:
        raise StudyError(f"prior mode '{prior}' needs self-reports; the study has none")
    attrs_cfg = config.attributes
    n_p, n_k = design.n_participants, len(ATTRIBUTES)

    with numpyro.plate("attribute", n_k):
        mu = numpyro.sample("mu", dist.Normal(_vector(attrs_cfg.column("mu_loc")),
                                              _vector(attrs_cfg.column("mu_scale"))))
        tau = numpyro.sample("tau", dist.HalfNormal(_vector(attrs_cfg.column("tau_scale"))))
    chol = numpyro.sample("L", dist.LKJCholesky(n_k, config.correlation.lkj_concentration))
    numpyro.deterministic("corr", chol @ chol.T)

    k_cfg, d_cfg = config.kappa, config.delay_shape
    kappa_mean = numpyro.sample("kappa_mean", dist.Normal(k_cfg.mean_loc, k_cfg.mean_scale))
    kappa_sd = numpyro.sample("kappa_sd", dist.HalfNormal(k_cfg.sd_scale))
    shape_mean = numpyro.sample("delay_shape_mean",
                                dist.Normal(d_cfg.mean_loc, d_cfg.mean_scale))
    shape_sd = numpyro.sample("delay_shape_sd", dist.HalfNormal(d_cfg.sd_scale))
    stray_rate = numpyro.sample(
        "stray_rate", dist.LogNormal(config.stray.rate_loc, config.stray.rate_scale))
    share = None
    if config.answers_all.enabled:
        share = numpyro.sample("answers_all_share",
                               dist.Beta(config.answers_all.share_a, config.answers_all.share_b))

    if config.hierarchy.parameterization == "centred":
        if prior == "self-report":
            raise StudyError("prior mode 'self-report' needs the non-centred hierarchy "
                             "(hierarchy.parameterization in the fit spec)")
        with numpyro.plate("participant", n_p):
            theta = numpyro.sample(
                "theta", dist.MultivariateNormal(mu, scale_tril=tau[:, None] * chol))
            eta = numpyro.sample("kappa_eta", dist.Normal(kappa_mean, kappa_sd))
    elif config.hierarchy.centred_attributes and prior != "self-report":
        with numpyro.plate("participant", n_p):
            kappa_z = numpyro.sample("kappa_z", dist.Normal(0.0, 1.0))
        centred = [ATTRIBUTES.index(a) for a in config.hierarchy.centred_attributes]
        who = jnp.zeros(n_p, bool) if feedback is None else (
            studydata.silent_share(design, feedback, likelihood)
            <= config.hierarchy.centred_silent_share)
        theta = numpyro.deterministic(
            "theta", _partly_centred_theta(mu, tau[:, None] * chol, centred, who))
        eta = kappa_mean + kappa_sd * kappa_z
    else:
        with numpyro.plate("participant", n_p):
            z = numpyro.sample("z", dist.Normal(0.0, 1.0).expand([n_k]).to_event(1))
            kappa_z = numpyro.sample("kappa_z", dist.Normal(0.0, 1.0))
        theta = mu + tau * (z @ chol.T)
        if prior == "self-report":
            centre = report_link(design.report_value, config)
            width = _vector(attrs_cfg.column("report_width"))
            theta = jnp.where(design.report_observed, centre + width * z, theta)
        theta = numpyro.deterministic("theta", theta)
        eta = kappa_mean + kappa_sd * kappa_z
    with numpyro.plate("participant", n_p):
        if d_cfg.parameterization == "centred":
            log_shape = numpyro.sample("delay_shape_eta", dist.Normal(shape_mean, shape_sd))
        else:
            shape_z = numpyro.sample("delay_shape_z", dist.Normal(0.0, 1.0))
            log_shape = shape_mean + shape_sd * shape_z
    natural = to_natural(theta)
    log_max = jnp.log(k_cfg.max)
    kappa = numpyro.deterministic("kappa", jnp.exp(log_max - jax.nn.softplus(log_max - eta)))
    delay_shape = numpyro.deterministic("delay_shape", jnp.exp(log_shape))

    report_terms = None
    if prior == "calibrated":
        c_cfg = config.calibration
        with numpyro.plate("attribute", n_k):
            alpha = numpyro.sample("report_alpha", dist.Normal(0.0, c_cfg.alpha_scale))
            beta = numpyro.sample("report_beta", dist.Normal(c_cfg.beta_loc, c_cfg.beta_scale))
            omega = numpyro.sample("report_omega",
                                   dist.Gamma(c_cfg.omega_shape, c_cfg.omega_rate))

        def report_terms(theta):
            return reports.log_likelihood(design, theta, alpha, beta, omega, config)

    # the branches summed out per participant (`teachermodel.branches`): the sign of logit B
    # (axis 0, when summed out) × F = 1 or not (axis 1, with the point mass)
    fold = config.bias_sign.summed_out and prior != "self-report"
    thetas, log_w, correction = branches.prior_weights(theta, mu, tau[:, None] * chol, share,
                                                       fold=fold)
    if feedback is None:  # the prior: draw the indicator instead of summing it out
        if share is not None:
            with numpyro.plate("participant", n_p):
                prob = numpyro.deterministic("answers_all_prob", jnp.full(n_p, share))
                one = numpyro.sample("answers_all", dist.Bernoulli(prob))
            natural = natural.at[:, 0].set(jnp.where(one > 0, 1.0, natural[:, 0]))
        if fold:
            with numpyro.plate("participant", n_p):
                numpyro.deterministic("bias_positive_prob", jnp.exp(log_w[0]).sum(0))
        numpyro.deterministic("attributes", natural)
        if report_terms is not None:
            with numpyro.plate("participant", n_p):
                numpyro.factor("self_report", report_terms(theta))
        return
    numpyro.deterministic("attributes", natural)

    def loglik(natural):
        return _feedback_log_likelihood(design, feedback, natural, kappa, delay_shape,
                                        stray_rate, likelihood, config, band)

    if share is not None and config.answers_all.pseudo_prior and prior != "self-report":
        log_w, mass = branches.pseudo_prior(log_w, thetas, mu, tau[:, None] * chol, design,
                                            feedback, likelihood, config.answers_all)
        correction = mass if correction is None else correction + mass
    if correction is not None:  # the sampled θ's prior → the branches' joint prior
        with numpyro.plate("participant", n_p):
            numpyro.factor("branch_prior", correction)
    naturals = to_natural(thetas)[:, None]
    if share is not None:
        naturals = jnp.concatenate([naturals.at[..., 0].set(1.0), naturals], 1)
    # every branch's log-likelihood in one vectorised call (one scan for `attribution`)
    ll = jax.vmap(loglik)(naturals.reshape(-1, n_p, n_k)).reshape(log_w.shape)
    joint_w = log_w
    if report_terms is not None:
        rep = jax.vmap(report_terms)(thetas)[:, None]
        if share is not None:  # a report of F is read as one of F = 1 (clipped like it)
            one = report_link(jnp.ones(n_k), config)[0]
            rep = jnp.concatenate([jax.vmap(report_terms)(thetas.at[..., 0].set(one))[:, None],
                                   rep], 1)
        joint_w = log_w + rep
    total = jax.nn.logsumexp(joint_w + ll, (0, 1))
    ll_reports = 0.0 if report_terms is None else jax.nn.logsumexp(joint_w, (0, 1))
    prob = jnp.exp(joint_w + ll - total)
    with numpyro.plate("participant", n_p):
        if share is not None:
            numpyro.deterministic("answers_all_prob", jnp.clip(prob[:, 0].sum(0), 0.0, 1.0))
        if prob.shape[0] == 2:
            numpyro.deterministic("bias_positive_prob", jnp.clip(prob[0].sum(0), 0.0, 1.0))
        if report_terms is not None:
            numpyro.factor("self_report", ll_reports)
        numpyro.factor("feedback", total - ll_reports)
    if prob.size > n_p:
        numpyro.deterministic("branch_prob", branches.table(prob, theta))


def _partly_centred_theta(mu, scale, centred: list[int], who):
    """θ_p ~ MultivariateNormal(mu, scale·scaleᵀ) [P, 5]: the attributes ``centred`` given the
    rest (site ``theta_centred``) are sampled directly for the people ``who`` [P] and as
    standard normals for the others; the rest is non-centred (site ``z_rest``)."""
    n_p = who.shape[0]
    c = np.array(centred)
    r = np.array([k for k in range(len(ATTRIBUTES)) if k not in centred])
    cov = scale @ scale.T
    chol_r = jnp.linalg.cholesky(cov[np.ix_(r, r)])
    with numpyro.plate("participant", n_p):
        z = numpyro.sample("z_rest", dist.Normal(0.0, 1.0).expand([len(r)]).to_event(1))
    theta_r = mu[r] + z @ chol_r.T
    gain = jax.scipy.linalg.cho_solve((chol_r, True), cov[np.ix_(r, c)])
    loc = mu[c] + (theta_r - mu[r]) @ gain
    chol_c = jnp.linalg.cholesky(cov[np.ix_(c, c)] - cov[np.ix_(c, r)] @ gain)
    centre = who[:, None]
    with numpyro.plate("participant", n_p):
        raw = numpyro.sample("theta_centred", dist.MultivariateNormal(
            jnp.where(centre, loc, 0.0),
            scale_tril=jnp.where(centre[..., None], chol_c, jnp.eye(len(c)))))
    theta_c = jnp.where(centre, raw, loc + raw @ chol_c.T)
    return jnp.zeros((n_p, len(ATTRIBUTES))).at[:, r].set(theta_r).at[:, c].set(theta_c)


def complete_posterior(key, samples: dict, *, prior: str = "population") -> dict:
    """Posterior draws with the summed-out branches drawn from ``branch_prob``: the sign of
    logit B and ``answers_all`` (F = 1 in ``attributes``; outside the self-report ``prior``
    mode, ``theta`` frequency drawn there from its full conditional, the population normal
    given the rest); a no-op without ``branch_prob``.  ``samples``: site → [..., P, ...]."""
    return branches.complete(key, samples, population=prior != "self-report")


def _feedback_log_likelihood(design, feedback, natural, kappa, delay_shape, stray_rate,
                             likelihood, config, band):
    """Per participant log-likelihood of the feedback at the attributes ``natural`` [P, 5]."""
    n_p = design.n_participants
    attributes = fb.Attributes(*(natural[:, k] for k in range(len(ATTRIBUTES))))
    if likelihood == "latest":
        return fb.log_density_latest_from_statistics(
            feedback, attributes, kappa, delay_shape, design.n_actions,
            stray_rate=stray_rate, stray_plus=STRAY_PLUS)
    sp = design.session_participant
    per_session = fb.log_density_attribution(
        fb.Attributes(*(a[sp] for a in attributes)), kappa[sp], delay_shape[sp],
        design.rank, design.t_start, feedback.time, feedback.value, design.n_actions,
        action_mask=design.action_mask, press_mask=feedback.mask,
        stray_rate=stray_rate, stray_plus=STRAY_PLUS,
        max_delay=config.attribution.max_delay, band=band)
    return jax.ops.segment_sum(per_session, sp, n_p)
