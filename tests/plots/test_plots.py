"""`teachermodel.plots.save_figure`: atomic, closes the figure, no partial file on failure.
(Learning curves are tested with the sweeps, `tests/training/test_sweep.py`.)"""

from __future__ import annotations

import pytest
from pngs import assert_png

from teachermodel import plots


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
