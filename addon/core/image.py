"""Image files: the spec's float32 .npy and 8-bit sRGB .png (section 6).

The PNG encoder is written on zlib so that the core needs nothing but numpy; files are
written through `bivar.io.output` (checked, atomic).
"""
from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from ..io.output import open_output, write_output
from .errors import BivarError, NumericRangeError


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    """sRGB transfer curve of linear values in [0, 1] (values are clipped)."""
    x = np.clip(linear, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def premultiplied_to_png_rgba(image: np.ndarray, background=None) -> np.ndarray:
    """Turn a premultiplied linear RGBA float image into 8-bit sRGB pixels.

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
    out = np.concatenate([linear_to_srgb(rgb), alpha], axis=-1)
    return np.round(out * 255.0).astype(np.uint8)


def encode_png(pixels: np.ndarray) -> bytes:
    """An (h, w, 3|4) uint8 array as the bytes of a PNG file, row 0 at the top."""
    pixels = np.ascontiguousarray(pixels, dtype=np.uint8)
    height, width, channels = pixels.shape
    color_type = {3: 2, 4: 6}[channels]
    rows = np.concatenate([np.zeros((height, 1), np.uint8), pixels.reshape(height, -1)], axis=1)

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    header = struct.pack(">IIBBBBB", width, height, 8, color_type, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + chunk(b"IEND", b""))


def write_png(path, pixels: np.ndarray) -> None:
    """Write an (h, w, 3|4) uint8 array as a PNG file (whole or not at all: `bivar.io.output`)."""
    write_output(path, encode_png(pixels))


def save_image(path, image: np.ndarray, background=None) -> None:
    """Save a premultiplied linear RGBA float image as .npy (float32) or .png (`bivar.io.output`)."""
    path = Path(path)
    bad = int((~np.isfinite(image)).any(axis=-1).sum())
    if bad:
        raise NumericRangeError(f"{path}: not written, the image has {bad:,} pixels with NaN or inf values")
    if path.suffix.lower() == ".npy":
        with open_output(path) as handle:
            np.save(handle, image.astype(np.float32))
    elif path.suffix.lower() == ".png":
        write_png(path, premultiplied_to_png_rgba(image, background))
    else:
        raise BivarError(f"unsupported image format {path.suffix!r}: use .npy or .png")
