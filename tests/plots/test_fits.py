"""Every figure of `teachermodel.plots.fits` writes a non-empty PNG from the shared tiny
fit."""

from __future__ import annotations

import warnings

import fitdata
import fitted
import pytest
from pngs import assert_png

from teachermodel.errors import StudyError
from teachermodel.plots import fits


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


@pytest.fixture(scope="module")
def tables(tiny):
    from teachermodel.analysis import summary
    from teachermodel.study import extract

    with warnings.catch_warnings():
        # a tiny study may leave a §4.2 value undefined (ExtractionWarning, NaN): drawn as gaps
        warnings.simplefilter("ignore")
        extracted = extract.extract(tiny.study)
    return extracted, summary.participants(tiny.tree)


@pytest.mark.parametrize("group", ["posterior_predictive", "prior_predictive"])
def test_ppc(group, tiny, tmp_path):
    assert_png(fits.ppc(tiny.tree, tmp_path / "ppc.png", group=group))


def test_forest_one_fit_and_several(tiny, tables, tmp_path):
    extracted, summary = tables
    truth = fitdata.TRUTH.iloc[: len(extracted)]
    assert_png(fits.forest(summary, tmp_path / "one.png"))
    assert_png(fits.forest({"a": summary, "b": summary}, tmp_path / "two.png",
                                     extracted=extracted, truth=truth, title="two fits"))


def test_figure5(tiny, tables, tmp_path):
    extracted, summary = tables
    assert_png(fits.figure5(extracted, summary, tiny.study.self_reports,
                                      tmp_path / "f5.png"))
    assert_png(fits.figure5(extracted, path=tmp_path / "extracted_only.png"))


def test_calibration(tiny, tables, tmp_path):
    assert_png(fits.calibration(tiny.tree, tmp_path / "cal.png", summary=tables[1]))


def test_calibration_needs_a_calibrated_fit(tiny, tmp_path):
    post = tiny.tree["posterior"].to_dataset()
    population = fitted.replace_groups(
        tiny.tree, posterior=post.drop_vars(["report_alpha", "report_beta", "report_omega"]))
    population.attrs["prior_mode"] = "population"
    with pytest.raises(StudyError, match="calibrated"):
        fits.calibration(population, tmp_path / "cal.png")
    assert not (tmp_path / "cal.png").exists()
