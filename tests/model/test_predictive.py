"""`predictive.coverage`: the share of observed §4a statistics inside their predictive
intervals, checked on a hand-made file whose answer is known."""

from __future__ import annotations

import numpy as np
import xarray as xr

from teachermodel.model import predictive


def _tree(observed):
    draws = np.broadcast_to(np.linspace(0.0, 1.0, 101)[None, :, None], (2, 101, 3)).copy()
    draws[:, :, 2] = np.nan  # participant C: no defined predictive draw
    people = ["A", "B", "C"]
    pp = xr.Dataset(
        {
            "frequency": (("chain", "draw", "participant"), draws),
            "delay": (("chain", "draw", "participant"), draws),
        },
        coords={"participant": people},
    )
    obs = xr.Dataset(
        {"frequency": ("participant", observed), "delay": ("participant", [0.5, np.nan, 0.5])},
        coords={"participant": people},
    )
    return xr.DataTree.from_dict({"posterior_predictive": pp, "observed_data": obs})


def test_coverage_counts_observed_values_inside_the_interval():
    # draws are uniform on [0, 1]: the 90% interval is [0.05, 0.95]
    table = predictive.coverage(_tree([0.5, 0.97, 0.5]), level=0.9).set_index("statistic")
    assert table.loc["frequency", ["inside", "defined"]].tolist() == [1, 2]  # C undefined
    assert table.loc["delay", ["inside", "defined"]].tolist() == [1, 1]  # B unobserved
    assert table.loc["all", ["inside", "defined"]].tolist() == [2, 3]
    assert np.isclose(table.loc["all", "share"], 2 / 3)
    wide = predictive.coverage(_tree([0.5, 0.97, 0.5]), level=0.99).set_index("statistic")
    assert wide.loc["frequency", "inside"] == 2
