"""The discrete branches `teacher_v1` sums out per participant, and their completion.

Two choices are summed out of the likelihood, so NUTS sees no discrete site and no valley
between modes:

- whether F = 1 exactly (``answers_all``, the point mass; share π);
- the sign of logit B (``bias_sign.summed_out``): bias drops one sign only (DESIGN §4b), so a
  person who answers every action but a few has two modes of B, one either side of ½.

For the sign, the sampled density of θ_p, N(θ_p; mu, Σ), is reweighted to its fold

    ½ Σ_± N(θ_p^±; mu, Σ),   θ_p^± = θ_p with logit B = ±|θ_pB|,

which is symmetric in the sign and integrates to 1 over θ_p: the posterior of everything else
is the model's own, and a chain may stay on one side.  Each sign then weighs its branch by
P(sign | |θ_pB|, the population) = N(θ_p^±) / Σ_± N(θ_p^±).  `complete` draws the branch
from its full conditional after sampling, which gives exact draws of the model.

In the F = 1 branch the feedback does not depend on θ_pF (logit F were the person to skip),
so its full conditional there is the population normal given the other four attributes,
N_c(θ_pF) (`frequency_conditional`).  `complete` draws it afresh from N_c for every draw
that lands in the branch, rather than keeping the value NUTS carried: still exact joint draws
of the model, and less autocorrelated (benchmarks/RESULTS.md).

For a person the data leave in both branches, θ_pF has two modes: the F < 1 branch's
posterior and, in the F = 1 branch, N_c, which NUTS moves between slowly.  With
``answers_all.pseudo_prior`` the F = 1 branch's weight is multiplied by g(θ_pF) / N_c(θ_pF),
where g is a normal density near the F < 1 posterior (`pseudo_prior`) that depends on
everything but θ_pF: a pseudo-prior (Carlin & Chib 1995).  Since g integrates to 1 over θ_pF,
as N_c does, the posterior of everything but θ_pF in the F = 1 branch is unchanged, and so is
the marginal likelihood; θ_pF there follows g, which is why `complete` must redraw it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpyro.distributions as dist

from teachermodel import studydata
from teachermodel.priors import ATTRIBUTES

__all__ = ["complete", "frequency_conditional", "prior_weights", "pseudo_prior", "table"]

_BIAS = ATTRIBUTES.index("bias")
_FREQUENCY = ATTRIBUTES.index("frequency")
_OTHERS = np.array([k for k in range(len(ATTRIBUTES)) if k != _FREQUENCY])


def prior_weights(theta, mu, scale, share, *, fold: bool):
    """The branches' parameters and log prior weights given the sampled θ [P, 5].

    Parameters
    ----------
    theta, mu, scale
        θ [P, 5], the population mean [5] and the Cholesky factor [5, 5] of its covariance.
    share
        π, or ``None`` without the point mass at F = 1.
    fold
        Sum out the sign of logit B.

    Returns
    -------
    thetas
        [S, P, 5]: θ at each sign of logit B (S = 2 with ``fold``, else θ itself, S = 1).
    log_w
        [S, F, P]: log P(branch | θ, the population); F = 2 with the point mass (F = 1 first).
    correction
        [P]: log ½ Σ_± N(θ^±) − log N(θ; mu, Σ), the factor that turns the sampled density
        into its fold; ``None`` without ``fold``.
    """
    n_p = theta.shape[0]
    thetas, log_w, correction = theta[None], jnp.zeros((1, n_p)), None
    if fold:
        population = dist.MultivariateNormal(mu, scale_tril=scale)
        size = jnp.abs(theta[:, _BIAS])
        thetas = jnp.stack([theta.at[:, _BIAS].set(size), theta.at[:, _BIAS].set(-size)])
        log_prior = population.log_prob(thetas)
        norm = jax.nn.logsumexp(log_prior, 0)
        log_w = log_prior - norm
        correction = norm - jnp.log(2.0) - population.log_prob(theta)
    log_w = log_w[:, None]
    if share is not None:
        log_w = log_w + jnp.stack([jnp.log(share), jnp.log1p(-share)])[:, None]
    return thetas, log_w, correction


def table(prob, theta):
    """The branch probabilities ``prob`` [S, F, P] as ``branch_prob`` [P, 4]: (B > ½, F = 1),
    (B > ½, F < 1), (B < ½, F = 1), (B < ½, F < 1); without the fold (S = 1) the sign is
    the sampled θ's, without the point mass (F = 1) F < 1."""
    if prob.shape[0] == 1:
        zero = jnp.zeros_like(prob[0])
        prob = jnp.where(theta[:, _BIAS] >= 0, jnp.stack([prob[0], zero]),
                         jnp.stack([zero, prob[0]]))
    if prob.shape[1] == 1:
        prob = jnp.concatenate([jnp.zeros_like(prob), prob], 1)
    return jnp.moveaxis(prob.reshape(4, -1), 0, -1)


