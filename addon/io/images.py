"""Image files: the spec's float32 .npy, 8- and 16-bit sRGB .png, and OpenEXR .exr (spec section 6).

Every encoder is written here on numpy and zlib, so that writing any of the
four formats needs nothing but numpy (no OpenEXR or imaging package); the
bytes go to disk through `bivar.io.output` (checked first, whole or not at all).

- ``.npy``: the render itself, float32 premultiplied linear RGBA, row 0 at the top;
- ``.png``: sRGB, straight alpha (or opaque over ``background``), 8 or 16 bits
  per channel: 16 keeps smooth gradients of dim volumes free of banding;
- ``.exr``: the render's premultiplied linear RGBA as 32-bit float channels
  (the convention of EXR, read by Blender, Nuke, OpenImageIO, ...), scan
  lines uncompressed, so no precision is lost and the file is exact.
"""
from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from ..core.errors import BivarError, NumericRangeError
from ..core.image import premultiplied_to_png_rgba
from .output import open_output, write_output

#: The image formats bivar writes, by file suffix.
IMAGE_SUFFIXES = (".npy", ".png", ".exr")
PNG_BIT_DEPTHS = (8, 16)


def encode_png(pixels: np.ndarray) -> bytes:
    """An (h, w, 3|4) uint8 or uint16 array as the bytes of a PNG file, row 0 at the top."""
    pixels = np.asarray(pixels)
    bits = 16 if pixels.dtype == np.uint16 else 8
    pixels = np.ascontiguousarray(pixels, dtype=">u2" if bits == 16 else np.uint8)
    height, width, channels = pixels.shape
    color_type = {3: 2, 4: 6}[channels]
    rows = pixels.reshape(height, -1).view(np.uint8)     # big-endian samples, as PNG stores them
    rows = np.concatenate([np.zeros((height, 1), np.uint8), rows], axis=1)   # filter type 0 on each row

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))

    header = struct.pack(">IIBBBBB", width, height, bits, color_type, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header)
            + chunk(b"IDAT", zlib.compress(rows.tobytes(), 6)) + chunk(b"IEND", b""))


def write_png(path, pixels: np.ndarray) -> None:
    """Write an (h, w, 3|4) uint8 or uint16 array as a PNG file (whole or not at all: `bivar.io.output`)."""
    write_output(path, encode_png(pixels))


def _attribute(name: str, kind: str, value: bytes) -> bytes:
    return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(value)) + value


def encode_exr(image: np.ndarray) -> bytes:
    """An (h, w, 4) premultiplied linear RGBA image as the bytes of a scan-line OpenEXR file.

    Channels A, B, G, R (EXR lists them in name order) as 32-bit floats, no
    compression, one scan line per block, increasing y: row 0 at the top.
    """
    pixels = np.asarray(image, dtype="<f4")
    height, width, _ = pixels.shape
    channels = b"".join(name + b"\0" + struct.pack("<iB3xii", 2, 0, 1, 1) for name in (b"A", b"B", b"G", b"R"))
    window = struct.pack("<iiii", 0, 0, width - 1, height - 1)
    header = (b"\x76\x2f\x31\x01" + struct.pack("<I", 2)
              + _attribute("channels", "chlist", channels + b"\0")
              + _attribute("compression", "compression", b"\0")
              + _attribute("dataWindow", "box2i", window)
              + _attribute("displayWindow", "box2i", window)
              + _attribute("lineOrder", "lineOrder", b"\0")
              + _attribute("pixelAspectRatio", "float", struct.pack("<f", 1.0))
              + _attribute("screenWindowCenter", "v2f", struct.pack("<ff", 0.0, 0.0))
              + _attribute("screenWindowWidth", "float", struct.pack("<f", 1.0))
              + b"\0")
    line_bytes = 4 * 4 * width
    block = 8 + line_bytes                                  # y, byte count, the line's channels
    first = len(header) + 8 * height                        # after the offset table
    offsets = np.arange(height, dtype="<u8") * block + first
    # Each line: all of A, then B, G, R (name order), each channel's row contiguous.
    planes = np.ascontiguousarray(pixels[..., [3, 2, 1, 0]].transpose(0, 2, 1))    # (h, 4, w)
    lines = np.empty((height, block), np.uint8)
    lines[:, :4] = np.arange(height, dtype="<i4")[:, None].view(np.uint8)
    lines[:, 4:8] = np.full((height, 1), line_bytes, dtype="<i4").view(np.uint8)
    lines[:, 8:] = planes.reshape(height, -1).view(np.uint8)
    return header + offsets.tobytes() + lines.tobytes()


def check_image_format(path, bit_depth: int = 8, option: str = "") -> None:
    """Refuse a suffix bivar does not write or a PNG bit depth it does not take, before any work."""
    suffix = Path(path).suffix.lower()
    where = f"{option} {path}" if option else str(path)
    if suffix not in IMAGE_SUFFIXES:
        raise BivarError(f"{where}: unsupported image format {suffix or '(no suffix)'!r}: use "
                         f"{', '.join(IMAGE_SUFFIXES)}")
    if bit_depth not in PNG_BIT_DEPTHS:
        raise BivarError(f"bit depth {bit_depth}: PNG takes 8 or 16 bits per channel")
    if bit_depth != 8 and suffix != ".png":
        raise BivarError(f"{where}: a bit depth of {bit_depth} is for .png; .npy and .exr keep 32-bit floats")


def save_image(path, image: np.ndarray, background=None, *, bit_depth: int = 8) -> None:
    """Save a premultiplied linear RGBA float image as .npy, .png (8 or 16 bits) or .exr (`bivar.io.output`).

    ``background`` (linear RGB) is composited under the PNG only: .npy and
    .exr keep the render's own premultiplied RGBA.
    """
    path = Path(path)
    check_image_format(path, bit_depth)
    bad = int((~np.isfinite(image)).any(axis=-1).sum())
    if bad:
        raise NumericRangeError(f"{path}: not written, the image has {bad:,} pixels with NaN or inf values")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        with open_output(path) as handle:
            np.save(handle, image.astype(np.float32))
    elif suffix == ".png":
        write_png(path, premultiplied_to_png_rgba(image, background, bits=bit_depth))
    else:
        write_output(path, encode_exr(image))
