"""`teachermodel.analysis.summary.participants` and ``teachermodel summary`` on a tiny real fit."""

from __future__ import annotations

import fitted
import numpy as np
import pandas as pd
import pytest
import xarray as xr

from teachermodel.analysis import summary
from teachermodel.attributes import ATTRIBUTES
from teachermodel.model.teacher_v2 import to_natural

slow = pytest.mark.slow
COLUMNS = [
    "participant",
    "frequency",
    "delay",
    "strictness",
    "bias",
    "accuracy",
    "frequency_lo",
    "frequency_hi",
    "delay_lo",
    "delay_hi",
    "strictness_lo",
    "strictness_hi",
    "bias_lo",
    "bias_hi",
    "accuracy_lo",
    "accuracy_hi",
    "answers_all",
]


@pytest.fixture(scope="module")
def fit(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


@pytest.fixture(scope="module")
def table(fit):
    return summary.participants(fit.tree)


def _draws(fit, name="attributes"):
    da = fit.tree["posterior"][name].transpose("chain", "draw", ...)
    return da.values.reshape(-1, *da.shape[2:])


@slow
def test_written_file_reloads_with_xarray(fit):
    with xr.open_datatree(fit.path, engine="h5netcdf") as tree:
        assert {"posterior", "prior", "log_likelihood"} <= set(tree.children)
        assert list(tree["posterior"]["attribute"].values) == list(ATTRIBUTES)


@slow
def test_columns_and_rows(fit, table):
    assert list(table.columns) == COLUMNS == summary.columns()
    ids = list(fit.study.participants)
    assert list(table["participant"]) == [*ids, "population", "new_participant"]
    assert table.drop(columns="participant").notna().all().all()


@slow
def test_means_and_90_percent_interval(fit, table):
    draws = _draws(fit)  # [draws, participant, attribute]
    rows = table.iloc[: draws.shape[1]]
    for k, a in enumerate(ATTRIBUTES):
        np.testing.assert_allclose(rows[a], draws[:, :, k].mean(0))
        np.testing.assert_allclose(rows[f"{a}_lo"], np.quantile(draws[:, :, k], 0.05, 0))
        np.testing.assert_allclose(rows[f"{a}_hi"], np.quantile(draws[:, :, k], 0.95, 0))
        inside = (draws[:, :, k] >= rows[f"{a}_lo"].to_numpy()) & (
            draws[:, :, k] <= rows[f"{a}_hi"].to_numpy()
        )
        if a == "frequency":  # F rounds to 1.0 at large η: ties at the upper bound
            assert np.all(inside.mean(0) >= 0.88)
        else:
            assert np.all(np.abs(inside.mean(0) - 0.9) <= 0.02)  # 90%, not ArviZ's 89%


@slow
def test_population_row_is_the_typical_person_at_mu(fit, table):
    mu = _draws(fit, "mu")
    natural = np.asarray(to_natural(mu))
    row = table.set_index("participant").loc["population"]
    np.testing.assert_allclose(row[list(ATTRIBUTES)].to_numpy(float), natural.mean(0))
    np.testing.assert_allclose(
        row[[f"{a}_lo" for a in ATTRIBUTES]].to_numpy(float), np.quantile(natural, 0.05, 0)
    )


@slow
def test_answers_all_is_the_share_of_draws_above_099(fit, table):
    f = fit.tree["posterior"]["attributes"].sel(attribute="frequency").values
    share = (f > 0.99).mean((0, 1))
    rows = table.set_index("participant")
    ids = list(fit.tree["posterior"]["participant"].values)
    np.testing.assert_allclose(rows.loc[ids, "answers_all"].to_numpy(float), share)
    assert rows["answers_all"].between(0, 1).all()


@slow
def test_new_participant_row_is_seeded_and_in_range(fit, table):
    again = summary.participants(fit.tree, seed=0)
    pd.testing.assert_frame_equal(table, again)
    other = summary.participants(fit.tree, seed=1).set_index("participant")
    new = table.set_index("participant").loc["new_participant"]
    assert not np.allclose(
        new[list(ATTRIBUTES)].to_numpy(float),
        other.loc["new_participant", list(ATTRIBUTES)].to_numpy(float),
    )
    for a in ATTRIBUTES:
        assert new[f"{a}_lo"] <= new[a] <= new[f"{a}_hi"]
        upper = np.inf if a == "delay" else 1.0
        assert 0.0 <= new[f"{a}_lo"] and new[f"{a}_hi"] <= upper


@slow
def test_new_participant_draws_follow_the_hierarchy(fit):
    out = summary.new_participant(fit.tree, 3)
    n = fit.tree["posterior"].sizes["chain"] * fit.tree["posterior"].sizes["draw"]
    assert out["attributes"].shape == (n, 5) and out["kappa"].shape == (n,)
    kappa_max = summary.model_config(fit.tree).kappa.max
    assert np.all((out["kappa"] > 0) & (out["kappa"] <= kappa_max))
    # the spread of new people is wider than the uncertainty of the population median
    mu = _draws(fit, "mu")
    assert np.all(np.std(np.log(out["attributes"][:, [1]]), 0) > np.std(mu[:, [1]], 0))


@slow
def test_summary_of_a_plain_xarray_reload(fit):
    with xr.open_datatree(fit.path, engine="h5netcdf") as opened:
        reloaded = opened.load()
    pd.testing.assert_frame_equal(summary.participants(reloaded), summary.participants(fit.tree))


@slow
def test_cli_summary_prints_and_writes(fit, tmp_path, cli):
    code, out, err = cli("summary", fit.path)
    assert code == 0, err
    assert "90% interval" in out and "new_participant" in out
    target = tmp_path / "summary.csv"
    code, out, err = cli("summary", fit.path, "--out", target)
    assert code == 0, err
    assert out.strip() == str(target)
    written = pd.read_csv(target)
    assert list(written.columns) == COLUMNS
    np.testing.assert_allclose(written["bias_hi"], summary.participants(fit.tree)["bias_hi"])


def test_cli_bad_input_exits_2(tmp_path, cli):
    code, _, err = cli("summary", tmp_path / "missing.nc")
    assert code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1
    bad = tmp_path / "bad.nc"
    bad.write_text("not netcdf")
    code, _, err = cli("summary", bad, "--out", tmp_path / "no" / "dir.csv")
    assert code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1
