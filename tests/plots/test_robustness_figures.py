"""The figures of a robustness run (`teachermodel.plots.robustness`) write PNGs from small
tables and mark the baselines as the other figures do: the perfect teacher in
`style.PERFECT_COLOR`, no teacher dashed in `style.NONE_COLOR`."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from pngs import assert_png, capture_figures, labelled, legend_texts

from teachermodel.plots import robustness, style

RULES = ["default", "aware"]


@pytest.fixture
def figures(monkeypatch):
    return capture_figures(monkeypatch, style)


def _baselines():
    rows = [("perfect", rule, 9.0 + k) for k, rule in enumerate(RULES)]
    rows += [("none", None, 1.0), ("none", None, 3.0)]
    return pd.DataFrame(rows, columns=["condition", "rule", "final"])


def test_the_distribution_marks_the_baselines_and_the_level(tmp_path, figures):
    rng = np.random.default_rng(0)
    table = pd.DataFrame(
        {
            "rule": np.repeat(RULES, 20),
            "final": rng.normal(5.0, 2.0, 40),
            "failed": rng.random(40) < 0.3,
        }
    )
    assert_png(robustness.distribution(table, _baselines(), 1.5, tmp_path / "d.png", title="t"))
    (fig,) = figures
    assert fig._suptitle.get_text() == "t"
    for k, (ax, rule) in enumerate(zip(fig.axes, RULES, strict=True)):
        assert ax.get_title().startswith(f"{rule}: ")
        perfect, none = labelled(ax, "perfect teacher"), labelled(ax, "no teacher")
        assert list(perfect.get_xdata()) == [9.0 + k] * 2
        assert perfect.get_color() == style.PERFECT_COLOR
        assert list(none.get_xdata()) == [2.0] * 2 and none.get_linestyle() == "--"
        assert none.get_color() == style.NONE_COLOR
        assert list(labelled(ax, "failure level").get_xdata()) == [1.5] * 2
    assert legend_texts(fig.axes[-1].get_legend()) == [
        "perfect teacher",
        "no teacher",
        "failure level",
    ]


def test_failure_without_coefficients_says_so(tmp_path, figures):
    empty = pd.DataFrame(columns=["rule", "attribute", "coef", "lo", "hi"])
    assert_png(robustness.failure(empty, tmp_path / "f.png", title="t"))
    (fig,) = figures
    assert "no logistic regression" in fig.axes[0].texts[0].get_text()
    assert fig.axes[0].get_title() == "t"
