"""teacher_v1: prior predictive, log-likelihood wiring, prior modes, studydata arrays."""

from __future__ import annotations

from functools import partial

import fitdata
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numpyro.infer import Predictive, log_likelihood
from scipy import stats
from scipy.special import expit

from teachermodel import extract, feedback, priors, studydata
from teachermodel.errors import StudyError
from teachermodel.model import DIMS, LIKELIHOODS, PRIOR_MODES, report_link, teacher_v1

CONFIG = priors.load()
FOLDED = CONFIG.model_copy(update={"bias_sign": priors.BiasSign(summed_out=True),
                                   "answers_all": priors.AnswersAll(pseudo_prior=True)})


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return studydata.from_study(fitdata.study(tmp_path_factory.mktemp("m") / "study"))


@pytest.fixture(scope="module")
def data_no_reports(tmp_path_factory):
    return studydata.from_study(
        fitdata.study(tmp_path_factory.mktemp("m") / "study", reports=False))


def _model(prior="population", likelihood="latest", config=CONFIG):
    return partial(teacher_v1, config=config, prior=prior, likelihood=likelihood)


@pytest.fixture(scope="module")
def prior_draws(data):
    """4000 prior draws per prior mode, computed once (compiling Predictive dominates)."""
    cache = {}

    def get(prior):
        if prior not in cache:
            cache[prior] = {k: np.asarray(v) for k, v in Predictive(
                _model(prior), num_samples=4000)(jax.random.key(0), data.design).items()}
        return cache[prior]

    return get


@pytest.mark.parametrize("prior", PRIOR_MODES)
def test_prior_predictive_runs_and_respects_ranges(data, prior_draws, prior):
    draws = prior_draws(prior)
    n_p = data.design.n_participants
    assert draws["attributes"].shape == (4000, n_p, 5)
    assert draws["theta"].shape == (4000, n_p, 5)
    assert draws["corr"].shape == (4000, 5, 5)
    assert draws["kappa"].shape == (4000, n_p)
    assert "feedback" not in draws  # no observations: prior only
    a = np.asarray(draws["attributes"])
    probs = a[..., [2, 3, 4]]
    assert np.all((probs > 0) & (probs < 1)) and np.all(a[..., 1] > 0)
    one = draws["answers_all"] == 1  # the point mass at F = 1, else logit-normal F < 1
    np.testing.assert_array_equal(a[..., 0] == 1.0, one)
    np.testing.assert_allclose(a[..., 0][~one], expit(draws["theta"][..., 0][~one]))
    assert abs(one.mean() - draws["answers_all_share"].mean()) < 0.01
    assert draws["delay_shape"].shape == (4000, n_p) and np.all(draws["delay_shape"] > 0)
    kappa = np.asarray(draws["kappa"])
    assert np.all((kappa > 0) & (kappa <= CONFIG.kappa.max))
    assert set(DIMS) >= {k for k in draws if np.ndim(draws[k]) > 1}
    corr = np.asarray(draws["corr"])
    np.testing.assert_allclose(np.diagonal(corr, axis1=1, axis2=2), 1.0, atol=1e-12)


def test_prior_covers_plausible_teachers(prior_draws):
    """The population prior puts mass on typical people and on near-oracles alike."""
    a = prior_draws("population")["attributes"][:, 0]
    freq, delay, strict, bias, acc = a.T
    assert 0.4 < np.mean(freq == 1.0) < 0.6 and 0.5 < np.mean(freq > 0.95) < 0.8
    shape = prior_draws("population")["delay_shape"][:, 0]
    assert np.quantile(shape, 0.05) < 0.25 and np.quantile(shape, 0.95) > 1.0
    assert np.quantile(delay, 0.05) < 0.3 and np.quantile(delay, 0.95) > 1.5
    assert np.quantile(strict, 0.05) < 0.2 and np.quantile(strict, 0.95) > 0.85
    assert 0.3 < np.median(bias) < 0.7
    assert np.quantile(acc, 0.1) < 0.7 and np.quantile(acc, 0.9) > 0.95


