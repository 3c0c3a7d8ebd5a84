"""fit_study: DataTree layout, reproducibility, prior modes, the ``teachermodel fit`` command.

The layout and reproducibility tests read the shared tiny fit (`tests/fitted.py`) and fit
again with its settings, so NUTS compiles its program once per test session (JAX's
persistent cache serves the later fits); only the progress bar's program and the CLI's
(``calibrated`` prior, ``latest`` likelihood) compile anew here.
"""

from __future__ import annotations

import json
from functools import partial

import fitdata
import fitted
import numpy as np
import pytest
import xarray as xr

from teachermodel.errors import StudyError
from teachermodel.model import config, fit_study, make_config, posterior
from teachermodel.model.teacher_v2 import to_natural


@pytest.fixture(scope="module")
def shared(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


@pytest.fixture(scope="module")
def study(shared):
    return shared.study


@pytest.fixture(scope="module")
def tree(shared):
    """The shared tiny fit (``calibrated`` prior, 2 chains × 50 draws), as its file holds it."""
    return shared.tree


@pytest.fixture(scope="module")
def again(study):
    """The shared fit's study, settings and seed fitted again in this process, not saved."""
    return fit_study(study, make_config(**fitted.SETTINGS), seed=fitted.SEED, progress_bar=False)


def test_tree_layout(tree, study):
    assert set(posterior.GROUPS) <= set(tree.children)
    post = tree["posterior"]
    assert list(post.coords["participant"].values) == list(study.participants)
    assert list(post.coords["attribute"].values) == [
        "frequency",
        "delay",
        "strictness",
        "bias",
        "accuracy",
    ]
    assert post["attributes"].dims == ("chain", "draw", "participant", "attribute")
    assert post["mu"].dims == ("chain", "draw", "attribute")
    assert post["corr"].dims == ("chain", "draw", "attribute", "attribute2")
    assert post["kappa"].dims == ("chain", "draw", "participant")
    assert post.sizes["chain"] == 2 and post.sizes["draw"] == 50
    assert list(tree["log_likelihood"].data_vars) == ["feedback", "feedback_session"]
    assert tree["log_likelihood"]["feedback"].dims == ("chain", "draw", "participant")
    assert tree["log_likelihood"]["feedback_session"].dims == ("chain", "draw", "session")
    assert {"diverging", "lp", "step_size", "n_steps", "energy"} <= set(
        tree["sample_stats"].data_vars
    )
    assert set(tree["prior"].data_vars) >= {"mu", "tau", "L", "attributes", "kappa"}
    for group in ("posterior_predictive", "prior_predictive"):
        ds = tree[group]
        assert set(ds.data_vars) == {"frequency", "delay", "strictness", "bias", "accuracy"}
        assert ds["frequency"].dims == ("chain", "draw", "participant")
    assert tree["posterior_predictive"].sizes["draw"] == 2  # 4 draws over 2 chains
    np.testing.assert_array_equal(tree["posterior_predictive"]["draw"], [0, 49])  # spaced
    assert tree["prior"].sizes["draw"] == tree["prior_predictive"].sizes["draw"] == 100
    obs = tree["observed_data"]
    assert obs["frequency"].dims == ("participant",)
    assert obs["latest_counts"].dims == ("participant", "rank_level", "outcome")
    assert "self_report" in obs
    for name in ("report_alpha", "report_beta", "report_omega"):  # the calibrated prior's
        assert post[name].dims == ("chain", "draw", "attribute")
    assert tree["constant_data"]["rank"].dims == ("session", "action")


def test_root_attributes(tree, study):
    attrs = tree.attrs
    assert set(posterior.ROOT_ATTRS) <= set(attrs)
    assert attrs["model_name"] == "teacher_v2" and attrs["model_version"] == 1
    # the default likelihood: attribution (presses can answer several actions), sampled
    # with the assignment as a latent variable
    assert attrs["prior_mode"] == "calibrated" and attrs["likelihood"] == "attribution"
    assert attrs["sampler"] == "assignment-gibbs" and attrs["attribution_band"] > 1
    assert 0 < tree["posterior"].attrs["sampling_time"]
    assert "shift_accepted" in tree["sample_stats"]
    assert attrs["data_sha256"] == study.sha256 and attrs["seed"] == fitted.SEED
    config = json.loads(attrs["config"])
    assert config["chains"] == 2 and config["model"]["model"] == "teacher_v2"
    assert attrs["created_at"].endswith("+00:00")


def test_draws_are_finite_and_in_range(tree):
    a = tree["posterior"]["attributes"].values
    assert np.all(np.isfinite(a)) and np.all(a > 0)
    assert np.all(a[..., [2, 3, 4]] < 1)
    post = tree["posterior"]
    assert np.all(a[..., 0] <= 1)
    np.testing.assert_allclose(a, to_natural(post["theta"].values))
    assert post["delay_shape"].dims == ("chain", "draw", "participant")
    ll = tree["log_likelihood"]
    assert np.all(np.isfinite(ll["feedback"].values))
    sp = tree["constant_data"]["session_participant"].values
    per_person = np.stack(
        [ll["feedback_session"].values[..., sp == p].sum(-1) for p in post["participant"].values],
        -1,
    )
    np.testing.assert_allclose(per_person, ll["feedback"].values, rtol=1e-9)


def test_progress_bar_reports_every_iteration(study, again, capsys):
    """One bar (plain lines off a terminal) over all chains; the draws do not change."""
    shown = fit_study(study, make_config(**fitted.SETTINGS), seed=fitted.SEED, progress_bar=True)
    err = capsys.readouterr().err
    assert "NUTS 2 chains" in err and "200/200" in err and "div" in err
    np.testing.assert_array_equal(
        shown["posterior"]["theta"].values, again["posterior"]["theta"].values
    )


def test_same_seed_same_draws(tree, again):
    """The fit made in this process equals the shared file (made by whichever process got
    there first), group by group."""
    for group in posterior.GROUPS:
        xr.testing.assert_equal(tree[group].to_dataset(), again[group].to_dataset())
    # the chains start apart and stay distinct draws
    mu = tree["posterior"]["mu"].values
    assert not np.allclose(mu[0], mu[1])


def test_save_load_round_trip(again, tmp_path):
    path = posterior.save(again, tmp_path / "fit.nc")
    with xr.open_datatree(path, engine="h5netcdf") as raw:
        assert set(posterior.GROUPS) <= set(raw.children)
    back = posterior.load(path)
    for group in posterior.GROUPS:
        xr.testing.assert_allclose(back[group].to_dataset(), again[group].to_dataset())
    assert back.attrs["data_sha256"] == again.attrs["data_sha256"]
    assert list(back["posterior"].coords["participant"].values) == list(
        again["posterior"].coords["participant"].values
    )


@pytest.mark.parametrize("prior", ["self-report", "calibrated"])
def test_report_modes_without_reports_are_study_errors(tmp_path, prior):
    bare = fitdata.study(tmp_path / "bare", n_participants=2, reports=False)
    with pytest.raises(StudyError, match="needs self-reports"):
        fit_study(
            bare, make_config(**{**fitted.SETTINGS, "prior": prior}), seed=0, progress_bar=False
        )


def test_make_config_rejects_bad_settings(tmp_path):
    with pytest.raises(StudyError, match="chains"):
        make_config(chains=0)
    with pytest.raises(StudyError, match="prior"):
        make_config(prior="nonsense")
    bad = tmp_path / "bad.toml"
    bad.write_text(fitdata_default().replace("lkj_concentration", "lkj_concentraton"))
    with pytest.raises(StudyError, match="lkj_concentraton"):
        make_config(bad)


def fitdata_default() -> str:
    from teachermodel.model import spec

    return spec.default_path().read_text()


def test_cli_fit_calibrated_latest_writes_a_posterior_file(cli, study, tmp_path, monkeypatch):
    # the shared fit's predictive and prior draw counts (the CLI has no option for them): on
    # the same study its compiled prior sampler and simulator serve this fit too
    monkeypatch.setattr(
        config,
        "make_config",
        partial(
            make_config,
            predictive_draws=fitted.SETTINGS["predictive_draws"],
            prior_draws=fitted.SETTINGS["prior_draws"],
        ),
    )
    out = tmp_path / "fit.nc"
    code, stdout, stderr = cli(
        "fit",
        study.path,
        "--out",
        out,
        "--chains",
        2,
        "--warmup",
        30,
        "--draws",
        20,
        "--seed",
        1,
        "--prior",
        "calibrated",
        "--likelihood",
        "latest",
    )
    assert code == 0, stderr
    assert stdout.strip().endswith(str(out))
    assert [p.name for p in tmp_path.iterdir()] == ["fit.nc"]  # no temporary file left
    tree = posterior.load(out)
    assert tree.attrs["prior_mode"] == "calibrated" and tree.attrs["seed"] == 1
    assert tree.attrs["likelihood"] == "latest" and tree.attrs["sampler"] == "nuts"
    for name in ("report_alpha", "report_beta", "report_omega"):
        assert tree["posterior"][name].dims == ("chain", "draw", "attribute")
    assert list(tree["log_likelihood"].data_vars) == ["feedback", "feedback_session"]
    assert tree["posterior"].sizes["draw"] == 20


@pytest.mark.parametrize(
    "args, message",
    [
        (["--prior", "sideways"], "prior"),
        (["--likelihood", "nearest"], "likelihood"),
        (["--chains", "0"], "chains"),
        (["--model", "missing.toml"], "missing.toml"),
    ],
)
def test_cli_fit_bad_input_exits_2_without_a_file(cli, study, tmp_path, args, message):
    out = tmp_path / "fit.nc"
    code, _, stderr = cli("fit", study.path, "--out", out, *args)
    assert code == 2
    assert stderr.startswith("error: ") and message in stderr
    assert list(tmp_path.iterdir()) == []


def test_cli_fit_missing_study_or_reports(cli, tmp_path):
    out = tmp_path / "out" / "fit.nc"
    out.parent.mkdir()
    code, _, stderr = cli("fit", tmp_path / "nope", "--out", out)
    assert code == 2 and "no such study directory" in stderr
    bare = fitdata.study(tmp_path / "bare", n_participants=2, reports=False)
    code, _, stderr = cli("fit", bare.path, "--out", out, "--prior", "calibrated")
    assert code == 2 and "needs self-reports" in stderr
    assert list(out.parent.iterdir()) == []


@pytest.mark.slow
def test_dispersed_chains_agree_on_a_simulated_study(tmp_path):
    """Four chains from dispersed starts find one mode (DESIGN §5): R-hat, few divergences."""
    import arviz_stats

    study = fitdata.study(tmp_path / "s", n_participants=5, n_sessions=4, n_steps=25, seed=11)
    tree = fit_study(
        study,
        make_config(chains=4, warmup=300, draws=200, predictive_draws=8, prior_draws=8),
        seed=0,
        progress_bar=False,
    )
    rhat = arviz_stats.rhat(tree, var_names=["mu", "tau", "attributes", "kappa"])
    worst = max(float(rhat[v].max()) for v in rhat.data_vars)
    assert worst < 1.05, worst
    assert tree.attrs["divergences"] <= 4
