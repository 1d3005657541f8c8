"""Work in blocks on every core (bivar.core.blocks): the same results as one block after another."""
from __future__ import annotations

import numpy as np
import pytest


def test_over_blocks_keeps_order_errors_and_the_callers_numpy_error_state(monkeypatch):
    from bivar.core import blocks

    monkeypatch.setattr(blocks, "cores", lambda: 2)
    assert blocks.over_blocks(lambda cut: (cut.start, cut.stop), 10, 3) == [(0, 3), (3, 6), (6, 9), (9, 10)]
    with np.errstate(divide="raise"), pytest.raises(FloatingPointError):
        blocks.over_blocks(lambda cut: np.ones(1) / np.zeros(1), 4, 1)
    with np.errstate(divide="ignore"):
        assert blocks.over_blocks(lambda cut: float(np.ones(1)[0] / np.zeros(1)[0]), 2, 1) == [np.inf, np.inf]
    # A block that runs blocks itself runs them on its own thread (the pool's would wait on each other).
    nested = blocks.over_blocks(lambda cut: blocks.over_blocks(lambda inner: inner.stop, 3, 1), 16, 1)
    assert nested == [[1, 2, 3]] * 16


def test_png_pixels_in_blocks_on_threads_are_the_whole_images(monkeypatch):
    """sRGB quantization in row blocks on two threads gives the bits of the whole-image formula, both depths,
    with and without a background (200 rows: four blocks)."""
    from bivar.core import blocks
    from bivar.core import image as image_module

    monkeypatch.setattr(blocks, "cores", lambda: 2)
    rng = np.random.default_rng(7)
    image = rng.random((200, 37, 4)).astype(np.float32)
    image[..., :3] *= image[..., 3:]
    image[:30] = 0.0                                              # empty rows, as around a volume
    for background in (None, (0.1, 0.2, 0.3)):
        for bits, dtype in ((8, np.uint8), (16, np.uint16)):
            whole = np.round(image_module.premultiplied_to_srgb(image, background) * ((1 << bits) - 1)).astype(dtype)
            blocked = image_module.premultiplied_to_png_rgba(image, background, bits=bits)
            assert blocked.dtype == dtype and np.array_equal(blocked, whole), (background, bits)