def _feedback_module_log_likelihood(data, draws, i, likelihood, frequency, bias=None):
    """Per participant log-likelihood of draw ``i`` straight from `teachermodel.feedback`,
    with frequency ``frequency`` [P] (and bias ``bias``) in place of the draw's."""
    d, obs = data.design, data.presses
    sp = np.asarray(d.session_participant)
    a = np.array(draws["attributes"][i])
    a[:, 0] = frequency
    if bias is not None:
        a[:, 3] = bias
    attrs = feedback.Attributes(*(a[sp, k] for k in range(5)))
    args = (attrs, draws["kappa"][i, sp], draws["delay_shape"][i, sp], d.rank, d.t_start,
            obs.time, obs.value, d.n_actions)
    kw = dict(action_mask=d.action_mask, press_mask=obs.mask, stray_rate=draws["stray_rate"][i])
    if likelihood == "latest":
        per_session = feedback.log_density_latest(*args, **kw)
    else:
        per_session = feedback.log_density_attribution(
            *args, max_delay=CONFIG.attribution.max_delay, **kw)
    return np.bincount(sp, weights=np.asarray(per_session))


def _population_log_prior(draws, i, theta):
    """log MultivariateNormal(θ_p; mu, diag(tau) L Lᵀ diag(tau)) per participant (SciPy)."""
    scale = draws["tau"][i][:, None] * np.asarray(draws["L"][i])
    normal = stats.multivariate_normal(draws["mu"][i], scale @ scale.T)
    return np.array([normal.logpdf(t) for t in theta])


def _pseudo_prior_ratio(data, draws, i, likelihood, theta):
    """log g(θ_F) − log N_c(θ_F) per participant (FOLDED's pseudo-prior): N_c = θ_F's normal
    given the other four (precision form), g ∝ N_c × the widened binomial approximation."""
    scale = draws["tau"][i][:, None] * np.asarray(draws["L"][i])
    precision = np.linalg.inv(scale @ scale.T)
    mu = np.asarray(draws["mu"][i])
    loc = mu[0] - (theta[:, 1:] - mu[1:]) @ precision[0, 1:] / precision[0, 0]
    var = 1.0 / precision[0, 0]
    n = np.asarray(studydata.actions_per_participant(data.design))
    silent = np.asarray(studydata.silent_share(data.design, data.observations(likelihood),
                                               likelihood))
    a = (n * (1 - silent) + 0.5) / (n + 1)
    data_var = FOLDED.answers_all.pseudo_prior_width ** 2 / ((n + 1) * a * (1 - a))
    g_var = 1.0 / (1.0 / var + 1.0 / data_var)
    g_loc = g_var * (loc / var + np.log(a / (1 - a)) / data_var)
    return (stats.norm(g_loc, np.sqrt(g_var)).logpdf(theta[:, 0])
            - stats.norm(loc, np.sqrt(var)).logpdf(theta[:, 0]))


def _branches(data, draws, i, likelihood, reports=None):
    """Reference log weights [P, sign (B > ½, B < ½), F = 1 or not] of draw ``i``: the joint
    prior of the branches (θ's population normal at either sign of logit B, ½ each, times the
    pseudo-prior's g / N_c for F = 1), the share π, the reports (a function of θ [P, 5]) and
    the feedback likelihood; returns (log prior × reports, log of all of it, the branch_prior
    factor)."""
    theta = np.array(draws["theta"][i])
    signed = [theta.copy(), theta.copy()]
    signed[0][:, 3], signed[1][:, 3] = np.abs(theta[:, 3]), -np.abs(theta[:, 3])
    share = draws["answers_all_share"][i]
    top = np.log((1 - CONFIG.self_report.clip) / CONFIG.self_report.clip)
    joint = np.zeros((len(theta), 2, 2))  # the branches' joint prior
    for s, t in enumerate(signed):
        joint[:, s, 0] = (np.log(0.5 * share) + _population_log_prior(draws, i, t)
                          + _pseudo_prior_ratio(data, draws, i, likelihood, t))
        joint[:, s, 1] = np.log(0.5 * (1 - share)) + _population_log_prior(draws, i, t)
    norm = _logsumexp(joint)
    prior_w, full = joint - norm[:, None, None], np.zeros_like(joint)
    for s, t in enumerate(signed):
        for f in range(2):
            if reports is not None:
                read = t.copy()
                if f == 0:
                    read[:, 0] = top
                prior_w[:, s, f] += reports(read)
            freq = 1.0 if f == 0 else expit(t[:, 0])
            full[:, s, f] = prior_w[:, s, f] + _feedback_module_log_likelihood(
                data, draws, i, likelihood, freq, expit(t[:, 3]))
    return prior_w, full, norm - _population_log_prior(draws, i, theta)


