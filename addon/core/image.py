"""Pixels for display: a render's premultiplied linear RGBA to sRGB (spec section 6).

The image files themselves (.npy, 8- and 16-bit .png, .exr) are written by `bivar.io.images`.
"""
from __future__ import annotations

import numpy as np

from .blocks import over_blocks


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    """sRGB transfer curve of linear values in [0, 1] (values are clipped)."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def premultiplied_to_srgb(image: np.ndarray, background=None) -> np.ndarray:
    """A premultiplied linear RGBA float image as sRGB-encoded RGBA in [0, 1] (float64).

    Without ``background`` the result has straight alpha; with a linear RGB
    ``background`` the image is composited over it and made opaque.
    """
    rgb = image[..., :3].astype(np.float64)
    alpha = np.clip(image[..., 3:4].astype(np.float64), 0.0, 1.0)
    if background is not None:
        rgb = rgb + (1.0 - alpha) * np.asarray(background, dtype=np.float64)
        alpha = np.ones_like(alpha)
    else:
        rgb = np.divide(rgb, alpha, out=np.zeros_like(rgb), where=alpha > 0)
    return np.concatenate([linear_to_srgb(rgb), alpha], axis=-1)


#: Image rows per block of `premultiplied_to_png_rgba` (the blocks run on every core: `bivar.core.blocks`).
ROWS_PER_BLOCK = 64


def premultiplied_to_png_rgba(image: np.ndarray, background=None, bits: int = 8) -> np.ndarray:
    """`premultiplied_to_srgb` quantized to ``bits`` (8: uint8, 16: uint16) per channel."""
    top = (1 << bits) - 1
    out = np.empty(image.shape[:-1] + (4,), np.uint8 if bits == 8 else np.uint16)

    def block(rows):   # per pixel: the same bits in blocks as whole
        out[rows] = np.round(premultiplied_to_srgb(image[rows], background) * top)

    over_blocks(block, len(image), ROWS_PER_BLOCK)
    return out
