"""The F/B ramp-weight table that the GLSL ``ramp_weights`` reads (numpy only).

The table engineers' ``lut/`` tables (``bivar.core.tables``) were not there
when this pass was written, so the GPU pass builds its own from the exact core
function :func:`bivar.core.ramp.ramp_weights`; the layout is documented in
``shaders/ramp.glsl``:

- texel ``(i, j)`` (x: ``a`` axis, y: ``b`` axis) at ``u = i / (N - 1)`` with
  ``a = K ((1 - u)^-2 - 1)`` (the last texel stands for ``a = 1e12``, which is
  ``inf`` to the table's precision);
- channels ``TF = F (a + sqrt(1 + b))`` and ``TB = B (1 + b + a^2)``, both
  O(1) over the whole quadrant, so bilinear interpolation errs relatively.

Measured bilinear error (float64 emulation of the lookup, 400k random
log-uniform ``a, b``, tests/test_gl_shaders.py::test_fb_table_accuracy), with
N = 1024, K = 2 (8 MiB as RG32F): max relative error 5.2e-6 for
``a, b <= 100``, 2.4e-5 for ``a, b <= 1000``. It grows where ``b >> a >> 1``
(both ends of a part thicker than ~1e3 and very different; up to 2e-2 at
``a ~ 500, b ~ 1e6``): there the part is opaque within its first thousandth
and only the split of its colour between front and back is affected. N = 2048
would divide the errors by ~4 at 4x the memory.
"""
from __future__ import annotations

import numpy as np

from ..core.ramp import ramp_weights

FB_N = 1024
FB_K = 2.0
_BIG = 1e12
_CACHE: dict = {}


def fb_axis(n: int = FB_N, k: float = FB_K) -> np.ndarray:
    """Optical thickness at each table coordinate ``u = i/(n-1)``."""
    u = np.arange(n) / (n - 1)
    with np.errstate(divide="ignore"):
        a = k * ((1.0 - u) ** -2 - 1.0)
    a[-1] = _BIG
    return a


def fb_table(n: int = FB_N, k: float = FB_K) -> np.ndarray:
    """(n, n, 2) float32 table, row index = ``b`` axis, column = ``a`` axis."""
    key = (n, k)
    if key not in _CACHE:
        axis = fb_axis(n, k)
        a, b = np.meshgrid(axis, axis)  # a varies along columns (x), b along rows (y)
        F, B = ramp_weights(a, b)
        table = np.stack([F * (a + np.sqrt(1.0 + b)), B * (1.0 + b + a * a)], axis=-1)
        _CACHE[key] = np.ascontiguousarray(table, dtype=np.float32)
    return _CACHE[key]


def fb_lookup(a, b, table=None, k: float = FB_K) -> tuple:
    """The GLSL lookup emulated in float64 (for tests): ``F, B`` at ``(a, b)``."""
    table = fb_table() if table is None else table
    n = table.shape[0]
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    pu = (1.0 - 1.0 / np.sqrt(1.0 + a / k)) * (n - 1)
    pv = (1.0 - 1.0 / np.sqrt(1.0 + b / k)) * (n - 1)
    cu = np.minimum(np.floor(pu), n - 2).astype(int)
    cv = np.minimum(np.floor(pv), n - 2).astype(int)
    fu, fv = (pu - cu)[..., None], (pv - cv)[..., None]
    t = table.astype(np.float64)
    top = t[cv, cu] * (1 - fu) + t[cv, cu + 1] * fu
    bottom = t[cv + 1, cu] * (1 - fu) + t[cv + 1, cu + 1] * fu
    val = top * (1 - fv) + bottom * fv
    return val[..., 0] / (a + np.sqrt(1.0 + b)), val[..., 1] / (1.0 + b + a * a)
