"""teacher_v2: prior predictive, coordinates, log-likelihood wiring, prior modes, studydata."""

from __future__ import annotations

from functools import partial

import fitdata
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from numpyro.infer import Predictive, log_likelihood
from scipy import stats
from scipy.special import expit, logit

from teachermodel import feedback
from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError
from teachermodel.model import spec as priors
from teachermodel.model.teacher_v2 import (
    DIMS,
    LIKELIHOODS,
    PRIOR_MODES,
    feedback_log_likelihood,
    for_prior,
    link_attributes,
    report_centre,
    report_link,
    teacher_v2,
    to_natural,
)
from teachermodel.study import arrays as studydata
from teachermodel.study import extract

CONFIG = priors.load()


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return studydata.from_study(fitdata.study(tmp_path_factory.mktemp("m") / "study"))


@pytest.fixture(scope="module")
def data_no_reports(tmp_path_factory):
    return studydata.from_study(
        fitdata.study(tmp_path_factory.mktemp("m") / "study", reports=False)
    )


def _model(prior="population", likelihood="latest", config=CONFIG):
    return partial(teacher_v2, config=config, prior=prior, likelihood=likelihood)


@pytest.fixture(scope="module")
def prior_draws(data):
    """4000 prior draws per prior mode, computed once (compiling Predictive dominates)."""
    cache = {}

    def get(prior):
        if prior not in cache:
            cache[prior] = {
                k: np.asarray(v)
                for k, v in Predictive(_model(prior), num_samples=4000)(
                    jax.random.key(0), data.actions
                ).items()
            }
        return cache[prior]

    return get


@pytest.mark.parametrize("prior", PRIOR_MODES)
def test_prior_predictive_runs_and_respects_ranges(data, prior_draws, prior):
    draws = prior_draws(prior)
    n_p = data.actions.n_participants
    assert draws["attributes"].shape == (4000, n_p, 5)
    assert draws["theta"].shape == (4000, n_p, 5)
    assert draws["corr"].shape == (4000, 5, 5)
    assert draws["kappa"].shape == (4000, n_p)
    assert "feedback" not in draws  # no observations: prior only
    a = np.asarray(draws["attributes"])
    probs = a[..., [0, 2, 3, 4]]
    assert np.all((probs > 0) & (probs <= 1)) and np.all(a[..., 1] > 0)
    np.testing.assert_allclose(a, to_natural(draws["theta"]))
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
    assert 0.05 < np.mean(freq > 0.99) < 0.4 and np.quantile(freq, 0.1) < 0.6
    shape = prior_draws("population")["delay_shape"][:, 0]
    assert np.quantile(shape, 0.05) < 0.25 and np.quantile(shape, 0.95) > 1.0
    assert np.quantile(delay, 0.05) < 0.3 and np.quantile(delay, 0.95) > 1.5
    assert np.quantile(strict, 0.05) < 0.2 and np.quantile(strict, 0.95) > 0.85
    assert 0.45 < np.median(bias) < 0.6
    assert np.quantile(bias, 0.05) < 0.35 and np.quantile(bias, 0.95) > 0.7
    assert np.quantile(acc, 0.1) < 0.7 and np.quantile(acc, 0.9) > 0.95


def test_coordinates_are_the_per_sign_rates():
    """θ's frequency and bias slots are η = ½(logit ρ₊ + logit ρ₋) and Δ = logit ρ₊ − logit ρ₋;
    F = max ρ and B = ½ + ½(ρ₊ − ρ₋)/F, and `link_attributes` is the link of those."""
    rng = np.random.default_rng(0)
    theta = rng.normal(0, 3, (200, 5))
    a = np.asarray(to_natural(jnp.asarray(theta)))
    rho_p = expit(theta[:, 0] + theta[:, 3] / 2)
    rho_m = expit(theta[:, 0] - theta[:, 3] / 2)
    np.testing.assert_allclose(a[:, 0], np.maximum(rho_p, rho_m))
    np.testing.assert_allclose(a[:, 3], 0.5 + 0.5 * (rho_p - rho_m) / np.maximum(rho_p, rho_m))
    np.testing.assert_allclose(a[:, 1], np.exp(theta[:, 1]))
    np.testing.assert_allclose(a[:, [2, 4]], expit(theta[:, [2, 4]]))
    k_p, k_m = np.minimum(1, 2 * a[:, 3]), np.minimum(1, 2 * (1 - a[:, 3]))
    np.testing.assert_allclose(a[:, 0] * k_p, rho_p, rtol=1e-10)  # the §4b teacher
    np.testing.assert_allclose(a[:, 0] * k_m, rho_m, rtol=1e-10)
    link = np.asarray(link_attributes(jnp.asarray(theta)))
    np.testing.assert_allclose(
        link[:, [0, 2, 3, 4]], logit(a[:, [0, 2, 3, 4]]), rtol=1e-6, atol=1e-8
    )
    np.testing.assert_allclose(link[:, 1], theta[:, 1])
    # a report (F, B) maps back to the θ that gives it
    back = np.asarray(report_centre(jnp.asarray(np.clip(a, 0.02, 0.98)), CONFIG))
    inside = np.all((a > 0.02) & (a < 0.98), 1)
    np.testing.assert_allclose(
        back[inside][:, [0, 3]], theta[inside][:, [0, 3]], rtol=1e-8, atol=1e-8
    )