def _logsumexp(x):
    return np.logaddexp.reduce(x.reshape(len(x), -1), axis=1)


@pytest.mark.parametrize("likelihood", LIKELIHOODS)
def test_log_likelihood_per_participant_matches_feedback_module(data, likelihood):
    """The factor sums out the sign of logit B (weighted by θ's population prior at either
    sign) and F = 1 (share π) against the logit-normal F, each branch the feedback module's
    own log-likelihood; the branch probabilities are the posterior weights."""
    model = _model(likelihood=likelihood, config=FOLDED)
    obs = data.observations(likelihood)
    # prior draws with the data given: who is sampled centred depends on the data
    draws = Predictive(model, num_samples=3)(jax.random.key(2), data.design, obs)
    ll = log_likelihood(model, draws, data.design, obs)
    assert set(ll) == {"feedback", "branch_prior"}
    assert ll["feedback"].shape == (3, data.design.n_participants)
    sites = ["answers_all_prob", "bias_positive_prob", "branch_prob"]
    det = Predictive(model, posterior_samples=draws, return_sites=sites)(
        jax.random.key(3), data.design, obs)
    for i in range(3):
        _, full, fold = _branches(data, draws, i, likelihood)
        total = _logsumexp(full)
        np.testing.assert_allclose(ll["feedback"][i], total, rtol=1e-9)
        np.testing.assert_allclose(ll["branch_prior"][i], fold, rtol=1e-9, atol=1e-12)
        prob = np.exp(full - total[:, None, None])
        np.testing.assert_allclose(det["branch_prob"][i], prob.reshape(-1, 4), atol=1e-10)
        np.testing.assert_allclose(det["answers_all_prob"][i], prob[:, :, 0].sum(1), atol=1e-10)
        np.testing.assert_allclose(det["bias_positive_prob"][i], prob[:, 0].sum(1), atol=1e-10)


def _centred_prior_draw(data, config, seed):
    """One prior draw of the sampled sites of the centred hierarchy (``config``)."""
    draw = Predictive(partial(teacher_v1, config=config), num_samples=1)(
        jax.random.key(seed), data.design)
    sites = ("mu", "tau", "L", "kappa_mean", "kappa_sd", "delay_shape_mean", "delay_shape_sd",
             "stray_rate", "answers_all_share", "theta", "kappa_eta", "delay_shape_eta")
    return {name: draw[name][0] for name in sites}


def test_summing_out_the_bias_sign_keeps_the_posterior(data):
    """Along one person's logit B (the rest fixed) the folded density NUTS sees is symmetric
    and has the same integral as the model with the sign sampled, so the posterior of
    everything else is unchanged."""
    from numpyro.infer.util import log_density

    centred = FOLDED.model_copy(update={"hierarchy": priors.Hierarchy(parameterization="centred")})
    plain = centred.model_copy(update={"bias_sign": priors.BiasSign(summed_out=False)})
    obs = data.observations("latest")
    params = _centred_prior_draw(data, centred, 7)
    grid = np.linspace(-10.0, 10.0, 5001)

    def density(config):  # participant 0's terms: θ's prior and the factors
        def one(x):
            theta = params["theta"].at[0, 3].set(x)
            _, trace = log_density(partial(teacher_v1, config=config), (data.design, obs), {},
                                   {**params, "theta": theta})
            return sum(trace[name]["fn"].log_prob(trace[name]["value"])[0]
                       for name in ("theta", "branch_prior", "feedback") if name in trace)
        return np.asarray(jax.jit(jax.vmap(one))(grid))

    folded, sampled = density(centred), density(plain)
    assert not np.allclose(folded, sampled)  # the fold changes the density pointwise ...
    np.testing.assert_allclose(folded, folded[::-1], rtol=1e-9)
    top = max(folded.max(), sampled.max())
    np.testing.assert_allclose(np.trapezoid(np.exp(folded - top), grid),  # ... not its integral
                               np.trapezoid(np.exp(sampled - top), grid), rtol=1e-6)


