"""Trace and rank plots of `teachermodel.plots.convergence` from the shared tiny fit."""

from __future__ import annotations

import fitted
import pytest
from pngs import assert_png

from teachermodel.plots import convergence


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


def test_population_variables(tiny):
    names = convergence.population_variables(tiny.tree)
    assert names[:7] == ["mu", "tau", "kappa_mean", "kappa_sd", "delay_shape_mean",
                         "delay_shape_sd", "stray_rate"]
    assert {"report_alpha", "report_beta", "report_omega"} <= set(names)  # calibrated fit


@pytest.mark.parametrize("kind", ["trace", "rank"])
def test_convergence_figures(kind, tiny, tmp_path):
    path = getattr(convergence, kind)(tiny.tree, tmp_path / f"{kind}.png")
    assert path == tmp_path / f"{kind}.png"
    assert_png(path)


def test_trace_of_chosen_variables(tiny, tmp_path):
    assert_png(convergence.trace(tiny.tree, tmp_path / "t.png",
                                      var_names=["mu", "delay_shape_mean"]))