@pytest.mark.parametrize("likelihood", LIKELIHOODS)
def test_log_likelihood_per_participant_matches_feedback_module(data, likelihood):
    """The factor is the feedback module's own log-likelihood at the derived attributes
    (F, D, S, B, A): the smooth coordinates are the same §4b teacher."""
    model = _model(likelihood=likelihood)
    obs = data.observations(likelihood, CONFIG.attribution.max_delay)
    draws = Predictive(model, num_samples=3)(jax.random.key(2), data.actions, obs)
    ll = log_likelihood(model, draws, data.actions, obs)
    assert set(ll) == {"feedback"}
    assert ll["feedback"].shape == (3, data.actions.n_participants)
    d, presses = data.actions, data.presses
    sp = np.asarray(d.session_participant)
    for i in range(3):
        a = np.asarray(draws["attributes"][i])
        attrs = feedback.Attributes(*(a[sp, k] for k in range(5)))
        args = (
            attrs,
            draws["kappa"][i, sp],
            draws["delay_shape"][i, sp],
            d.rank,
            d.t_start,
            presses.time,
            presses.value,
            d.n_actions,
        )
        kw = dict(
            action_mask=d.action_mask, press_mask=presses.mask, stray_rate=draws["stray_rate"][i]
        )
        if likelihood == "latest":
            per_session = feedback.log_density_latest(*args, **kw)
        else:
            per_session = feedback.log_density_attribution(
                *args, max_delay=CONFIG.attribution.max_delay, **kw
            )
        expected = np.bincount(sp, weights=np.asarray(per_session))
        np.testing.assert_allclose(ll["feedback"][i], expected, rtol=1e-8)


@pytest.mark.parametrize("likelihood", LIKELIHOODS)
def test_session_log_likelihood_sums_to_the_participants(data, likelihood):
    draws = Predictive(_model(), num_samples=2)(jax.random.key(4), data.actions)
    max_delay = CONFIG.attribution.max_delay
    obs = (
        data.session_statistics()
        if likelihood == "latest"
        else data.observations(likelihood, max_delay)
    )
    for i in range(2):
        args = (
            draws["theta"][i],
            draws["kappa"][i],
            draws["delay_shape"][i],
            draws["stray_rate"][i],
        )
        kw = dict(likelihood=likelihood, config=CONFIG)
        per_session = np.asarray(
            feedback_log_likelihood(data.actions, obs, *args, **kw, per_session=True)
        )
        per_person = np.asarray(
            feedback_log_likelihood(
                data.actions, data.observations(likelihood, max_delay), *args, **kw
            )
        )
        assert per_session.shape == (len(data.actions.sessions),)
        np.testing.assert_allclose(
            np.bincount(np.asarray(data.actions.session_participant), weights=per_session),
            per_person,
            rtol=1e-9,
        )


def test_self_report_mode_centres_reported_attributes(data, prior_draws):
    theta = prior_draws("self-report")["theta"]
    observed = np.array(data.actions.report_observed)
    both = observed[:, 0] & observed[:, 3]  # η and Δ need the frequency and the bias report
    observed[:, 0] = observed[:, 3] = both
    centre = np.asarray(report_centre(data.actions.report_value, CONFIG))
    width = np.array(CONFIG.attributes.column("report_width"))
    for p, k in zip(*np.nonzero(observed), strict=True):
        assert abs(theta[:, p, k].mean() - centre[p, k]) < 0.1
        assert abs(theta[:, p, k].std() / width[k] - 1.0) < 0.1
    # the missing report (last participant's bias) falls back to the population prior
    p, k = np.argwhere(~observed)[0]
    assert abs(theta[:, p, k].mean() - CONFIG.attributes.column("mu_loc")[k]) < 0.15
    assert theta[:, p, k].std() > CONFIG.attributes.column("mu_scale")[k]


def test_retired_teacher_v1_spec_is_rejected_with_a_reason(tmp_path):
    spec = tmp_path / "old.toml"
    spec.write_text('model = "teacher_v1"\nversion = 2\n')
    with pytest.raises(StudyError, match="replaced by teacher_v2"):
        priors.load(spec)


def test_report_link_clips_away_from_bounds():
    value = jnp.array([[1.0, 0.0, 0.0, 1.0, 0.5]])
    link = np.asarray(report_link(value, CONFIG))[0]
    eps, floor = CONFIG.self_report.clip, CONFIG.self_report.delay_floor
    np.testing.assert_allclose(
        link,
        [
            np.log((1 - eps) / eps),
            np.log(floor),
            np.log(eps / (1 - eps)),
            np.log((1 - eps) / eps),
            0.0,
        ],
    )