@pytest.mark.parametrize("fold", [False, True])
def test_pseudo_prior_keeps_the_posterior(data, fold):
    """Along the logit F of the person who answers the most actions (the rest fixed), the
    pseudo-prior changes the density NUTS sees but not its integral, nor the mass of the
    F = 1 branch: the posterior of everything but logit F in that branch is unchanged."""
    from numpyro.infer.util import log_density

    off = CONFIG.model_copy(update={
        "hierarchy": priors.Hierarchy(parameterization="centred"),
        "bias_sign": priors.BiasSign(summed_out=fold),
        "answers_all": priors.AnswersAll(pseudo_prior=False)})
    on = off.model_copy(update={"answers_all": priors.AnswersAll(pseudo_prior=True)})
    obs = data.observations("latest")
    p = int(np.argmin(studydata.silent_share(data.design, obs, "latest")))
    params = _centred_prior_draw(data, off, 8)
    grid = np.linspace(-15.0, 20.0, 7001)

    def density(config):  # person p's terms: θ's prior and the factors; P(F = 1 | the rest)
        def one(x):
            theta = params["theta"].at[p, 0].set(x)
            _, trace = log_density(partial(teacher_v1, config=config), (data.design, obs), {},
                                   {**params, "theta": theta})
            log_p = sum(trace[name]["fn"].log_prob(trace[name]["value"])[p]
                        for name in ("theta", "branch_prior", "feedback") if name in trace)
            return log_p, trace["answers_all_prob"]["value"][p]
        return [np.asarray(a) for a in jax.jit(jax.vmap(one))(grid)]

    (log_on, one_on), (log_off, one_off) = density(on), density(off)
    top = max(log_on.max(), log_off.max())
    w_on, w_off = np.exp(log_on - top), np.exp(log_off - top)
    mass_on, mass_off = np.trapezoid(w_on * one_on, grid), np.trapezoid(w_off * one_off, grid)
    assert 0.01 < mass_off / np.trapezoid(w_off, grid) < 0.99  # both branches matter here
    assert not np.allclose(log_on, log_off)
    np.testing.assert_allclose(np.trapezoid(w_on, grid), np.trapezoid(w_off, grid), rtol=1e-6)
    np.testing.assert_allclose(mass_on, mass_off, rtol=1e-6)


def test_calibrated_reports_weigh_every_branch(data):
    """feedback + self_report = the sum over the branches of feedback and reports together,
    a frequency report read against F = 1 clipped like the reports."""
    from teachermodel.reports import log_likelihood as _report_log_likelihood

    model = _model(prior="calibrated", config=FOLDED)
    draws = Predictive(model, num_samples=2)(jax.random.key(5), data.design,
                                             data.observations("latest"))
    ll = log_likelihood(model, draws, data.design, data.observations("latest"))
    for i in range(2):
        reports = [draws[f"report_{x}"][i] for x in ("alpha", "beta", "omega")]
        prior_w, full, _ = _branches(data, draws, i, "latest", lambda t, r=reports: np.asarray(
            _report_log_likelihood(data.design, t, *r, CONFIG)))
        np.testing.assert_allclose(ll["feedback"][i] + ll["self_report"][i], _logsumexp(full),
                                   rtol=1e-9)
        np.testing.assert_allclose(ll["self_report"][i], _logsumexp(prior_w), rtol=1e-9)


def test_without_either_sum_the_factor_is_the_plain_likelihood(data):
    spec = CONFIG.model_copy(update={"answers_all": priors.AnswersAll(enabled=False),
                                     "bias_sign": priors.BiasSign(summed_out=False)})
    model = partial(teacher_v1, config=spec)
    draws = Predictive(model, num_samples=2)(jax.random.key(4), data.design)
    assert "answers_all" not in draws and np.all(draws["attributes"][..., 0] < 1)
    ll = log_likelihood(model, draws, data.design, data.observations("latest"))
    assert set(ll) == {"feedback"}
    for i in range(2):
        np.testing.assert_allclose(ll["feedback"][i], _feedback_module_log_likelihood(
            data, draws, i, "latest", draws["attributes"][i, :, 0]), rtol=1e-9)


