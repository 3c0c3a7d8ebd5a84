"""Every figure of `teachermodel.plots.fits` writes a non-empty PNG from the shared tiny
fit, and shows the numbers of the library tables it was drawn from."""

from __future__ import annotations

import warnings

import fitdata
import fitted
import numpy as np
import pytest
from pngs import assert_png, capture_figures, labelled, legend_texts, segments

from teachermodel.attributes import ATTRIBUTES, PERFECT_TEACHER
from teachermodel.plots import fits

POPULATION = ["population", "new_participant"]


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


@pytest.fixture
def figures(monkeypatch):
    return capture_figures(monkeypatch, fits)


def _participant_at(fig):
    """``y -> participant`` of a forest plot: the participant tick nearest ``y``."""
    ticks = fig.axes[0].get_yticks()
    names = [t.get_text() for t in fig.axes[0].get_yticklabels()]

    def at(y):
        i = int(np.argmin(np.abs(ticks - y)))
        assert abs(ticks[i] - y) < 0.25
        return names[i]

    return at


def _assert_forest(fig, fits_, marks):
    """Each panel of ``fig`` shows, for every fit of ``fits_`` ({name: summary table}), each
    participant's 90% interval and mean at that participant's row, and the points of
    ``marks`` ({legend label: table}) likewise."""
    at = _participant_at(fig)
    first = next(iter(fits_.values()))
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == list(first["participant"])
    assert legend_texts(fig.legends[0]) == [
        "perfect teacher",
        *[f"{n}: mean, 90% interval" for n in fits_],
        *marks,
    ]
    for ax, a in zip(fig.axes, ATTRIBUTES, strict=True):
        assert ax.get_title() == a
        np.testing.assert_array_equal(
            labelled(ax, "perfect teacher").get_xdata(), [getattr(PERFECT_TEACHER, a)] * 2
        )
        means = [line for line in ax.lines if line.get_marker() == "o"]
        assert len(means) == len(fits_)
        for (name, table), dots in zip(fits_.items(), means, strict=True):
            rows = table.set_index("participant")
            ends = segments(labelled(ax, f"{name}: mean, 90% interval"))
            np.testing.assert_array_equal(ends[:, 0, 1], ends[:, 1, 1])
            shown = [at(y) for y in ends[:, 0, 1]]
            assert sorted(shown) == sorted(rows.index)
            np.testing.assert_allclose(ends[:, 0, 0], rows.loc[shown, f"{a}_lo"])
            np.testing.assert_allclose(ends[:, 1, 0], rows.loc[shown, f"{a}_hi"])
            np.testing.assert_allclose(dots.get_ydata(), ends[:, 0, 1])  # same rows
            np.testing.assert_allclose(dots.get_xdata(), rows.loc[shown, a])
        for label, table in marks.items():
            line = labelled(ax, label)
            shown = [at(y) for y in line.get_ydata()]
            assert shown == list(table["participant"])
            np.testing.assert_allclose(line.get_xdata(), table[a])


def test_forest_one_fit_and_several(tiny, tables, tmp_path, figures):
    extracted, summary = tables
    truth = fitdata.TRUTH.iloc[: len(extracted)]
    other = summary.copy()  # a second fit that differs from the first in every number
    numbers = other.columns.drop(["participant", "answers_all"])
    other[numbers] = other[numbers] * 0.5
    assert_png(fits.forest(summary, tmp_path / "one.png"))
    assert_png(
        fits.forest(
            {"a": summary, "b": other},
            tmp_path / "two.png",
            extracted=extracted,
            truth=truth,
            title="two fits",
        )
    )
    one, two = figures
    _assert_forest(one, {"posterior": summary}, {})
    _assert_forest(
        two,
        {"a": summary, "b": other},
        {"§4a extracted": extracted, "true value (simulation)": truth},
    )
    assert two._suptitle.get_text() == "two fits"


# ---- Figure 5 ---------------------------------------------------------------------------


def _assert_blobs(fig, groups):
    """Each panel of ``fig`` shows, per group of ``groups`` ({name: table}), one blob per
    participants' value rounded to 0.01 (population rows left out) at the group's row, of
    an area proportional to the participants with that value, as the legend says."""
    area = []  # blob area / participants, over the whole figure
    for ax, a in zip(fig.axes, ATTRIBUTES, strict=True):
        assert ax.get_title(loc="left") == a
        rows = [t.get_text() for t in ax.get_yticklabels()]
        assert rows == list(groups)[::-1]
        assert [c.get_label() for c in ax.collections] == list(groups)
        for blobs, (name, table) in zip(ax.collections, groups.items(), strict=True):
            values = table.set_index("participant").drop(index=POPULATION, errors="ignore")[a]
            values = values.to_numpy(dtype=float)
            x, counts = np.unique(np.round(values[np.isfinite(values)], 2), return_counts=True)
            np.testing.assert_allclose(blobs.get_offsets()[:, 0], x)
            np.testing.assert_array_equal(blobs.get_offsets()[:, 1], rows.index(name))
            area.extend(blobs.get_sizes() / counts)
    np.testing.assert_allclose(area, area[0])
    legend = fig.legends[0]
    for handle, text in zip(legend.legend_handles, legend_texts(legend), strict=True):
        if "participant" in text:
            assert handle.get_markersize() ** 2 == pytest.approx(area[0] * int(text.split()[0]))


def test_figure5(tiny, tables, tmp_path, figures):
    extracted, summary = tables
    reports = tiny.study.self_reports
    assert_png(fits.figure5(extracted, summary, reports, tmp_path / "f5.png"))
    assert_png(fits.figure5(extracted, path=tmp_path / "extracted_only.png"))
    three, one = figures
    _assert_blobs(
        three,
        {
            "extracted (§4a)": extracted,
            "fitted (posterior mean)": summary,
            "self-reported": reports,
        },
    )
    _assert_blobs(one, {"extracted (§4a)": extracted})
    assert f"({len(extracted)} participants;" in three._suptitle.get_text()
