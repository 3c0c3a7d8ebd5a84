"""The assignment sampler (`teachermodel.model.kernel.AssignmentGibbs`) draws the same
posterior as NUTS on the exact `attribution` marginal, on a tiny study whose presses mostly
arrive after the next action has started."""

from __future__ import annotations

import arviz_stats as azs
import fitdata
import numpy as np
import pytest

from teachermodel.model import FitConfig, fit_study, make_config

SETTINGS = dict(
    likelihood="attribution",
    chains=2,
    warmup=150,
    draws=250,
    predictive_draws=4,
    prior_draws=8,
    max_tree_depth=6,
)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    return fitdata.study(
        tmp_path_factory.mktemp("long") / "study",
        n_participants=2,
        n_sessions=2,
        n_steps=12,
        seed=4,
        reports=False,
        delay_scale=2.5,
    )


@pytest.fixture(scope="module")
def fits(study):
    return {
        sampler: fit_study(
            study, make_config(sampler=sampler, **SETTINGS), seed=3, progress_bar=False
        )
        for sampler in ("gibbs", "nuts")
    }


def test_long_delays_need_the_exact_likelihood(fits):
    assert fits["gibbs"].attrs["attribution_band"] > 1
    assert fits["gibbs"].attrs["sampler"] == "assignment-gibbs"
    assert fits["nuts"].attrs["sampler"] == "nuts"


def test_same_posterior_as_nuts_on_the_marginal(fits):
    dims = ("chain", "draw")
    for name in ("attributes", "delay_shape", "kappa", "mu"):
        a, b = fits["gibbs"]["posterior"][name], fits["nuts"]["posterior"][name]
        sd = b.std(dims).values
        gap = np.abs((a.mean(dims) - b.mean(dims)).values)
        error = np.hypot(
            *(np.asarray(azs.mcse(x, sample_dims=dims, method="mean")) for x in (a, b))
        )
        assert np.all(gap < 0.5 * sd + 1e-12), (name, gap / sd)
        assert np.all(gap < 4.5 * error + 1e-12), (name, gap / error)
    # the pointwise log-likelihood is the exact marginal in both files
    ll = [fits[s]["log_likelihood"]["feedback"].mean().item() for s in ("gibbs", "nuts")]
    assert abs(ll[0] - ll[1]) < 0.05 * abs(ll[1])


def test_the_log_likelihood_read_off_the_sampler_is_the_exact_marginal(fits, study):
    """The assignment sampler stores each draw's per-session log-likelihood from its own
    recursion: the exact `attribution` marginal at that draw."""
    from teachermodel.model.teacher_v2 import feedback_log_likelihood
    from teachermodel.study import arrays

    tree = fits["gibbs"]
    config = FitConfig.model_validate_json(tree.attrs["config"])
    data = arrays.from_study(study)
    observed = data.observations("attribution", config.model.attribution.max_delay)
    post = tree["posterior"]
    for chain, draw in [(0, 0), (1, 7), (1, SETTINGS["draws"] - 1)]:
        values = [
            post[v].values[chain, draw] for v in ("theta", "kappa", "delay_shape", "stray_rate")
        ]
        expected = feedback_log_likelihood(
            data.actions,
            observed,
            *values,
            likelihood="attribution",
            config=config.model,
            per_session=True,
        )
        stored = tree["log_likelihood"]["feedback_session"].values[chain, draw]
        np.testing.assert_allclose(stored, np.asarray(expected), rtol=1e-9)