def test_complete_posterior_draws_the_branches_from_their_conditional():
    from teachermodel.model import complete_posterior

    # per participant P(B > ½, F = 1), P(B > ½, F < 1), P(B < ½, F = 1), P(B < ½, F < 1)
    table = np.array([[0.0, 1.0, 0.0, 0.0], [0.1, 0.2, 0.3, 0.4], [0.0, 0.0, 0.5, 0.5]])
    prob = np.broadcast_to(table, (2, 4000, 3, 4))  # chain, draw, participant, branch
    theta = np.full((2, 4000, 3, 5), 0.4)
    attributes = np.full((2, 4000, 3, 5), 0.7)
    corr = np.full((5, 5), 0.3) + 0.7 * np.eye(5)
    corr[0, 3] = corr[3, 0] = -0.5
    mu, tau = np.array([1.5, -0.5, 0.4, 0.2, 1.7]), np.array([1.0, 0.5, 1.0, 0.75, 0.75])
    samples = {"branch_prob": prob, "answers_all_prob": prob[..., [0, 2]].sum(-1),
               "theta": theta, "attributes": attributes, "mu": mu, "tau": tau,
               "L": np.linalg.cholesky(corr)}
    out = complete_posterior(jax.random.key(0), samples)
    one = np.asarray(out["answers_all"])
    positive = np.asarray(out["theta"])[..., 3] > 0
    np.testing.assert_allclose(one.mean((0, 1)), [0.0, 0.4, 0.5], atol=0.02)
    np.testing.assert_allclose(positive.mean((0, 1)), [1.0, 0.3, 0.0], atol=0.02)
    np.testing.assert_allclose((one * positive).mean((0, 1)), [0.0, 0.1, 0.0], atol=0.02)
    completed = np.asarray(out["theta"])
    np.testing.assert_allclose(np.abs(completed[..., 3]), 0.4)
    np.testing.assert_array_equal(completed[..., 1:3], 0.4)
    np.testing.assert_array_equal(completed[..., 0][one == 0], 0.4)  # F < 1: as sampled
    # F = 1: θ_F drawn from the population normal given the other four (precision form)
    precision = np.linalg.inv(tau[:, None] * corr * tau)
    for sign in (1, -1):
        rest = np.array([0.4, 0.4, 0.4 * sign, 0.4])
        loc = mu[0] - precision[0, 1:] @ (rest - mu[1:]) / precision[0, 0]
        picked = completed[..., 1, 0][(one[..., 1] == 1) & (positive[..., 1] == (sign > 0))]
        assert picked.size > 300
        assert abs(picked.mean() - loc) < 4 * picked.std() / np.sqrt(picked.size)
        assert stats.kstest(picked, stats.norm(loc, precision[0, 0] ** -0.5).cdf).pvalue > 1e-3
    a = np.asarray(out["attributes"])
    np.testing.assert_array_equal(a[..., 0], np.where(one == 1, 1.0, 0.7))
    np.testing.assert_allclose(a[..., 3], np.where(positive, expit(0.4), expit(-0.4)))
    np.testing.assert_array_equal(a[..., [1, 2, 4]], 0.7)
    again = complete_posterior(jax.random.key(0), samples)
    np.testing.assert_array_equal(again["answers_all"], one)  # same key ⇒ same draws
    np.testing.assert_array_equal(again["theta"], completed)
    # self-report mode: θ's prior is not the population normal, θ_F stays as sampled
    kept = complete_posterior(jax.random.key(0), samples, prior="self-report")
    np.testing.assert_array_equal(np.asarray(kept["theta"])[..., 0], 0.4)
    assert complete_posterior(jax.random.key(0), {"mu": 1.0}) == {"mu": 1.0}