def test_calibrated_report_terms_are_censored_at_slider_bounds(data):
    from teachermodel.model.selfreport import log_likelihood as _report_log_likelihood

    d = data.actions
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
        Predictive(_model(prior), num_samples=1)(jax.random.key(0), data_no_reports.actions)


def test_studydata_arrays(data, tmp_path):
    d = data.actions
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
    got = studydata.section4a_statistics(
        data.actions, data.presses.time, data.presses.value, data.presses.mask
    )
    table = extract.extract(study).set_index("participant")
    for name, values in got.items():
        np.testing.assert_allclose(
            np.asarray(values), table[name].to_numpy(), rtol=1e-12, err_msg=name
        )


def test_off_grid_ranks_are_a_study_error(tmp_path):
    from teachermodel.study import logs

    actions, presses, _ = fitdata.tables(n_participants=1, reports=False)
    actions.loc[3, "rank"] = 0.3
    logs.write(tmp_path / "s", actions, presses, config=logs.StudyConfig(n_actions=5))
    with pytest.raises(StudyError, match="grid"):
        studydata.from_study(logs.load(tmp_path / "s"))


def test_centred_hierarchy_samples_the_same_prior(data, prior_draws):
    centred = CONFIG.model_copy(update={"hierarchy": priors.Hierarchy(centred=ATTRIBUTES)})
    draws = Predictive(partial(teacher_v2, config=centred), num_samples=4000)(
        jax.random.key(1), data.actions
    )
    assert "z" not in draws and draws["theta"].shape == (4000, data.actions.n_participants, 5)
    for name in ("theta", "kappa", "delay_shape"):
        a = np.asarray(draws[name])[:, 0].reshape(4000, -1)
        b = prior_draws("population")[name][:, 0].reshape(4000, -1)
        for k in range(a.shape[1]):  # same marginal prior as the non-centred form
            assert stats.ks_2samp(a[:, k], b[:, k]).pvalue > 1e-3, (name, k)
    # the self-report mode samples θ non-centred whatever the spec says (`for_prior`)
    plain = CONFIG.model_copy(update={"hierarchy": priors.Hierarchy()})
    got, expected = (
        Predictive(partial(teacher_v2, config=c, prior="self-report"), num_samples=2)(
            jax.random.key(0), data.actions
        )
        for c in (centred, plain)
    )
    assert "z" in got and "theta_centred" not in got
    np.testing.assert_array_equal(got["theta"], expected["theta"])
    assert for_prior(centred, "self-report").hierarchy.centred == ()
    assert for_prior(centred, "calibrated") is centred


@pytest.mark.parametrize("centred", [("delay",), ("frequency", "accuracy")])
def test_partly_centred_hierarchy_samples_the_population_normal(data, centred):
    """Given the population draws, θ_p has the population normal whichever attributes are
    sampled centred (given the rest) and which non-centred."""
    spec = CONFIG.model_copy(update={"hierarchy": priors.Hierarchy(centred=centred)})
    model = partial(teacher_v2, config=spec)
    hyper = Predictive(model, num_samples=1)(jax.random.key(8), data.actions)
    n = 20000
    fixed = {k: np.repeat(np.asarray(hyper[k]), n, 0) for k in ("mu", "tau", "L")}
    draws = Predictive(model, posterior_samples=fixed)(jax.random.key(9), data.actions)
    assert "z" not in draws and draws["theta_centred"].shape == (
        n,
        data.actions.n_participants,
        len(centred),
    )
    scale = np.asarray(hyper["tau"][0])[:, None] * np.asarray(hyper["L"][0])
    cov = scale @ scale.T
    theta = np.asarray(draws["theta"])[:, 0]
    white = np.linalg.solve(np.linalg.cholesky(cov), (theta - hyper["mu"][0]).T).T
    np.testing.assert_allclose(white.mean(0), 0.0, atol=0.03)
    np.testing.assert_allclose(np.cov(white.T), np.eye(5), atol=0.04)
    np.testing.assert_allclose(
        np.asarray(draws["theta_centred"])[:, 0], theta[:, [ATTRIBUTES.index(a) for a in centred]]
    )  # sampled as θ itself
    with pytest.raises(ValueError, match="twice"):
        priors.Hierarchy(centred=("bias", "bias"))


def test_delay_shape_parameterizations_sample_the_same_prior(data, prior_draws):
    spec = CONFIG.model_copy(
        update={
            "delay_shape": CONFIG.delay_shape.model_copy(update={"parameterization": "centred"})
        }
    )
    draws = Predictive(partial(teacher_v2, config=spec), num_samples=4000)(
        jax.random.key(6), data.actions
    )
    assert "delay_shape_eta" in draws and "delay_shape_z" not in draws
    assert "delay_shape_z" in prior_draws("population")  # the default: non-centred
    a, b = np.asarray(draws["delay_shape"])[:, 0], prior_draws("population")["delay_shape"][:, 0]
    assert stats.ks_2samp(a, b).pvalue > 1e-3
