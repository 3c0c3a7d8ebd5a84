"""`teachermodel.plots.selfreports`: the calibration figure writes a non-empty PNG from the
shared tiny (calibrated) fit, shows each participant's report at their fitted value, and
refuses a fit without the self-knowledge parameters."""

from __future__ import annotations

import fitted
import numpy as np
import pytest
from pngs import assert_png, capture_figures, labelled, legend_texts, segments

from teachermodel.attributes import ATTRIBUTES
from teachermodel.errors import StudyError
from teachermodel.model.posterior import SAMPLE_DIMS
from teachermodel.plots import selfreports


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


@pytest.fixture(scope="module")
def table(tiny):
    from teachermodel.analysis import summary

    return summary.participants(tiny.tree)


@pytest.fixture
def figures(monkeypatch):
    return capture_figures(monkeypatch, selfreports)


def test_calibration(tiny, table, tmp_path, figures):
    assert_png(selfreports.calibration(tiny.tree, tmp_path / "cal.png", summary=table))
    (fig,) = figures
    fitted_ = table.set_index("participant")
    reports = tiny.study.self_reports.set_index("participant")
    people = list(reports.index)
    beta = tiny.tree["posterior"]["report_beta"]
    assert legend_texts(fig.legends[0]) == [
        "participant (posterior mean, 90% interval)",
        "report at a slider bound (censored)",
        "calibrated model: median report link⁻¹(α+β·θ), 90% band",
        "report = fitted (perfect self-knowledge)",
    ]
    for ax, a in zip(fig.axes, ATTRIBUTES, strict=True):
        b = beta.sel(attribute=a)
        lo, hi = b.quantile([0.05, 0.95], dim=SAMPLE_DIMS).values
        assert ax.get_title() == f"{a}: β = {float(b.mean()):.2f} [{lo:.2f}, {hi:.2f}]"
        inside = labelled(ax, "participant (posterior mean, 90% interval)")
        bound = labelled(ax, "report at a slider bound (censored)")
        # fitdata: every accuracy report is at the slider bound (1), no other report is
        assert len(bound.get_xdata()) == (len(people) if a == "accuracy" else 0)
        shown = np.r_[
            np.c_[inside.get_xdata(), inside.get_ydata()],
            np.c_[bound.get_xdata(), bound.get_ydata()],
        ]
        mean, report = fitted_.loc[people, a].to_numpy(), reports.loc[people, a].to_numpy()
        np.testing.assert_allclose(
            shown[np.argsort(shown[:, 0])], np.c_[mean, report][np.argsort(mean)]
        )
        ends = segments(ax.collections[0])  # the 90% intervals, at the report's height
        given = np.isfinite(report)  # a missing report: no interval drawn
        assert np.isnan(ends[~given]).all()
        np.testing.assert_allclose(ends[given, 0, 1], report[given])
        np.testing.assert_allclose(ends[given, 0, 0], fitted_.loc[people, f"{a}_lo"][given])
        np.testing.assert_allclose(ends[given, 1, 0], fitted_.loc[people, f"{a}_hi"][given])
        identity = labelled(ax, "report = fitted (perfect self-knowledge)")
        np.testing.assert_array_equal(identity.get_xdata(), identity.get_ydata())


def test_calibration_needs_a_calibrated_fit(tiny, tmp_path):
    post = tiny.tree["posterior"].to_dataset()
    population = fitted.replace_groups(
        tiny.tree, posterior=post.drop_vars(["report_alpha", "report_beta", "report_omega"])
    )
    population.attrs["prior_mode"] = "population"
    with pytest.raises(StudyError, match="calibrated"):
        selfreports.calibration(population, tmp_path / "cal.png")
    assert not (tmp_path / "cal.png").exists()