def test_self_report_mode_centres_reported_attributes(data, prior_draws):
    theta = prior_draws("self-report")["theta"]
    observed = np.asarray(data.design.report_observed)
    centre = np.asarray(report_link(data.design.report_value, CONFIG))
    width = np.array(CONFIG.attributes.column("report_width"))
    for p, k in zip(*np.nonzero(observed), strict=True):
        assert abs(theta[:, p, k].mean() - centre[p, k]) < 0.1
        assert abs(theta[:, p, k].std() / width[k] - 1.0) < 0.1
    # the missing report (last participant's bias) falls back to the population prior
    p, k = np.argwhere(~observed)[0]
    mu = CONFIG.attributes.bias.mu_loc
    assert abs(theta[:, p, k].mean() - mu) < 0.1
    assert theta[:, p, k].std() > CONFIG.attributes.bias.mu_scale


def test_report_link_clips_away_from_bounds():
    value = jnp.array([[1.0, 0.0, 0.0, 1.0, 0.5]])
    link = np.asarray(report_link(value, CONFIG))[0]
    eps, floor = CONFIG.self_report.clip, CONFIG.self_report.delay_floor
    np.testing.assert_allclose(link, [np.log((1 - eps) / eps), np.log(floor),
                                      np.log(eps / (1 - eps)), np.log((1 - eps) / eps), 0.0])


def test_calibrated_report_terms_are_censored_at_slider_bounds(data):
    from teachermodel.reports import log_likelihood as _report_log_likelihood

    d = data.design
    theta = jnp.zeros((d.n_participants, 5)) + 0.3
    alpha, beta, omega = jnp.full(5, 0.2), jnp.full(5, 0.8), jnp.full(5, 0.7)
    got = np.asarray(_report_log_likelihood(d, theta, alpha, beta, omega, CONFIG))
    y = np.asarray(report_link(d.report_value, CONFIG))
    loc = 0.2 + 0.8 * 0.3
    expected = np.zeros(d.n_participants)
    upper_acc = np.log(0.99 / 0.01)  # accuracy reports of 1.0 ≥ report_upper 0.99
    for p in range(d.n_participants):
        for k in range(5):
            if not d.report_observed[p, k]:
                continue
            if k == 4:
                expected[p] += stats.norm.logsf(upper_acc, loc, 0.7)
            else:
                expected[p] += stats.norm.logpdf(y[p, k], loc, 0.7)
    np.testing.assert_allclose(got, expected, rtol=1e-9)


@pytest.mark.parametrize("prior", ["self-report", "calibrated"])
def test_report_modes_need_self_reports(data_no_reports, prior):
    with pytest.raises(StudyError, match="needs self-reports"):
        Predictive(_model(prior), num_samples=1)(jax.random.key(0), data_no_reports.design)


def test_studydata_arrays(data, tmp_path):
    d = data.design
    assert d.participants == ("a", "b", "c", "d")
    assert d.rank.shape == d.t_start.shape == d.action_mask.shape == (8, 15)
    np.testing.assert_array_equal(d.session_participant, np.repeat(np.arange(4), 2))
    assert np.all(np.isinf(np.where(data.presses.mask, np.inf, data.presses.time)))
    assert data.latest.counts.shape == (4, 5, 3)
    np.testing.assert_allclose(np.asarray(data.latest.counts).sum((1, 2)), 30)
    leaves = jax.tree_util.tree_leaves(data)
    assert all(isinstance(x, jax.Array) for x in leaves)


def test_section4a_statistics_match_extract(tmp_path):
    study = fitdata.study(tmp_path / "study", n_participants=3, seed=5)
    data = studydata.from_study(study)
    got = studydata.section4a_statistics(data.design, data.presses.time, data.presses.value,
                                         data.presses.mask)
    table = extract.extract(study).set_index("participant")
    for name, values in got.items():
        np.testing.assert_allclose(np.asarray(values), table[name].to_numpy(), rtol=1e-12,
                                   err_msg=name)


def test_off_grid_ranks_are_a_study_error(tmp_path):
    from teachermodel import logs

    actions, presses, _ = fitdata.tables(n_participants=1, reports=False)
    actions.loc[3, "rank"] = 0.3
    logs.write(tmp_path / "s", actions, presses, config=logs.StudyConfig(n_actions=5))
    with pytest.raises(StudyError, match="grid"):
        studydata.from_study(logs.load(tmp_path / "s"))