def frequency_conditional(theta, mu, scale):
    """Mean and sd of θ_F given the other four attributes under N(mu, scale·scaleᵀ).

    ``theta`` [..., P, 5], ``mu`` [..., 5], ``scale`` [..., 5, 5] (leading dims broadcast);
    returns two arrays [..., P].
    """
    f, r = _FREQUENCY, _OTHERS
    cov = scale @ jnp.swapaxes(scale, -1, -2)
    gain = jnp.linalg.solve(cov[..., r[:, None], r], cov[..., r, f][..., None])[..., 0]
    var = cov[..., f, f] - (cov[..., f, r] * gain).sum(-1)
    loc = mu[..., None, f] + ((theta[..., r] - mu[..., None, r]) * gain[..., None, :]).sum(-1)
    return loc, jnp.sqrt(var)[..., None] * jnp.ones_like(loc)


def pseudo_prior(log_w, thetas, mu, scale, design, feedback, likelihood, answers_all):
    """The branches' log prior weights with the pseudo-prior g on θ_F in the F = 1 branch.

    g ∝ N_c(θ_F) · N(θ_F; logit a, w² / ((n + 1) a (1 − a))), a = (n (1 − s) + ½) / (n + 1)
    for a person with n actions and a share s of them silent: the conditional prior times a
    normal approximation of the binomial likelihood of the share answered, widened by
    w = ``answers_all.pseudo_prior_width`` because bias and late presses leave actions silent
    too.

    Parameters
    ----------
    log_w, thetas, mu, scale
        `prior_weights`' log weights [S, 2, P] and θ at each sign [S, P, 5]; the population
        mean [5] and the Cholesky factor [5, 5] of its covariance.
    design, feedback, likelihood
        The data (`teachermodel.studydata`).
    answers_all
        `teachermodel.priors.AnswersAll`.

    Returns
    -------
    log_w
        [S, 2, P]: the weights with the F = 1 branch's times g / N_c, normalised again.
    mass
        [P]: the log normaliser, a factor of the density NUTS sees.
    """
    n = studydata.actions_per_participant(design)
    answered = (n * (1.0 - studydata.silent_share(design, feedback, likelihood)) + 0.5) / (n + 1)
    data_loc = jnp.log(answered) - jnp.log1p(-answered)
    data_var = answers_all.pseudo_prior_width ** 2 / ((n + 1.0) * answered * (1.0 - answered))
    loc, sd = frequency_conditional(thetas, mu, scale)
    precision = sd ** -2 + 1.0 / data_var
    g = dist.Normal((loc * sd ** -2 + data_loc / data_var) / precision, precision ** -0.5)
    x = thetas[..., _FREQUENCY]
    log_w = log_w.at[:, 0].add(g.log_prob(x) - dist.Normal(loc, sd).log_prob(x))
    mass = jax.nn.logsumexp(log_w, (0, 1))
    return log_w - mass, mass


def complete(key, samples: dict, *, population: bool = True) -> dict:
    """Posterior draws with the summed-out branches drawn from ``branch_prob`` (see
    `teachermodel.model.complete_posterior`); ``population``: θ's prior is the population
    normal (``mu``, ``tau``, ``L``), so θ_F is drawn afresh in the F = 1 branch."""
    if "branch_prob" not in samples:
        return dict(samples)
    key, key_f = jax.random.split(key)
    pick = jax.random.categorical(key, jnp.log(jnp.asarray(samples["branch_prob"])))
    positive, one = pick < 2, pick % 2 == 0
    theta = jnp.asarray(samples["theta"])
    size = jnp.abs(theta[..., _BIAS])
    theta = theta.at[..., _BIAS].set(jnp.where(positive, size, -size))
    attributes = jnp.asarray(samples["attributes"])
    attributes = attributes.at[..., _BIAS].set(jax.nn.sigmoid(theta[..., _BIAS]))
    out = {**samples, "theta": theta}
    if "answers_all_prob" in samples:
        if population:
            scale = jnp.asarray(samples["tau"])[..., :, None] * jnp.asarray(samples["L"])
            loc, sd = frequency_conditional(theta, jnp.asarray(samples["mu"]), scale)
            fresh = loc + sd * jax.random.normal(key_f, loc.shape)
            out["theta"] = theta.at[..., _FREQUENCY].set(
                jnp.where(one, fresh, theta[..., _FREQUENCY]))
        out["answers_all"] = one.astype(jnp.int32)
        attributes = attributes.at[..., _FREQUENCY].set(
            jnp.where(one, 1.0, attributes[..., _FREQUENCY]))
    out["attributes"] = attributes
    return out
