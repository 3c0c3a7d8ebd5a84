"""`teachermodel.plots.save_figure`: atomic, closes the figure, no partial file on failure;
`teachermodel.plots.learning_curves`: what it draws (the sweeps' files:
`tests/training/test_sweep.py`)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import same_color
from pngs import assert_png, capture_figures, labelled, legend_texts

from teachermodel import plots
from teachermodel.plots import learning, style


def _figure():
    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot([0, 1, 2], [1, 0, 1])
    return fig


def test_save_figure_writes_a_png_and_closes_the_figure(tmp_path):
    plt = plots.pyplot()
    fig = _figure()
    path = plots.save_figure(fig, tmp_path / "sub" / "line.png")
    assert path == tmp_path / "sub" / "line.png"
    assert_png(path)
    assert not plt.fignum_exists(fig.number)


def test_failed_save_keeps_the_old_file_and_leaves_nothing_else(tmp_path):
    path = plots.save_figure(_figure(), tmp_path / "line.png")
    before = path.read_bytes()
    fig = _figure()
    fig.axes[0].set_title("$\\undefinedmacro$")  # mathtext fails while drawing
    with pytest.raises(ValueError):
        plots.save_figure(fig, path)
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]


# ---- learning curves --------------------------------------------------------------------


def _curves(episodes=30, seeds=(0, 1, 2)):
    """Tidy curves (columns of `teachermodel.training.sweep.CURVE_COLUMNS`) with random
    returns: the baselines, a condition ``slow`` without attribute and three attribute
    conditions; the perfect teacher's first episodes far below −300."""
    rng = np.random.default_rng(0)
    runs = [
        ("perfect", None, np.nan),
        ("none", None, np.nan),
        ("slow", None, np.nan),
        ("delay=0.5", "delay", 0.5),
        ("delay=1", "delay", 1.0),
        ("bias=1", "bias", 1.0),
    ]
    frames = []
    for condition, attribute, value in runs:
        for seed in seeds:
            ret = rng.normal(-50.0, 30.0, episodes)
            if condition == "perfect":
                ret[:3] = -5000.0
            frames.append(
                pd.DataFrame(
                    {
                        "condition": condition,
                        "attribute": attribute,
                        "value": value,
                        "seed": seed,
                        "episode": np.arange(episodes),
                        "return": ret,
                        "steps": 1,
                        "presses": 1,
                        "teacher": None,
                    }
                )
            )
    return pd.concat(frames, ignore_index=True)


def _assert_band(ax, label, runs, window):
    """The line ``label`` of ``ax`` is the mean over seeds of the ``window``-episode moving
    average of ``runs``' returns, its band ± one sd over seeds; returns the line."""
    average = (
        runs.sort_values("episode")
        .groupby("seed")["return"]
        .transform(lambda r: r.rolling(window, min_periods=1).mean())
    )
    per_episode = average.groupby(runs["episode"])
    mean, sd = per_episode.mean(), per_episode.std(ddof=1)
    line = labelled(ax, label)
    np.testing.assert_array_equal(line.get_xdata(), mean.index + 1)
    np.testing.assert_allclose(line.get_ydata(), mean)
    (band,) = [c for c in ax.collections if same_color(c.get_facecolor()[0][:3], line.get_color())]
    vertices = pd.DataFrame(band.get_paths()[0].vertices, columns=["x", "y"])
    edges = vertices.groupby("x")["y"].agg(["min", "max"]).loc[mean.index + 1]
    np.testing.assert_allclose(edges["min"], mean - sd)
    np.testing.assert_allclose(edges["max"], mean + sd)
    return line


def _assert_baselines(ax, curves, window):
    perfect = _assert_band(ax, "perfect teacher", curves[curves["condition"] == "perfect"], window)
    none = _assert_band(ax, "no teacher", curves[curves["condition"] == "none"], window)
    assert same_color(perfect.get_color(), style.PERFECT_COLOR)
    assert none.get_linestyle() == "--"
    assert ax.get_ylim()[0] == -300.0  # the perfect teacher's first episodes are cut off


def test_learning_curves_one_panel_per_condition(tmp_path, monkeypatch):
    figures = capture_figures(monkeypatch, learning)
    curves = _curves()
    curves = curves[curves["attribute"].isna()]
    assert_png(plots.learning_curves(curves, tmp_path / "one.png", window=5, title="t"))
    (fig,) = figures
    (ax,) = fig.axes
    assert legend_texts(ax.get_legend()) == ["slow", "perfect teacher", "no teacher"]
    _assert_band(ax, "slow", curves[curves["condition"] == "slow"], 5)
    _assert_baselines(ax, curves, 5)
    assert ax.get_ylabel() == "return, mean of last 5 episodes"
    assert fig._suptitle.get_text() == "t"


def test_learning_curves_one_panel_per_attribute(tmp_path, monkeypatch):
    figures = capture_figures(monkeypatch, learning)
    curves = _curves()  # an attribute sweep: its base teacher ("slow") is a baseline too
    assert_png(plots.learning_curves(curves, tmp_path / "panels.png", window=4))
    (fig,) = figures
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in visible] == ["delay (s)", "bias"]  # ATTRIBUTES order
    shown = {"delay (s)": {"0.5": "delay=0.5", "1": "delay=1"}, "bias": {"1": "bias=1"}}
    for ax in visible:
        labels = shown[ax.get_title()]
        assert legend_texts(ax.get_legend()) == [*labels, "perfect teacher", "no teacher", "slow"]
        for label, condition in labels.items():
            _assert_band(ax, label, curves[curves["condition"] == condition], 4)
        _assert_baselines(ax, curves, 4)
        base = _assert_band(ax, "slow", curves[curves["condition"] == "slow"], 4)
        assert same_color(base.get_color(), style.BASE_COLOR) and base.get_linestyle() == ":"
    assert visible[0].get_ylabel() == "return, mean of last 4 episodes"