def test_centred_hierarchy_samples_the_same_prior(data, prior_draws):
    centred = CONFIG.model_copy(
        update={"hierarchy": priors.Hierarchy(parameterization="centred")})
    draws = Predictive(partial(teacher_v1, config=centred), num_samples=4000)(
        jax.random.key(1), data.design)
    assert "z" not in draws and draws["theta"].shape == (4000, data.design.n_participants, 5)
    for name in ("theta", "kappa", "delay_shape"):
        a = np.asarray(draws[name])[:, 0].reshape(4000, -1)
        b = prior_draws("population")[name][:, 0].reshape(4000, -1)
        for k in range(a.shape[1]):  # same marginal prior as the non-centred form
            assert stats.ks_2samp(a[:, k], b[:, k]).pvalue > 1e-3, (name, k)
    with pytest.raises(StudyError, match="non-centred"):
        Predictive(partial(teacher_v1, config=centred, prior="self-report"),
                   num_samples=2)(jax.random.key(0), data.design)


@pytest.mark.parametrize("centred", [("bias",), ("frequency", "accuracy")])
def test_partly_centred_hierarchy_samples_the_population_normal(data, centred):
    """Given the population draws, θ_p has the population normal whichever attributes are
    sampled centred (given the rest, for the people who leave few actions silent) and which
    non-centred."""
    obs = data.observations("latest")
    silent = np.asarray(studydata.silent_share(data.design, obs, "latest"))
    cut = float(np.median(silent))  # about half the people centred, half not
    spec = CONFIG.model_copy(update={"hierarchy": priors.Hierarchy(
        centred_attributes=centred, centred_silent_share=cut)})
    model = partial(teacher_v1, config=spec)
    hyper = Predictive(model, num_samples=1)(jax.random.key(8), data.design)
    n = 20000
    fixed = {k: np.repeat(np.asarray(hyper[k]), n, 0) for k in ("mu", "tau", "L")}
    draws = Predictive(model, posterior_samples=fixed)(jax.random.key(9), data.design, obs)
    assert "z" not in draws and draws["theta_centred"].shape == (n, data.design.n_participants,
                                                                 len(centred))
    scale = np.asarray(hyper["tau"][0])[:, None] * np.asarray(hyper["L"][0])
    cov = scale @ scale.T
    for p in (int(np.argmin(silent)), int(np.argmax(silent))):  # centred, non-centred
        theta = np.asarray(draws["theta"])[:, p]
        white = np.linalg.solve(np.linalg.cholesky(cov), (theta - hyper["mu"][0]).T).T
        np.testing.assert_allclose(white.mean(0), 0.0, atol=0.03)
        np.testing.assert_allclose(np.cov(white.T), np.eye(5), atol=0.04)
    raw = np.asarray(draws["theta_centred"])
    low, high = int(np.argmin(silent)), int(np.argmax(silent))
    np.testing.assert_allclose(raw[:, low], np.asarray(draws["theta"])[:, low][:, [
        priors.ATTRIBUTES.index(a) for a in centred]])  # sampled as θ itself
    np.testing.assert_allclose(raw[:, high].std(0), 1.0, atol=0.03)  # a standard normal
    assert silent[low] <= cut < silent[high]
    with pytest.raises(ValueError, match="twice"):
        priors.Hierarchy(centred_attributes=("bias", "bias"))


def test_delay_shape_parameterizations_sample_the_same_prior(data, prior_draws):
    spec = CONFIG.model_copy(update={"delay_shape": CONFIG.delay_shape.model_copy(
        update={"parameterization": "non-centred"})})
    draws = Predictive(partial(teacher_v1, config=spec), num_samples=4000)(
        jax.random.key(6), data.design)
    assert "delay_shape_z" in draws and "delay_shape_eta" not in draws
    assert "delay_shape_eta" in prior_draws("population")  # the default: centred
    a, b = np.asarray(draws["delay_shape"])[:, 0], prior_draws("population")["delay_shape"][:, 0]
    assert stats.ks_2samp(a, b).pvalue > 1e-3
