"""Every figure of `teachermodel.figures` writes a non-empty PNG from the shared tiny fit."""

from __future__ import annotations

import warnings

import fitdata
import fitted
import numpy as np
import pandas as pd
import pytest

from teachermodel import figures
from teachermodel.errors import StudyError

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


@pytest.fixture(scope="module")
def tables(tiny):
    from teachermodel import extract, summary

    with warnings.catch_warnings():
        # a tiny study may leave a §4.2 value undefined (ExtractionWarning, NaN): drawn as gaps
        warnings.simplefilter("ignore")
        extracted = extract.extract(tiny.study)
    return extracted, summary.participants(tiny.tree)


def _is_png(path, min_pixels=(400, 300)):
    import matplotlib.image as mpimg

    assert path.is_file() and path.stat().st_size > 1000
    assert path.read_bytes()[:8] == PNG
    image = mpimg.imread(path)
    assert image.shape[1] >= min_pixels[0] and image.shape[0] >= min_pixels[1]
    assert np.ptp(image[..., :3]) > 0  # not blank
    assert not list(path.parent.glob(".*.tmp.png"))  # atomic write left nothing behind


def test_population_variables(tiny):
    names = figures.population_variables(tiny.tree)
    assert names[:6] == ["mu", "tau", "kappa_mean", "kappa_sd", "delay_shape", "stray_rate"]
    assert {"report_alpha", "report_beta", "report_omega"} <= set(names)  # calibrated fit


@pytest.mark.parametrize("kind", ["trace", "rank"])
def test_convergence_figures(kind, tiny, tmp_path):
    path = getattr(figures, kind)(tiny.tree, tmp_path / f"{kind}.png")
    assert path == tmp_path / f"{kind}.png"
    _is_png(path)


def test_trace_of_chosen_variables(tiny, tmp_path):
    _is_png(figures.trace(tiny.tree, tmp_path / "t.png", var_names=["mu", "delay_shape"]))


@pytest.mark.parametrize("group", ["posterior_predictive", "prior_predictive"])
def test_ppc(group, tiny, tmp_path):
    _is_png(figures.ppc(tiny.tree, tmp_path / "ppc.png", group=group))


def test_forest_one_fit_and_several(tiny, tables, tmp_path):
    extracted, summary = tables
    truth = fitdata.TRUTH.iloc[: len(extracted)]
    _is_png(figures.forest(summary, tmp_path / "one.png"))
    _is_png(figures.forest({"a": summary, "b": summary}, tmp_path / "two.png",
                           extracted=extracted, truth=truth, title="two fits"))


def test_figure5(tiny, tables, tmp_path):
    extracted, summary = tables
    _is_png(figures.figure5(extracted, summary, tiny.study.self_reports, tmp_path / "f5.png"))
    _is_png(figures.figure5(extracted, path=tmp_path / "extracted_only.png"))


def test_calibration(tiny, tables, tmp_path):
    _is_png(figures.calibration(tiny.tree, tmp_path / "cal.png", summary=tables[1]))


def test_calibration_needs_a_calibrated_fit(tiny, tmp_path):
    post = tiny.tree["posterior"].to_dataset()
    population = fitted.replace_groups(
        tiny.tree, posterior=post.drop_vars(["report_alpha", "report_beta", "report_omega"]))
    population.attrs["prior_mode"] = "population"
    with pytest.raises(StudyError, match="calibrated"):
        figures.calibration(population, tmp_path / "cal.png")
    assert not (tmp_path / "cal.png").exists()


def test_learning_curves_are_drawn_by_plots(tmp_path):
    from teachermodel.sweep import CURVE_COLUMNS

    rows = []
    for condition in ("perfect", "none", "fitted a"):
        for seed in (0, 1):
            for episode in range(30):
                rows.append((condition, None, np.nan, seed, episode,
                             -200.0 + 5 * episode + seed, 10, 5))
    curves = pd.DataFrame(rows, columns=list(CURVE_COLUMNS))
    _is_png(figures.learning_curves(curves, tmp_path / "lc.png", window=5, title="test"))
