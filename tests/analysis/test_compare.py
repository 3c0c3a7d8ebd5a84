"""`teachermodel.analysis.compare` and ``teachermodel compare`` on a tiny real fit."""

from __future__ import annotations

import fitdata
import fitted
import numpy as np
import pandas as pd
import pytest
from scipy.stats import spearmanr

from teachermodel.analysis import compare
from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError
from teachermodel.model import posterior
from teachermodel.study.extract import extract

slow = pytest.mark.slow


@pytest.fixture(scope="module")
def fit(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


def _with_attrs(tree, **attrs):
    out = fitted.replace_groups(tree)
    out.attrs.update(attrs)
    return out


@slow
def test_elpd_of_two_fits(fit):
    table, notes = compare.elpd({"a": fit.tree, "b": posterior.load(fit.path)})
    assert list(table.columns) == compare.ELPD_COLUMNS
    assert sorted(table["fit"]) == ["a", "b"]
    assert np.isfinite(table["elpd"]).all()
    assert table["elpd"].iloc[0] == pytest.approx(table["elpd"].iloc[1])
    assert table["weight"].sum() == pytest.approx(1.0)
    assert all(isinstance(n, str) for n in notes)


@slow
def test_elpd_of_one_fit_matches_arviz(fit):
    import warnings

    import arviz_stats as azs

    for unit, var in (("session", "feedback_session"), ("participant", "feedback")):
        table, _ = compare.elpd({"only": fit.tree}, unit=unit)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # high Pareto k of a 100-draw fit
            loo = azs.loo(fit.tree, var_name=var, pointwise=True)
        assert table.loc[0, "elpd"] == pytest.approx(loo.elpd)
        assert table.loc[0, "weight"] == 1.0
        k = np.asarray(loo.pareto_k)
        assert (
            table.loc[0, "n_units"]
            == k.size
            == fit.tree["log_likelihood"].sizes["session" if unit == "session" else "participant"]
        )
        assert table.loc[0, "n_k_high"] == int(np.sum(k > compare.K_HIGH))
        assert table.loc[0, "pareto_k_max"] == pytest.approx(k.max())


@slow
def test_high_pareto_k_is_a_plain_warning(fit):
    """Every participant's k̂ set above 0.7: the note names the fit and the fix."""
    ll = fit.tree["log_likelihood"].to_dataset()
    ll["feedback"] = ll["feedback"] * 50.0  # heavy-tailed importance weights
    tree = fitted.replace_groups(fit.tree, log_likelihood=ll)
    table, notes = compare.elpd({"wild": tree}, unit="participant")
    assert table.loc[0, "n_k_high"] > 0
    assert any(
        n.startswith("wild: ") and "unreliable" in n and "--unit session" in n for n in notes
    )
    with pytest.raises(StudyError, match="unit"):
        compare.elpd({"wild": tree}, unit="trial")


@slow
def test_elpd_refuses_fits_of_other_data(fit):
    other = _with_attrs(fit.tree, data_sha256="0" * 64)
    with pytest.raises(StudyError, match="different data"):
        compare.elpd({"a": fit.tree, "b": other})


@slow
def test_shift_against_direct_computation(fit):
    table = compare.shift(fit.tree)
    assert list(table.columns) == compare.SHIFT_COLUMNS
    ids = list(fit.study.participants)
    assert len(table) == len(ids) * len(ATTRIBUTES)
    row = table[(table.participant == ids[2]) & (table.attribute == "strictness")].iloc[0]
    post = fit.tree["posterior"]["attributes"].sel(participant=ids[2], attribute="strictness")
    prior = fit.tree["prior"]["attributes"].sel(participant=ids[2], attribute="strictness")
    assert row["shift"] == pytest.approx(float(post.mean() - prior.mean()))
    assert row["sd_ratio"] == pytest.approx(float(post.std() / prior.std()))
    link = compare.shift(fit.tree, scale="link")
    assert (link["prior_sd"] > 0).all()
    with pytest.raises(ValueError, match="scale"):
        compare.shift(fit.tree, scale="logit")


@slow
def test_spearman_table_matches_scipy(fit):
    table = compare.spearman(fit.tree, fit.study)
    assert list(table.columns) == compare.SPEARMAN_COLUMNS
    assert list(table["attribute"]) == list(ATTRIBUTES)
    ids = list(fit.study.participants)
    reports = fit.study.self_reports.set_index("participant").loc[ids]
    fitted_mean = fit.tree["posterior"]["attributes"].mean(("chain", "draw"))
    extracted = extract(fit.study).set_index("participant").loc[ids]
    for row in table.itertuples(index=False):
        a = row.attribute
        x = reports[a].to_numpy(float)
        y = fitted_mean.sel(attribute=a, participant=ids).values
        z = extracted[a].to_numpy(float)
        keep = np.isfinite(x) & np.isfinite(z)
        assert row.n_fitted == np.isfinite(x).sum() and row.n_extracted == keep.sum()
        if np.ptp(x[np.isfinite(x)]) == 0:  # fitdata's accuracy reports are all 1.0
            assert np.isnan(row.rho_fitted) and np.isnan(row.p_fitted)
            continue
        expected = spearmanr(x[np.isfinite(x)], y[np.isfinite(x)])
        assert row.rho_fitted == pytest.approx(expected.statistic)
        assert row.p_fitted == pytest.approx(expected.pvalue)
        if keep.sum() >= 3 and np.ptp(z[keep]) > 0:
            expected = spearmanr(x[keep], z[keep])
            assert row.rho_extracted == pytest.approx(expected.statistic)
            assert row.p_extracted == pytest.approx(expected.pvalue)


@slow
def test_spearman_needs_the_fitted_study(fit, tmp_path):
    other = fitdata.study(tmp_path / "other", seed=9)
    with pytest.raises(StudyError, match="sha256"):
        compare.spearman(fit.tree, other)


@slow
def test_self_knowledge_of_a_calibrated_fit(fit):
    table = compare.self_knowledge(fit.tree)
    assert list(table.columns) == compare.SELF_KNOWLEDGE_COLUMNS
    assert list(table["attribute"]) == list(ATTRIBUTES)
    beta = fit.tree["posterior"]["report_beta"]
    np.testing.assert_allclose(table["beta_mean"], beta.mean(("chain", "draw")).values)
    np.testing.assert_allclose(table["beta_lo"], beta.quantile(0.05, ("chain", "draw")).values)
    assert (table["omega_lo"] > 0).all() and (table["beta_lo"] <= table["beta_hi"]).all()
    with pytest.raises(StudyError, match="calibrated"):
        compare.self_knowledge(_with_attrs(fit.tree, prior_mode="population"))


@slow
def test_fits_collects_every_table(fit):
    result = compare.fits({"cal": fit.tree}, fit.study)
    assert set(result.shift["fit"]) == {"cal"}
    assert result.spearman is not None and len(result.spearman) == 5
    assert result.self_knowledge is not None
    assert compare.fits({"cal": fit.tree}).spearman is None


@slow
def test_cli_compare(fit, tmp_path, cli):
    study_dir = fit.study.path
    code, out, err = cli("compare", fit.path, fit.path, "--study", study_dir)
    assert code == 0, err
    assert "PSIS-LOO" in out and "Spearman" in out and "self-knowledge" in out
    code, out, err = cli("compare", fit.path, "--study", study_dir, "--out-dir", tmp_path)
    assert code == 0, err
    written = sorted(p.name for p in tmp_path.glob("*.csv"))
    assert written == ["elpd.csv", "self_knowledge.csv", "shift.csv", "spearman.csv"]
    spear = pd.read_csv(tmp_path / "spearman.csv")
    assert list(spear.columns) == ["fit", *compare.SPEARMAN_COLUMNS]


@slow
def test_cli_compare_wrong_study_exits_2(fit, tmp_path, cli):
    fitdata.study(tmp_path / "other", seed=9)
    code, _, err = cli("compare", fit.path, "--study", tmp_path / "other")
    assert code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1


def test_cli_compare_bad_input_exits_2(tmp_path, cli):
    code, _, err = cli("compare", tmp_path / "missing.nc")
    assert code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1
    code, _, err = cli("compare")
    assert code == 2 and err.startswith("error: ")
