"""What the figure tests check of a figure: `assert_png` (the file it wrote) and, through
`capture_figures`, the `matplotlib.figure.Figure` itself (what it shows)."""

from __future__ import annotations

import numpy as np

PNG = b"\x89PNG\r\n\x1a\n"


def assert_png(path, min_pixels=(400, 300)):
    """``path`` is a non-blank PNG of at least ``min_pixels`` (width, height), and the
    atomic write left no temporary file beside it."""
    import matplotlib.image as mpimg

    assert path.is_file() and path.stat().st_size > 1000
    assert path.read_bytes()[:8] == PNG
    image = mpimg.imread(path)
    assert image.shape[1] >= min_pixels[0] and image.shape[0] >= min_pixels[1]
    assert np.ptp(image[..., :3]) > 0  # not blank
    assert not list(path.parent.glob(".*.tmp"))


def capture_figures(monkeypatch, module) -> list:
    """The figures ``module`` writes from now on (until ``monkeypatch`` is undone).

    ``module.save_figure`` becomes a spy that appends each `Figure` to the returned list and
    then writes it with the real `save_figure`, so the PNG is still written (and closed: a
    closed figure keeps its artists, drawn once, tick labels included).
    """
    figures = []
    real = module.save_figure

    def spy(fig, path, **kwargs):
        figures.append(fig)
        return real(fig, path, **kwargs)

    monkeypatch.setattr(module, "save_figure", spy)
    return figures


def labelled(ax, label):
    """The one line or collection of ``ax`` whose legend label is ``label``."""
    found = [a for a in [*ax.lines, *ax.collections] if a.get_label() == label]
    assert len(found) == 1, (label, [a.get_label() for a in [*ax.lines, *ax.collections]])
    return found[0]


def legend_texts(legend) -> list[str]:
    """The entries of a (figure or axes) legend, in order."""
    return [t.get_text() for t in legend.get_texts()]


def segments(collection) -> np.ndarray:
    """The segments of a `LineCollection` (``hlines``/``vlines``), shape (n, 2 ends, x/y);
    one not drawn (matplotlib empties a segment with a NaN end) is all NaN."""
    return np.array(
        [s if len(s) else np.full((2, 2), np.nan) for s in collection.get_segments()], dtype=float
    ).reshape(-1, 2, 2)
