"""Checks of a figure written as PNG, shared by the figures' tests."""

import matplotlib.image


def assert_png(path, width, height):
    """``path`` is a PNG of ``width`` x ``height`` pixels with something drawn on it."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    image = matplotlib.image.imread(path)
    assert image.shape[:2] == (height, width)
    assert image[..., :3].std() > 0.05  # something is drawn, not a blank page
