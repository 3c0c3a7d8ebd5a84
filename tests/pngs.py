"""`assert_png`: the check every figure test makes of the file it wrote."""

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
