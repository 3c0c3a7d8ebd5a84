"""`teachermodel.plots.predictive`: the predictive check writes a non-empty PNG from the shared
tiny fit and shows the statistics of its posterior (or prior) predictive draws."""

from __future__ import annotations

import fitted
import numpy as np
import pytest
from pngs import assert_png, capture_figures, labelled, legend_texts, segments

from teachermodel.attributes import ATTRIBUTES
from teachermodel.model.posterior import SAMPLE_DIMS
from teachermodel.plots import predictive


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


@pytest.fixture
def figures(monkeypatch):
    return capture_figures(monkeypatch, predictive)


@pytest.mark.parametrize("group", ["posterior_predictive", "prior_predictive"])
def test_ppc(group, tiny, tmp_path, figures):
    assert_png(predictive.ppc(tiny.tree, tmp_path / "ppc.png", group=group))
    (fig,) = figures
    kind = group.replace("_", " ")
    draws, observed = tiny.tree[group].to_dataset(), tiny.tree["observed_data"]
    people = [str(p) for p in draws["participant"].values]
    n = draws.sizes["chain"] * draws.sizes["draw"]
    assert fig._suptitle.get_text().startswith(f"{kind.capitalize()} check")
    assert f"({n} simulated studies)" in fig._suptitle.get_text()
    assert [ax.get_ylabel().split("\n")[0] for ax in fig.axes] == list(ATTRIBUTES)
    assert [t.get_text() for t in fig.axes[-1].get_xticklabels()] == people
    assert legend_texts(fig.axes[0].get_legend()) == [
        "observed (§4a of the study's presses)",
        f"{kind} mean",
        f"{kind} 50% interval",
        f"{kind} 90% interval",
    ]
    for ax, a in zip(fig.axes, ATTRIBUTES, strict=True):
        dots = labelled(ax, "observed (§4a of the study's presses)")
        np.testing.assert_array_equal(dots.get_xdata(), np.arange(len(people)))
        np.testing.assert_allclose(dots.get_ydata(), observed[a].sel(participant=people))
        mean = labelled(ax, f"{kind} mean")
        np.testing.assert_allclose(mean.get_ydata(), draws[a].mean(SAMPLE_DIMS, skipna=True))
        for label, probs in (
            (f"{kind} 50% interval", [0.25, 0.75]),
            (f"{kind} 90% interval", [0.05, 0.95]),
        ):
            ends = segments(labelled(ax, label))
            np.testing.assert_array_equal(
                ends[..., 0], np.repeat(np.arange(len(people)), 2).reshape(-1, 2)
            )
            q = draws[a].quantile(probs, dim=SAMPLE_DIMS, skipna=True).values
            np.testing.assert_allclose(ends[..., 1], q.T)
