"""`teachermodel.analysis.diagnostics.check` and ``teachermodel diagnose`` on a tiny real fit."""

from __future__ import annotations

import re

import fitted
import numpy as np
import pytest
import xarray as xr

from teachermodel.analysis import diagnostics
from teachermodel.model import posterior

slow = pytest.mark.slow


@pytest.fixture(scope="module")
def fit(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


def _iid(tree, chains=4, draws=1000, seed=0):
    """``tree`` with the posterior and sample stats replaced by well-mixed iid draws (enough
    of them that no element's R-hat exceeds 1.01 by chance)."""
    rng = np.random.default_rng(seed)
    post = tree["posterior"].to_dataset()
    shape = (chains, draws)
    fresh = {}
    for name, da in post.data_vars.items():
        extra = da.shape[2:]
        values = rng.normal(size=shape + extra)
        if name == "L":  # keep the constant elements of a Cholesky factor
            values = np.tril(values)
            values[..., 0, 0] = 1.0
        fresh[name] = (da.dims, values)
    coords = {k: v for k, v in post.coords.items() if k not in ("chain", "draw")}
    coords.update(chain=np.arange(chains), draw=np.arange(draws))
    stats = xr.Dataset(
        {
            "diverging": (("chain", "draw"), np.zeros(shape, bool)),
            "energy": (("chain", "draw"), rng.normal(size=shape)),
        },
        coords={"chain": np.arange(chains), "draw": np.arange(draws)},
    )
    return fitted.replace_groups(
        tree, posterior=xr.Dataset(fresh, coords=coords), sample_stats=stats
    )


@slow
def test_table_has_one_row_per_variable(fit):
    result = diagnostics.check(fit.tree)
    assert list(result.table.columns) == ["variable", "size", "rhat", "ess_bulk", "ess_tail", "ok"]
    # attributes are derived from theta (checked)
    derived = set(diagnostics.DERIVED)
    assert set(result.table["variable"]) == set(fit.tree["posterior"].data_vars) - derived
    assert derived <= set(fit.tree["posterior"].data_vars)
    assert result.n_chains == 2 and result.n_draws == 50
    assert result.ess_min == 200  # 100 per chain
    # the 11 constant elements of the 5×5 Cholesky factor are left out
    assert result.table.set_index("variable").loc["L", "size"] == 25 - 11


@slow
def test_elements_are_what_the_table_reduces(fit):
    per_element = diagnostics.elements(fit.tree)
    table = diagnostics.check(fit.tree).table.set_index("variable")
    assert list(per_element.columns) == ["variable", "element", "rhat", "ess_bulk", "ess_tail"]
    grouped = per_element.groupby("variable")
    assert (grouped.size() == table.loc[grouped.size().index, "size"]).all()
    np.testing.assert_allclose(grouped["rhat"].max(), table.loc[grouped.size().index, "rhat"])
    np.testing.assert_allclose(
        grouped["ess_tail"].min(), table.loc[grouped.size().index, "ess_tail"]
    )
    theta = per_element[per_element["variable"] == "theta"]
    participant = str(fit.tree["posterior"]["participant"].values[0])
    assert f"{participant}, delay" in set(theta["element"])
    assert set(per_element.loc[per_element["variable"] == "mu", "element"]) == {
        "frequency",
        "delay",
        "strictness",
        "bias",
        "accuracy",
    }
    assert set(per_element.loc[per_element["variable"] == "stray_rate", "element"]) == {""}


@slow
def test_iid_draws_pass(fit):
    result = diagnostics.check(_iid(fit.tree))
    assert result.passed, result.problems
    assert result.table["ok"].all()
    assert len(result.bfmi) == 4 and min(result.bfmi) > 0.3


@slow
def test_divergence_and_low_bfmi_fail(fit):
    tree = _iid(fit.tree)
    stats = tree["sample_stats"].to_dataset()
    stats["diverging"][0, 3] = True
    stats["energy"] = stats["energy"].cumsum("draw")  # a random walk: E-BFMI ≈ 0
    result = diagnostics.check(fitted.replace_groups(tree, sample_stats=stats))
    assert not result.passed
    assert result.divergences == 1
    assert any("divergent" in p for p in result.problems)
    assert any("E-BFMI" in p for p in result.problems)


@slow
def test_stuck_chain_fails(fit):
    tree = _iid(fit.tree, chains=2)
    post = tree["posterior"].to_dataset()
    post["mu"].loc[{"chain": 1, "attribute": "strictness"}] = 0.25  # never moves there
    result = diagnostics.check(fitted.replace_groups(tree, posterior=post))
    row = result.table.set_index("variable").loc["mu"]
    assert not row["ok"] and row["rhat"] > 1.01
    # the problem line names the stuck element
    (line,) = [p for p in result.problems if p.startswith("mu:")]
    assert line.startswith("mu: R-hat") and "[strictness]" in line


@slow
def test_short_fit_fails_diagnose_strict(fit, tmp_path, cli):
    short = fit.tree.isel(chain=[0], draw=slice(0, 10), missing_dims="ignore")
    path = posterior.save(short, tmp_path / "short.nc")
    code, out, err = cli("diagnose", path, "--strict")
    assert code == 1, err
    assert "NOT converged" in out and "R-hat <= 1.01" in out
    code, out, _ = cli("diagnose", path)  # without --strict: the report, status 0
    assert code == 0 and "NOT converged" in out


@slow
def test_converged_file_passes_diagnose_strict(fit, tmp_path, cli):
    path = posterior.save(_iid(fit.tree), tmp_path / "iid.nc")
    code, out, err = cli("diagnose", path, "--strict")
    assert code == 0, out + err
    assert "converged" in out and "NOT" not in out


def test_missing_file_exits_2(tmp_path, cli):
    code, out, err = cli("diagnose", tmp_path / "nope.nc")
    assert code == 2 and out == ""
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1
    assert "nope.nc" in err


@pytest.mark.parametrize("content", ["csv", "netcdf"])
def test_not_a_posterior_file_exits_2(tmp_path, cli, content):
    path = tmp_path / "bad.nc"
    if content == "csv":
        path.write_text("participant,frequency\np01,0.5\n")
    else:
        xr.Dataset({"x": ("a", [1.0, 2.0])}).to_netcdf(path, engine="h5netcdf")
    code, _, err = cli("diagnose", path, "--strict")
    assert code == 2
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1


def test_a_chain_in_a_minor_mode_is_named(fit):
    """A chain whose log density sits far below the others' is named, with the gap."""
    tree = _iid(fit.tree)
    stats = tree["sample_stats"].to_dataset()
    rng = np.random.default_rng(1)
    lp = rng.normal(-500.0, 8.0, (4, 1000))
    ok = fitted.replace_groups(tree, sample_stats=stats.assign(lp=(("chain", "draw"), lp)))
    assert diagnostics.check(ok).passed
    lp[2] -= 109.0  # chain 2 stuck 109 nats lower, as a real data set's fourth chain was
    stuck = fitted.replace_groups(tree, sample_stats=stats.assign(lp=(("chain", "draw"), lp)))
    result = diagnostics.check(stuck)
    assert not result.passed
    minor = [p for p in result.problems if "minor mode" in p]
    assert len(minor) == 1 and re.match(
        r"chain 2 is in a minor mode: its log density is "
        r"1(08|09|10) below the other chains'",
        minor[0],
    )
