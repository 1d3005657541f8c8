"""Look-up tables for the GPU path: their exact values, layout and evaluators.

The GPU renderers read pre-integrated quantities from float32 textures with
bilinear filtering.  This module holds, for every table,

* the exact function it samples (float64, numpy only: ``special``, ``ramp``
  and Gauss-Legendre quadrature), used by ``addon/lut/generate.py`` to build the
  shipped ``.npy`` files and by the tests as the reference;
* the index mapping from physical arguments to texture coordinates;
* an evaluator that reproduces the GPU lookup (texel centres, clamp to edge,
  bilinear weights, optionally the 8-bit weights of hardware filtering) and
  the arithmetic a shader does around it, so that the CPU can measure the
  error the GPU will make.

Tables (``addon/lut/README.md`` gives resolutions and measured errors):

``special``  1D, 4 channels: scaled ``erfcx``, ``ierfcx``, ``dawson``,
             ``dawson1`` on ``x >= 0``; gives the shader every error-function
             value it needs (``erf``, ``erfc`` follow).
``ramp``     2D, 2 channels: ``(1+a) F(a, b)`` and ``(1+b) B(a, b)`` of
             ``bivar.core.ramp`` (approx mode, triangle bands).
``gauss``    2D, 2 channels: the Gaussian widget's decaying and rising
             integrals, a stable rewrite of the paper's ``table(P, t)``.
``sine``     2D, 1 channel: the banded-sinusoid integral for the spec's
             raised-cosine lobe.
``preintegrate_1d`` builds the per-transfer-function 3D table of the ``1d``
mode at run time.

Texture conventions: a 2D table has shape ``(height, width, channels)``; the
first argument maps to the width axis (texture ``u``), the second to the
height axis (``v``).  A grid value ``p in [0, 1]`` sits on texel centre
``(0.5 + (n - 1) p) / n``, so ``p = 0`` and ``p = 1`` are exact texels.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .ramp import ramp_weights
from .special import dawson, dawson1, erf, erfc, erfcx, ierfcx

__all__ = [
    "texcoord", "sample_1d", "sample_2d", "sample_3d",
    "SPECIAL", "RAMP", "GAUSS", "SINE",
    "special_exact", "build_special", "special_lookup",
    "ramp_coord", "ramp_inverse", "build_ramp", "ramp_lookup",
    "gauss_decay_exact", "gauss_rise_exact", "build_gauss", "gauss_lookup",
    "gaussian_segment_exact", "gaussian_segment", "gaussian_paper_params",
    "sine_exact", "sine_phase_coord", "sine_phase", "build_sine", "sine_lookup", "sine_segment_exact", "sine_segment",
    "triangle_part",
    "preintegrate_1d_exact", "preintegrate_1d", "Preint1D", "preint_1d_lookup",
]

_SQRT_PI = 1.7724538509055160273
_INV_SQRT_PI = 0.56418958354775628695
_TWO_OVER_SQRT_PI = 1.1283791670955125739
_LN_TWO_OVER_SQRT_PI = float(np.log(_TWO_OVER_SQRT_PI))
_TWO_PI = 2.0 * np.pi


# ---------------------------------------------------------------------------
# GPU texture emulation
# ---------------------------------------------------------------------------

def texcoord(p, n):
    """Normalized texture coordinate of grid value ``p in [0, 1]`` on ``n`` texels."""
    return (0.5 + (n - 1) * np.asarray(p, dtype=np.float64)) / n


def _axis(u, n, weight_bits):
    # The shader passes float32 coordinates; round them as it would.
    u = np.asarray(u, dtype=np.float32).astype(np.float64)
    x = u * n - 0.5
    i0 = np.floor(x)
    f = x - i0
    if weight_bits is not None:
        # Hardware bilinear filtering keeps only a few fractional bits
        # (8 on current NVIDIA parts).
        scale = float(2 ** weight_bits)
        f = np.round(f * scale) / scale
    i0 = i0.astype(np.int64)
    i1 = np.clip(i0 + 1, 0, n - 1)
    i0 = np.clip(i0, 0, n - 1)
    return i0, i1, f


def sample_1d(tex, u, weight_bits=None):
    """Linear lookup of a 1D texture ``(n,)`` or ``(n, c)`` at coordinate ``u``.

    Parameters
    ----------
    tex : ndarray
        Texel values (float32 as stored; computed in float64 here).
    u : array_like
        Normalized coordinates; clamp-to-edge outside ``[0, 1]``.
    weight_bits : int or None
        ``None`` for exact float weights (a shader doing its own filtering
        with ``texelFetch``), e.g. ``8`` for fixed-point hardware filtering.

    Returns
    -------
    ndarray
        Shape ``u.shape`` (+ ``(c,)`` for multi-channel textures).
    """
    t = np.asarray(tex)  # gather first, convert the few texels read
    i0, i1, f = _axis(u, t.shape[0], weight_bits)
    if t.ndim == 2:
        f = f[..., None]
    return t[i0].astype(np.float64) * (1.0 - f) + t[i1].astype(np.float64) * f


def sample_2d(tex, u, v, weight_bits=None):
    """Bilinear lookup of a 2D texture ``(h, w)`` or ``(h, w, c)``.

    ``u`` runs along the width (second axis), ``v`` along the height; texel
    centres and clamp-to-edge as on the GPU.  See :func:`sample_1d`.
    """
    t = np.asarray(tex)  # gather first, convert the few texels read
    x0, x1, fx = _axis(u, t.shape[1], weight_bits)
    y0, y1, fy = _axis(v, t.shape[0], weight_bits)
    if t.ndim == 3:
        fx = fx[..., None]
        fy = fy[..., None]

    def at(y, x):
        return t[y, x].astype(np.float64)

    top = at(y0, x0) * (1.0 - fx) + at(y0, x1) * fx
    bot = at(y1, x0) * (1.0 - fx) + at(y1, x1) * fx
    return top * (1.0 - fy) + bot * fy


def sample_3d(tex, u, v, w, weight_bits=None):
    """Trilinear lookup of a 3D texture ``(d, h, w, c)``; ``w`` runs along depth."""
    t = np.asarray(tex)  # gather first, convert the few texels read
    z0, z1, fz = _axis(w, t.shape[0], weight_bits)
    x0, x1, fx = _axis(u, t.shape[2], weight_bits)
    y0, y1, fy = _axis(v, t.shape[1], weight_bits)
    fx = fx[..., None]
    fy = fy[..., None]
    fz = fz[..., None]

    def plane(z):
        def at(y, x):
            return t[z, y, x].astype(np.float64)

        top = at(y0, x0) * (1.0 - fx) + at(y0, x1) * fx
        bot = at(y1, x0) * (1.0 - fx) + at(y1, x1) * fx
        return top * (1.0 - fy) + bot * fy

    return plane(z0) * (1.0 - fz) + plane(z1) * fz


# ---------------------------------------------------------------------------
# Table descriptions (the single source of the mapping constants)
# ---------------------------------------------------------------------------

@dataclass(frozen=True)
class TableSpec:
    """Layout of one shipped table; ``addon/lut/tables.json`` repeats it."""

    name: str
    file: str
    shape: tuple
    params: dict


SPECIAL = TableSpec("special", "special.npy", (4096, 4), {"K": 4.0})
RAMP = TableSpec("ramp", "ramp.npy", (1024, 1024, 2), {"k": 2.0})
GAUSS = TableSpec("gauss", "gauss.npy", (1024, 256, 2),
                  {"t_max": 4.0, "l_min": -22.0, "l_max": 18.0})
SINE = TableSpec("sine", "sine.npy", (512, 1024, 1),
                 {"l_min": -20.0, "l_max": 12.0, "c": 3.0})


def load_table(spec: TableSpec) -> np.ndarray:
    """A shipped table from ``addon/lut/`` (cached): what the GPU passes upload."""
    if spec.name not in _LOADED:
        from ..resources import resource_dir

        table = np.load(resource_dir("lut") / spec.file)
        if table.shape != spec.shape or table.dtype != np.float32:
            raise ValueError(f"addon/lut/{spec.file}: expected float32 {spec.shape}, found {table.dtype} {table.shape};"
                             " rebuild it with python addon/lut/generate.py")
        _LOADED[spec.name] = table
    return _LOADED[spec.name]


_LOADED: dict = {}


# ---------------------------------------------------------------------------
# Adaptive panel quadrature for the exponential integrals
# ---------------------------------------------------------------------------

_GX, _GW = np.polynomial.legendre.leggauss(8)
_GX = 0.5 * (_GX + 1.0)
_GW = 0.5 * _GW


def _density_integral(density, x0, h):
    """``int_{x0}^{x0+h} density`` (h may be negative) by 8-point GL."""
    s = np.zeros_like(x0)
    for gx, gw in zip(_GX, _GW):
        s = s + gw * density(x0 + h * gx)
    return np.abs(h) * s


def _decay_integral(kappa, x0, x_stop, density, density_max, weight=None,
                    h_first=0.05, h_cap=0.5, tol=1e-15):
    """``int`` from ``x0`` to ``x_stop`` of ``exp(-kappa G(x)) w(x) dx``.

    ``G(x) = |int_{x0}^x density|`` is accumulated panel by panel from
    positive quadrature sums, so it keeps full relative accuracy however
    close ``x`` is to ``x0`` and however large ``kappa`` is.  Panels grow
    geometrically but never let ``kappa G`` rise by more than 4 inside one,
    where 8-point Gauss-Legendre is exact to rounding; the loop stops once
    the rest cannot change the sum by ``tol`` relative.  ``w`` is a slowly
    varying factor in ``[0, 1]``.  Vectorized over all arguments.
    """
    kappa, x0, x_stop = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (kappa, x0, x_stop)))
    shape = kappa.shape
    kappa = kappa.ravel().copy()
    x = x0.ravel().copy()
    x_stop = x_stop.ravel().copy()
    sgn = np.where(x_stop >= x, 1.0, -1.0)
    total = np.zeros(x.size)
    g_acc = np.zeros(x.size)
    h = np.minimum(h_first, np.abs(x_stop - x))
    idx = np.nonzero(h > 0)[0]
    with np.errstate(divide="ignore", over="ignore", under="ignore"):
        while idx.size:
            xi, ki, si, gi = x[idx], kappa[idx], sgn[idx], g_acc[idx]
            left = np.abs(x_stop[idx] - xi)
            hi = np.minimum(h[idx], left)
            for _ in range(3):  # shrink until kappa*max(density) fits the panel
                hi = np.minimum(hi, 4.0 / np.maximum(ki * density_max(xi, xi + si * hi), 1e-300))
            step = si * hi
            acc = np.zeros(idx.size)
            for gx, gw in zip(_GX, _GW):
                xn = xi + step * gx
                gn = gi + _density_integral(density, xi, step * gx)
                term = np.exp(-ki * gn)
                if weight is not None:
                    term = term * weight(xn, idx)
                acc += gw * term
            total[idx] += hi * acc
            gi = gi + _density_integral(density, xi, step)
            xi = xi + step
            x[idx] = xi
            g_acc[idx] = gi
            h[idx] = np.minimum(2.0 * hi, h_cap)
            rest = np.exp(-ki * gi) * np.abs(x_stop[idx] - xi)
            done = (hi >= left) | (rest <= tol * total[idx])
            idx = idx[~done]
    return total.reshape(shape)


def _erf_density(x):
    return _TWO_OVER_SQRT_PI * np.exp(-x * x)


def _erf_density_max(a, b):
    # erf' peaks at 0: the maximum over [a, b] is at the point nearest 0.
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    near = np.where(lo > 0, lo, np.where(hi < 0, hi, 0.0))
    return _erf_density(near)


def _sine_density(x):
    s = np.sin(0.5 * x)
    return 2.0 * s * s  # 1 - cos x without cancellation near 0


def _sine_density_max(a, b):
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    # 1 - cos peaks at pi; elsewhere it is monotone on [0, 2 pi]
    m = np.maximum(_sine_density(lo), _sine_density(hi))
    return np.where((lo <= np.pi) & (hi >= np.pi), 2.0, m)


# ---------------------------------------------------------------------------
# special: erfcx, ierfcx, dawson, dawson1 on one 1D texture
# ---------------------------------------------------------------------------

def special_exact(x, K=SPECIAL.params["K"]):
    """The four channels of the ``special`` table at ``x >= 0`` (``inf`` allowed).

    ``(x+K) erfcx(x)``, ``(x+K)^2 ierfcx(x)``, ``dawson(x) (x^2+K^2)/x`` and
    ``dawson1(x) (x^2+K^2)^2/x^2``: each tends to a constant at 0 and at
    infinity and is smooth in ``q = x/(x+K)``.
    """
    x = np.asarray(x, dtype=np.float64)
    out = np.empty(x.shape + (4,))
    fin = np.isfinite(x)
    xf = x[fin]
    small = xf < 1e-150  # the ratios D/x, H/x^2 at their limits
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        c2 = np.where(small, K * K, dawson(xf) * ((xf * xf + K * K) / np.where(small, 1.0, xf)))
        r = np.where(small, 1.0, (xf * xf + K * K) / np.where(small, 1.0, xf))
        c3 = np.where(small, 0.5 * K ** 4, dawson1(xf) * r * r)
        out[fin] = np.stack([(xf + K) * erfcx(xf), (xf + K) ** 2 * ierfcx(xf), c2, c3], axis=-1)
    out[~fin] = [_INV_SQRT_PI, 0.5 * _INV_SQRT_PI, 0.5, 0.25]
    return out


def build_special(spec=SPECIAL):
    """The ``special`` table: ``q = x/(x+K)`` on a uniform grid in ``[0, 1]``."""
    n = spec.shape[0]
    K = spec.params["K"]
    q = np.linspace(0.0, 1.0, n)
    with np.errstate(divide="ignore"):
        x = K * q / (1.0 - q)
    x[-1] = np.inf
    return special_exact(x, K).astype(np.float32)


def _erf_series(x):
    """erf for ``|x| < 0.5`` by its Maclaurin series (what a shader does there,
    since ``1 - erfc`` loses the relative accuracy of small values)."""
    x2 = x * x
    term = x * _TWO_OVER_SQRT_PI
    total = term.copy()
    for n in range(1, 10):
        term = term * (-x2) / n
        total = total + term / (2 * n + 1)
    return total


def special_lookup(tex, x, weight_bits=None, spec=SPECIAL):
    """erf-family values from the ``special`` texture, as a shader computes them.

    Parameters
    ----------
    tex : ndarray, shape (n, 4)
    x : array_like
        Any real argument.

    Returns
    -------
    dict of ndarray
        ``erfcx``, ``ierfcx``, ``dawson``, ``dawson1``, ``erf``, ``erfc`` at
        ``x`` (negative ``x`` through the symmetry relations), and
        ``erfc_abs`` = ``erfc(|x|)`` for differences without cancellation.
    """
    K = spec.params["K"]
    x = np.asarray(x, dtype=np.float64)
    ax = np.abs(x)
    n = tex.shape[0]
    with np.errstate(invalid="ignore", divide="ignore", over="ignore", under="ignore"):
        q = np.where(np.isinf(ax), 1.0, ax / (ax + K))
        c = sample_1d(tex, texcoord(q, n), weight_bits)
        r = ax * ax + K * K
        ex = c[..., 0] / (ax + K)
        iex = c[..., 1] / ((ax + K) * (ax + K))
        daw = c[..., 2] * ax / r
        daw1 = c[..., 3] * (ax * ax) / (r * r)
        e2 = np.exp(-ax * ax)
        erfc_pos = e2 * ex
        neg = x < 0
        ex_full = np.where(neg, 2.0 / np.where(neg, e2, 1.0) - ex, ex)
        out = {
            "erfcx": ex_full,
            "ierfcx": np.where(neg, _INV_SQRT_PI + ax * ex_full, iex),
            "dawson": np.copysign(daw, x),
            "dawson1": daw1,
            "erfc": np.where(neg, 2.0 - erfc_pos, erfc_pos),
            "erfc_abs": erfc_pos,
            "erf": np.copysign(np.where(ax < 0.5, _erf_series(ax), 1.0 - erfc_pos), x),
        }
    return out


# ---------------------------------------------------------------------------
# ramp: F and B of a linear-extinction part
# ---------------------------------------------------------------------------

def ramp_coord(x, k=RAMP.params["k"]):
    """Grid value of optical thickness ``x >= 0``: ``1 - 1/sqrt(1 + x/k)``."""
    x = np.asarray(x, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return 1.0 - 1.0 / np.sqrt(1.0 + x / k)


def ramp_inverse(p, k=RAMP.params["k"]):
    """Optical thickness at grid value ``p`` (``inf`` at 1)."""
    p = np.asarray(p, dtype=np.float64)
    with np.errstate(divide="ignore"):
        return k * (1.0 / ((1.0 - p) * (1.0 - p)) - 1.0)


# The last texel of each axis stands for an optical thickness of 1e12, which
# is infinite to the table's precision (ramp_weights stays finite there).
_RAMP_FAR = 1e12


def _ramp_scales(a, b):
    """Scales that keep ``F`` and ``B`` O(1) over the whole quadrant.

    ``F ~ 1/a`` or ``sqrt(pi/2b)`` and ``B ~ 1/a^2`` or ``1/b`` far out, so the
    table stores ``F (a + sqrt(1+b))`` and ``B (1 + b + a^2)`` and bilinear
    interpolation errs relative to the value rather than absolutely.
    """
    return a + np.sqrt(1.0 + b), 1.0 + b + a * a


def build_ramp(spec=RAMP):
    """The ``ramp`` table: ``[j, i] = (F, B) * _ramp_scales`` at ``a_i`` (x) and ``b_j`` (y)."""
    h, w, _ = spec.shape
    k = spec.params["k"]
    a = ramp_inverse(np.linspace(0.0, 1.0, w), k)
    b = ramp_inverse(np.linspace(0.0, 1.0, h), k)
    a[-1] = b[-1] = _RAMP_FAR
    A, B = np.meshgrid(a, b, indexing="xy")
    f, g = ramp_weights(A, B)
    scale_f, scale_b = _ramp_scales(A, B)
    return np.stack([f * scale_f, g * scale_b], axis=-1).astype(np.float32)


def ramp_lookup(tex, a, b, weight_bits=None, spec=RAMP):
    """``(F, B)`` of :func:`bivar.core.ramp.ramp_weights` from the ``ramp`` texture.

    The shader's colour for a part is ``D (q_f F + q_b B)``; the stored values
    are scaled by :func:`_ramp_scales`, so both come back to a relative error.
    """
    h, w, _ = tex.shape
    k = spec.params["k"]
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    c = sample_2d(tex, texcoord(ramp_coord(a, k), w), texcoord(ramp_coord(b, k), h), weight_bits)
    scale_f, scale_b = _ramp_scales(a, b)
    with np.errstate(invalid="ignore"):
        return c[..., 0] / scale_f, c[..., 1] / scale_b


# ---------------------------------------------------------------------------
# gauss: the Gaussian widget (paper Section 4.2)
# ---------------------------------------------------------------------------
#
# Along a segment the Gaussian's optical depth is P (erf(t) - erf(B)) with
# t = A lambda + B.  The paper tabulates T(P, t) = int_0^t exp(-P erf x) dx
# and evaluates exp(P erf B) (T(P, E) - T(P, B)) / A, E = A D + B.  That
# product overflows for large P and the difference cancels whenever
# exp(-P erf) at the segment is far below its average over [0, B].  Both are
# removed by tabulating two integrals whose integrand never exceeds 1:
#
#   decay  Q(P, t) = int_t^inf [exp(-P (erf x - erf t)) - exp(-P erfc t)] dx
#   rise   R(P, t) = int_0^t  exp(-P (erf t - erf y)) dy            (t >= 0)
#
# For 0 <= b <= e:  int_b^e exp(-P (erf x - erf b)) dx
#                   = Q(b) - exp(-P (erf e - erf b)) Q(e) + (e - b) exp(-P erfc b)
# For b <= e <= 0 the mirror image y = -x gives
#                   = R(-b) - exp(-P (erf(-b) - erf(-e))) R(-e)
# and a segment through t = 0 is split there.  The table axes are t in
# [0, t_max] and l = ln(P erf'(t)) (the local extinction per unit t), and the
# stored values are ln(Q / Qa), ln(R / Ra) with simple asymptotic forms
#   Qa = 1 / (1 / (e^l (sqrt(pi)/2) ierfcx(t)) + e^l),   Ra = (1 - exp(-t e^l)) / e^l
# that are exact for P -> 0 and P -> inf, so that clamping l to the table
# range is exact in both directions.

def _gauss_l(P, t):
    with np.errstate(divide="ignore"):
        return np.log(P) + _LN_TWO_OVER_SQRT_PI - t * t


def _gauss_P(t, l):
    return np.exp(l - _LN_TWO_OVER_SQRT_PI + t * t)


def gauss_decay_exact(P, t):
    """``Q(P, t)``, the decaying Gaussian integral (see module comments)."""
    P, t = np.broadcast_arrays(np.asarray(P, dtype=np.float64), np.asarray(t, dtype=np.float64))
    shape = P.shape
    Pf = P.ravel()
    tf = t.ravel()

    def weight(x, idx):
        return -np.expm1(-Pf[idx] * erfc(x))

    # beyond max(t, 0) + 8 both factors of the integrand are below 1e-28
    q = _decay_integral(Pf, tf, np.maximum(tf, 0.0) + 8.0, _erf_density, _erf_density_max, weight)
    return q.reshape(shape)


def gauss_rise_exact(P, t):
    """``R(P, t) = int_0^t exp(-P (erf t - erf y)) dy`` for ``t >= 0``."""
    P, t = np.broadcast_arrays(np.asarray(P, dtype=np.float64), np.asarray(t, dtype=np.float64))
    return _decay_integral(P, t, np.zeros_like(t), _erf_density, _erf_density_max)


def _gauss_blend(t, l, ierfcx_t):
    """ln Qa and ln Ra of the module comment, at ``t >= 0``."""
    m = np.log(0.5 * _SQRT_PI * ierfcx_t)
    ln_qa = -np.logaddexp(-l - m, l)
    with np.errstate(divide="ignore", over="ignore"):
        # (1 - exp(-t e^l)) e^-l: exact for a locally constant rate
        ln_ra = np.log(-np.expm1(-t * np.exp(l))) - l
    return ln_qa, ln_ra


def build_gauss(spec=GAUSS):
    """The ``gauss`` table: ``[j, i] = (ln Q/Qa, ln R/Ra)`` at ``(t_i, l_j)``."""
    h, w, _ = spec.shape
    t = np.linspace(0.0, spec.params["t_max"], w)
    l = np.linspace(spec.params["l_min"], spec.params["l_max"], h)
    T, L = np.meshgrid(t, l, indexing="xy")
    P = _gauss_P(T, L)
    ln_qa, ln_ra = _gauss_blend(T, L, ierfcx(T))
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.log(gauss_decay_exact(P, T)) - ln_qa
        sr = np.log(gauss_rise_exact(P, T)) - ln_ra
    sr[:, 0] = 0.0  # t = 0: R and Ra both vanish like t
    return np.stack([sq, sr], axis=-1).astype(np.float32)


def gauss_lookup(tex, special_tex, P, t, weight_bits=None, spec=GAUSS):
    """``(Q, R)`` at ``(P, t)``, ``t >= 0``, as the shader reconstructs them."""
    h, w, _ = tex.shape
    P = np.asarray(P, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    l = _gauss_l(P, t)
    u = texcoord(np.clip(t / spec.params["t_max"], 0.0, 1.0), w)
    v = texcoord(np.clip((l - spec.params["l_min"]) / (spec.params["l_max"] - spec.params["l_min"]), 0.0, 1.0), h)
    s = sample_2d(tex, u, v, weight_bits)
    ix = special_lookup(special_tex, t, weight_bits)["ierfcx"]
    ln_qa, ln_ra = _gauss_blend(t, l, ix)
    with np.errstate(under="ignore"):
        return np.exp(s[..., 0] + ln_qa), np.exp(s[..., 1] + ln_ra)


def gaussian_paper_params(s_f, s_b, g_f, g_b, D, center, sigma, amax):
    """The paper's ``A``, ``B``, ``C`` and ``P`` of a Gaussian widget segment.

    Along the segment the widget's extinction is
    ``amax exp(-((A l + B)^2 + C))`` for ``l in [0, D]``.

    Parameters
    ----------
    s_f, s_b, g_f, g_b, D : array_like
        Entry/exit scalar and gradient magnitude, segment length (> 0).
    center, sigma : (2,) sequences
        ``(s0, g0)`` and ``(sigma_s, sigma_g)`` of the widget.
    amax : float
        Peak extinction (the widget's ``opacity / unit_distance``).

    Returns
    -------
    A, B, C, P : ndarray
        ``P = amax sqrt(pi)/2 exp(-C) / A`` (``inf`` where ``A = 0``).
    """
    s_f, s_b, g_f, g_b, D = (np.asarray(v, dtype=np.float64) for v in (s_f, s_b, g_f, g_b, D))
    ks = (s_b - s_f) / D
    kg = (g_b - g_f) / D
    ds = s_f - center[0]
    dg = g_f - center[1]
    ws = 0.5 / sigma[0] ** 2
    wg = 0.5 / sigma[1] ** 2
    A = np.sqrt(ks * ks * ws + kg * kg * wg)
    with np.errstate(divide="ignore", invalid="ignore"):
        B = np.where(A > 0, (ks * ds * ws + kg * dg * wg) / A, 0.0)
        C = ds * ds * ws + dg * dg * wg - B * B
        C = np.maximum(C, 0.0)  # a non-negative quantity; rounding may push it below
        P = amax * 0.5 * _SQRT_PI * np.exp(-C) / A
    return A, B, C, P


def _erf_diff_exact(b, e):
    """``erf(e) - erf(b)`` for ``b <= e`` without cancellation."""
    both_pos = b >= 0
    both_neg = e <= 0
    return np.where(both_pos, erfc(b) - erfc(e),
                    np.where(both_neg, erfc(-e) - erfc(-b), erf(e) - erf(b)))


def _erf_diff_lookup(sp_b, sp_e, b, e):
    """``erf(e) - erf(b)``, ``b <= e``, from ``special_lookup`` results."""
    cb, ce = sp_b["erfc_abs"], sp_e["erfc_abs"]
    return np.where(b >= 0, cb - ce, np.where(e <= 0, ce - cb, (1.0 - ce) + (1.0 - cb)))


# Below this A D a Gaussian segment's extinction is constant to ~1e-6 and the
# erf differences for tau cancel: it is taken as two linear-extinction halves.
_GAUSS_FLAT = 1e-3
_GL6_X, _GL6_W = np.polynomial.legendre.leggauss(6)
_GL6_X = 0.5 * (_GL6_X + 1.0)
_GL6_W = 0.5 * _GL6_W


def _two_ramps(ramp_tex, sig_f, sig_m, sig_b, D, weight_bits):
    """Colour weight and depth of a segment taken as two linear-extinction halves."""
    h = 0.5 * D
    f1, b1 = ramp_lookup(ramp_tex, sig_f * h, sig_m * h, weight_bits)
    f2, b2 = ramp_lookup(ramp_tex, sig_m * h, sig_b * h, weight_bits)
    tau1 = 0.5 * h * (sig_f + sig_m)
    tau2 = 0.5 * h * (sig_m + sig_b)
    return h * (f1 + b1) + np.exp(-tau1) * h * (f2 + b2), tau1 + tau2


def gaussian_segment_exact(peak, A, B, D):
    """Exact colour weight and optical depth of a Gaussian widget segment.

    Parameters
    ----------
    peak : array_like
        ``amax exp(-C)``, the largest extinction on the segment's line.
    A, B, D : array_like
        From :func:`gaussian_paper_params`; ``A >= 0``, length ``D > 0``.

    Returns
    -------
    W, tau : ndarray
        ``W = int_0^D exp(-int_0^l sigma) dl`` (colour = emission * W for the
        constant emission of the spec's "paper" model) and ``tau``; by
        adaptive quadrature in ``t = A l + B`` (directly in ``l`` where
        ``A = 0``).
    """
    peak, A, B, D = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (peak, A, B, D)))
    E = B + A * D
    pos = A > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        P = np.where(pos, peak * 0.5 * _SQRT_PI / np.where(pos, A, 1.0), 0.0)
    k = _decay_integral(P, B, E, _erf_density, _erf_density_max, h_first=0.05)
    with np.errstate(divide="ignore", invalid="ignore"):
        W = np.where(pos, k / np.where(pos, A, 1.0), 0.0)
        tau = P * _erf_diff_exact(B, E)
    # A = 0: constant extinction peak exp(-B^2) along the segment
    sig = peak * np.exp(-B * B)
    with np.errstate(divide="ignore", invalid="ignore"):
        W0 = np.where(sig * D > 0, -np.expm1(-sig * D) / np.where(sig > 0, sig, 1.0), D)
    return np.where(pos, W, W0), np.where(pos, tau, sig * D)


def gaussian_segment(tex, special_tex, ramp_tex, peak, A, B, D, weight_bits=None):
    """Colour weight and optical depth of a Gaussian segment from the tables.

    The paper's evaluation ``exp(P erf B) (table(P, AD+B) - table(P, B)) / A``
    rewritten with the ``gauss`` table (module comments) so that nothing
    overflows and no large terms cancel.  Optically thin segments, whose
    integrand is smooth enough (see the code), are summed directly by
    6-point Gauss-Legendre quadrature with ``erf`` from the ``special``
    table instead, because there the table form subtracts nearly equal
    numbers (``Q(B) ~ exp(-tau) Q(E)``).  Segments with ``A D < 1e-3``
    (nearly constant extinction, including ``A = 0``) are two
    linear-extinction halves from the ``ramp`` table.

    Parameters
    ----------
    tex, special_tex, ramp_tex : ndarray
        The ``gauss``, ``special`` and ``ramp`` textures.
    peak, A, B, D : array_like
        As in :func:`gaussian_segment_exact`.
    weight_bits : int or None
        See :func:`sample_1d`.

    Returns
    -------
    W, tau : ndarray
        As the GPU computes them (see :func:`gaussian_segment_exact`).
    """
    peak, A, B, D = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (peak, A, B, D)))
    E = B + A * D
    ad = A * D
    with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
        P = peak * 0.5 * _SQRT_PI / A
        sp_b = special_lookup(special_tex, B, weight_bits)
        sp_e = special_lookup(special_tex, E, weight_bits)
        tau = P * _erf_diff_lookup(sp_b, sp_e, B, E)
        # --- table form ---------------------------------------------------
        # decaying part [max(B, 0), E] (empty if E <= 0)
        b0 = np.maximum(B, 0.0)
        e0 = np.maximum(E, 0.0)
        cb0 = special_lookup(special_tex, b0, weight_bits)["erfc_abs"]
        ce0 = special_lookup(special_tex, e0, weight_bits)["erfc_abs"]
        q_b, _ = gauss_lookup(tex, special_tex, P, b0, weight_bits)
        q_e, _ = gauss_lookup(tex, special_tex, P, e0, weight_bits)
        k_pos = q_b - np.exp(-P * (cb0 - ce0)) * q_e + (e0 - b0) * np.exp(-P * cb0)
        k_pos = np.where(E > 0, np.maximum(k_pos, 0.0), 0.0)
        # rising part [B, min(E, 0)], mirrored onto [-min(E, 0), -B]
        nb = np.maximum(-B, 0.0)
        ne = np.maximum(-E, 0.0)
        _, r_b = gauss_lookup(tex, special_tex, P, nb, weight_bits)
        _, r_e = gauss_lookup(tex, special_tex, P, ne, weight_bits)
        cnb = special_lookup(special_tex, nb, weight_bits)["erfc_abs"]
        cne = special_lookup(special_tex, ne, weight_bits)["erfc_abs"]
        k_neg = r_b - np.exp(-P * (cne - cnb)) * np.where(ne > 0, r_e, 0.0)
        k_neg = np.where(B < 0, np.maximum(k_neg, 0.0), 0.0)
        # the decaying part lies behind the rising one: attenuate it by the
        # rising part's depth P (erf 0 - erf B)
        k = k_neg + np.exp(-np.where(B < 0, P * (1.0 - cnb), 0.0)) * k_pos
        W = k / A
        # --- thin segments: direct quadrature ------------------------------
        # Quadrature needs a smooth integrand: the depth may grow by at most
        # 4 at the steepest point, and the span must be short on the scale
        # 1/(1 + 2|t|) of erf's shape unless the segment is very thin.
        near = np.where(B > 0, B, np.where(E < 0, E, 0.0))
        steep = P * _TWO_OVER_SQRT_PI * np.exp(-near * near) * ad
        shape = ad * (1.0 + 2.0 * np.maximum(np.abs(B), np.abs(E)))
        thin = (steep <= 4.0) & ((shape <= 2.0) | (steep <= 0.05))
        acc = np.zeros_like(W)
        for x, w in zip(_GL6_X, _GL6_W):
            t = B + ad * x
            sp_t = special_lookup(special_tex, t, weight_bits)
            acc += w * np.exp(-P * _erf_diff_lookup(sp_b, sp_t, B, t))
        W = np.where(thin, D * acc, W)
        # --- nearly constant extinction -------------------------------------
        flat = ~(ad >= _GAUSS_FLAT) | ~np.isfinite(W) | ~np.isfinite(tau)
        w_ramp, tau_ramp = _two_ramps(ramp_tex, peak * np.exp(-B * B),
                                      peak * np.exp(-(0.5 * (B + E)) ** 2),
                                      peak * np.exp(-E * E), D, weight_bits)
        W = np.where(flat, w_ramp, W)
        tau = np.where(flat, tau_ramp, tau)
    return W, tau


# ---------------------------------------------------------------------------
# sine: raised-cosine bands (the spec's sine_bands; paper Section 4.4)
# ---------------------------------------------------------------------------
#
# Inside one lobe the spec's profile is opacity * (1 - cos th) / 2 with the
# lobe phase th in [0, 2 pi] (th = pi at the peak).  Along a ray th grows at
# the rate w = pi |ds/dl| / h, so the optical depth from th0 is
# k (G(th) - G(th0)) with G(th) = th - sin th and k = sigma_max / (2 w).
# The paper's sinusoid has no constant term and leads to int exp(k cos);
# the spec's lobe needs this cycloid form instead.  The table holds
#   S(k, th) = int_th^{2 pi} exp(-k (G(x) - G(th))) dx
# (integrand <= 1, nothing overflows) and a segment is
#   int_th0^th1 exp(-k (G - G(th0))) = S(th0) - exp(-k (G(th1) - G(th0))) S(th1).
# Axes: th in [0, 2 pi], l = ln k; stored ln(S / Sa) with
#   1/Sa = 1/(2 pi - th) + k (1 - cos th) + c3 k^(1/3),
# whose terms are the k -> 0 limit, the k -> inf limit inside the lobe and the
# k -> inf limit at th = 0 (c3 = 1/(Gamma(4/3) 6^(1/3))).

_SINE_C3 = 0.61627061839566  # 1 / (Gamma(4/3) 6^(1/3))


def sine_exact(k, th):
    """``S(k, th)`` of the sine table (see module comments)."""
    k, th = np.broadcast_arrays(np.asarray(k, dtype=np.float64), np.asarray(th, dtype=np.float64))
    return _decay_integral(k, th, np.full_like(th, _TWO_PI), _sine_density, _sine_density_max,
                           h_first=0.1)


def _sine_ln_blend(k, th):
    rest = _TWO_PI - th
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        # the last term is c3 k^(1/3) for large k and O(k) for small k, so
        # that S/Sa -> 1 in both limits
        inv = 1.0 / rest + k * _sine_density(th) + _SINE_C3 * k / (1.0 + k) ** (2.0 / 3.0)
        return -np.log(inv)


def sine_phase_coord(th, c=None):
    """Grid value ``v in [0, 1]`` of lobe phase ``th in [0, 2 pi]``.

    ``th = pi (1 + tanh(c (2v - 1)) / tanh(c))``: texels crowd towards both
    lobe edges, roughly uniformly in ``ln th`` (and ``ln(2 pi - th)``), where
    the integral has boundary layers of width ``k^(-1/3)``.
    """
    c = SINE.params["c"] if c is None else c
    th = np.clip(np.asarray(th, dtype=np.float64), 0.0, _TWO_PI)
    tc = np.tanh(c)
    r = th / np.pi
    # artanh((r - 1) tanh c) written so that neither end cancels
    return 0.5 + np.log(((1.0 - tc) + r * tc) / ((1.0 + tc) - r * tc)) / (4.0 * c)


def sine_phase(v, c=None):
    """Lobe phase at grid value ``v`` (inverse of :func:`sine_phase_coord`)."""
    c = SINE.params["c"] if c is None else c
    v = np.asarray(v, dtype=np.float64)
    return np.pi * (1.0 + np.tanh(c * (2.0 * v - 1.0)) / np.tanh(c))


def build_sine(spec=SINE):
    """The ``sine`` table: ``[j, i] = ln(S / Sa)`` at ``(th(v_i), l_j)``."""
    h, w, _ = spec.shape
    th = sine_phase(np.linspace(0.0, 1.0, w))
    th[0] = 0.0
    th[-1] = _TWO_PI
    l = np.linspace(spec.params["l_min"], spec.params["l_max"], h)
    TH, L = np.meshgrid(th, l, indexing="xy")
    K = np.exp(L)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.log(sine_exact(K, TH)) - _sine_ln_blend(K, TH)
    s[:, -1] = 0.0  # th = 2 pi: S and Sa both vanish like 2 pi - th
    return s[..., None].astype(np.float32)


def sine_lookup(tex, k, th, weight_bits=None, spec=SINE):
    """``S(k, th)`` reconstructed from the ``sine`` texture."""
    h, w, _ = tex.shape
    k = np.asarray(k, dtype=np.float64)
    th = np.asarray(th, dtype=np.float64)
    with np.errstate(divide="ignore"):
        l = np.log(k)
    u = texcoord(sine_phase_coord(th), w)
    v = texcoord(np.clip((l - spec.params["l_min"]) / (spec.params["l_max"] - spec.params["l_min"]), 0.0, 1.0), h)
    s = sample_2d(tex, u, v, weight_bits)[..., 0]
    with np.errstate(under="ignore"):
        return np.exp(s + _sine_ln_blend(k, th))


def _cycloid_diff(th0, th1):
    """``G(th1) - G(th0)`` for ``th0 <= th1`` (``G = th - sin th``), stable."""
    h = th1 - th0
    s = np.sin(0.5 * h)
    # h - sin h with a series where the subtraction would cancel
    h_minus_sin = np.where(h < 0.1, h ** 3 / 6 * (1 - h * h / 20 * (1 - h * h / 42)), h - np.sin(h))
    return h_minus_sin + _sine_density(th0) * np.sin(h) + 2.0 * np.sin(th0) * s * s


def sine_segment_exact(sigma_max, omega, th0, D):
    """Exact colour weight and optical depth of a raised-cosine lobe piece.

    Parameters
    ----------
    sigma_max : array_like
        Peak extinction ``opacity / unit_distance``.
    omega : array_like
        Phase rate ``d th / d l >= 0`` along the ray (``pi |ds/dl| / h``).
    th0 : array_like
        Lobe phase at the piece's front, in ``[0, 2 pi]``.
    D : array_like
        Piece length; ``th0 + omega D`` must not pass ``2 pi``.

    Returns
    -------
    W, tau : ndarray
        Colour weight (colour = emission * W) and optical depth.
    """
    sigma_max, omega, th0, D = np.broadcast_arrays(
        *(np.asarray(v, dtype=np.float64) for v in (sigma_max, omega, th0, D)))
    th1 = th0 + omega * D
    pos = omega > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(pos, sigma_max / (2.0 * np.where(pos, omega, 1.0)), 0.0)
        integral = _decay_integral(k, th0, th1, _sine_density, _sine_density_max, h_first=0.1)
        W = np.where(pos, integral / np.where(pos, omega, 1.0), 0.0)
    tau = k * _cycloid_diff(th0, th1)
    sig = 0.5 * sigma_max * _sine_density(th0)  # omega = 0: constant extinction
    with np.errstate(divide="ignore", invalid="ignore"):
        W0 = np.where(sig * D > 0, -np.expm1(-sig * D) / np.where(sig > 0, sig, 1.0), D)
    return np.where(pos, W, W0), np.where(pos, tau, sig * D)


def sine_segment(tex, sigma_max, omega, th0, D, weight_bits=None):
    """Colour weight and optical depth of a lobe piece from the ``sine`` table.

    ``S(th0) - exp(-tau) S(th1)`` from the table; optically thin pieces
    (``tau <= 4``) spanning at most ``pi`` of phase are summed directly by
    6-point Gauss-Legendre quadrature of the exact integrand instead (the
    table form subtracts nearly equal numbers there), and ``omega = 0`` is
    the constant-extinction closed form.  Arguments as
    :func:`sine_segment_exact`.
    """
    sigma_max, omega, th0, D = np.broadcast_arrays(
        *(np.asarray(v, dtype=np.float64) for v in (sigma_max, omega, th0, D)))
    span = omega * D
    th1 = th0 + span
    with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
        k = sigma_max / (2.0 * omega)
        tau = k * _cycloid_diff(th0, th1)
        s0 = sine_lookup(tex, k, th0, weight_bits)
        s1 = sine_lookup(tex, k, th1, weight_bits)
        W = np.maximum(s0 - np.exp(-tau) * s1, 0.0) / omega
        thin = (tau <= 4.0) & (span <= np.pi)
        acc = np.zeros_like(W)
        for x, w in zip(_GL6_X, _GL6_W):
            acc += w * np.exp(-k * _cycloid_diff(th0, th0 + span * x))
        W = np.where(thin, D * acc, W)
        sig = 0.5 * sigma_max * _sine_density(th0)
        w0 = np.where(sig * D > 0, -np.expm1(-sig * D) / sig, D)
        flat = ~(omega > 0)
        W = np.where(flat, w0, W)
        tau = np.where(flat, sig * D, tau)
    return W, tau


def triangle_part(ramp_tex, sigma_f, sigma_b, length, weight_bits=None):
    """Colour weights of one linear piece of a triangle band from the ``ramp`` table.

    A triangle band's extinction is linear in ``s`` between a band edge and
    its peak, hence linear along the ray between those crossings, so the
    paper's increasing (erf) and decreasing (exp(+alpha x^2), i.e. Dawson)
    integrals are exactly the two regimes of ``F``/``B``.  Split the segment
    at peaks and band edges and call this per piece.

    Returns
    -------
    wf, wb, tau : ndarray
        ``C = wf q_f + wb q_b`` (emission at the piece's ends; for the
        spec's "paper" emission ``q_f = q_b`` and ``C = q (wf + wb)``).
    """
    sigma_f = np.asarray(sigma_f, dtype=np.float64)
    sigma_b = np.asarray(sigma_b, dtype=np.float64)
    length = np.asarray(length, dtype=np.float64)
    f, g = ramp_lookup(ramp_tex, sigma_f * length, sigma_b * length, weight_bits)
    return length * f, length * g, 0.5 * length * (sigma_f + sigma_b)


# ---------------------------------------------------------------------------
# 1D pre-integration [Engel, Kraus, Ertl 2001] for the `1d` mode
# ---------------------------------------------------------------------------

def _tf_eval(knots, rgba, s):
    """Piecewise-linear RGBA at ``s`` (clamped at the ends)."""
    return np.stack([np.interp(s, knots, rgba[:, c]) for c in range(4)], axis=-1)


def preintegrate_1d_exact(knots_s, rgba, unit_distance, s_f, s_b, D):
    """Exact colour and opacity of segments through a piecewise-linear 1D TF.

    ``rgba`` is linear in ``s`` between knots, ``sigma = a(s)/u`` and
    ``q = rgb(s) a(s)/u``.  Each knot interval the segment crosses is a part
    with linear extinction; its colour integral is exactly
    ``rgb_0 (1 - I0) + rgb_1 (I0 - exp(-tau))`` with ``I0 = F + B`` of
    :func:`bivar.core.ramp.ramp_weights` (integration by parts, because
    ``q e^-tau = -rgb d(e^-tau)/dl``), and the parts are composited front to
    back.

    Parameters
    ----------
    knots_s : (m,) strictly increasing
    rgba : (m, 4)
    unit_distance : float
    s_f, s_b, D : array_like
        Entry and exit scalar and segment length, broadcast together.

    Returns
    -------
    ndarray, shape (..., 4)
        Premultiplied RGB colour and opacity ``alpha = 1 - exp(-tau)``.
    """
    knots = np.asarray(knots_s, dtype=np.float64)
    rgba = np.asarray(rgba, dtype=np.float64)
    s_f, s_b, D = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (s_f, s_b, D)))
    shape = s_f.shape
    sf, sb, d = s_f.ravel(), s_b.ravel(), D.ravel()
    n = sf.size
    bounds = np.concatenate([[-np.inf], knots, [np.inf]])
    rising = sb >= sf
    ds = sb - sf
    flat = ds == 0
    colour = np.zeros((n, 3))
    tau_total = np.zeros(n)
    # The fraction [x0, x1] of each segment inside each knot interval
    order = range(len(bounds) - 1)
    parts = []
    for j in order:
        lo, hi = bounds[j], bounds[j + 1]
        with np.errstate(invalid="ignore", divide="ignore"):
            x_lo = np.where(flat, np.where((sf >= lo) & (sf < hi), 0.0, np.inf), (lo - sf) / ds)
            x_hi = np.where(flat, np.where((sf >= lo) & (sf < hi), 1.0, np.inf), (hi - sf) / ds)
        x0 = np.clip(np.minimum(x_lo, x_hi), 0.0, 1.0)
        x1 = np.clip(np.maximum(x_lo, x_hi), 0.0, 1.0)
        x0 = np.where(np.isnan(x0), 0.0, x0)
        x1 = np.where(np.isnan(x1), 0.0, x1)
        parts.append((x0, x1))
    # Parts are visited front to back: intervals ascending for rising s,
    # descending for falling s.
    seq_up = list(order)
    seq_down = seq_up[::-1]
    for direction, seq in ((True, seq_up), (False, seq_down)):
        sel = np.nonzero(rising == direction)[0]
        if sel.size == 0:
            continue
        tau_acc = np.zeros(sel.size)
        col = np.zeros((sel.size, 3))
        for j in seq:
            x0, x1 = parts[j][0][sel], parts[j][1][sel]
            m = x1 > x0
            if not np.any(m):
                continue
            ii = np.nonzero(m)[0]
            s0 = sf[sel][ii] + ds[sel][ii] * x0[ii]
            s1 = sf[sel][ii] + ds[sel][ii] * x1[ii]
            v0 = _tf_eval(knots, rgba, s0)
            v1 = _tf_eval(knots, rgba, s1)
            length = d[sel][ii] * (x1[ii] - x0[ii])
            a = v0[:, 3] / unit_distance * length
            b = v1[:, 3] / unit_distance * length
            f, g = ramp_weights(a, b)
            i0 = f + g
            tau = 0.5 * (a + b)
            e1 = np.exp(-tau)
            c = v0[:, :3] * (1.0 - i0)[:, None] + v1[:, :3] * (i0 - e1)[:, None]
            col[ii] += np.exp(-tau_acc[ii])[:, None] * c
            tau_acc[ii] += tau
        colour[sel] = col
        tau_total[sel] = tau_acc
    out = np.concatenate([colour, -np.expm1(-tau_total)[:, None]], axis=1)
    return out.reshape(shape + (4,))


@dataclass(frozen=True)
class Preint1D:
    """A 3D pre-integration table and its index mapping.

    ``table[k, j, i]`` holds RGBA for ``s_f = s_min + i ds``,
    ``s_b = s_min + j ds`` and ``D = k d_max / (n_d - 1)``; texture
    coordinates are ``texcoord((s - s_min)/(s_max - s_min), n_s)`` and
    ``texcoord(D / d_max, n_d)``, clamped to edge (segments longer than
    ``d_max`` read the ``d_max`` layer).
    """

    table: np.ndarray
    s_min: float
    s_max: float
    d_max: float


def preintegrate_1d(knots_s, rgba, unit_distance=1.0, resolution=(128, 32), d_max=1.0, s_range=None):
    """Build the 3D pre-integration table of a 1D transfer function.

    Parameters
    ----------
    knots_s, rgba : array_like
        The ``transfer1d`` knots and their RGBA (alpha = extinction per
        ``unit_distance``).
    unit_distance : float
    resolution : (int, int)
        Texels along each scalar axis and along the length axis.
    d_max : float
        Longest segment the table covers (e.g. the mesh's longest edge).
    s_range : (float, float) or None
        Scalar range of the axes; default the knot range.

    Returns
    -------
    Preint1D
        float32 table of shape ``(n_d, n_s, n_s, 4)`` and its mapping.

    Notes
    -----
    A 3D table over ``(s_f, s_b, D)`` is used rather than the 2D table for a
    fixed length with opacity correction, because that rescaling is exact
    only for constant ``s`` along the segment.
    """
    knots = np.asarray(knots_s, dtype=np.float64)
    n_s, n_d = resolution
    s_min, s_max = (float(knots[0]), float(knots[-1])) if s_range is None else map(float, s_range)
    s = np.linspace(s_min, s_max, n_s)
    dd = np.linspace(0.0, d_max, n_d)
    Dg, Sb, Sf = np.meshgrid(dd, s, s, indexing="ij")
    tab = preintegrate_1d_exact(knots, rgba, unit_distance, Sf, Sb, Dg)
    return Preint1D(tab.astype(np.float32), s_min, s_max, float(d_max))


def preint_1d_lookup(pre, s_f, s_b, D, weight_bits=None):
    """RGBA of segments from a :class:`Preint1D` table (trilinear, as on the GPU)."""
    n_d, n_s = pre.table.shape[0], pre.table.shape[1]
    span = pre.s_max - pre.s_min
    u = texcoord(np.clip((np.asarray(s_f, dtype=np.float64) - pre.s_min) / span, 0, 1), n_s)
    v = texcoord(np.clip((np.asarray(s_b, dtype=np.float64) - pre.s_min) / span, 0, 1), n_s)
    w = texcoord(np.clip(np.asarray(D, dtype=np.float64) / pre.d_max, 0, 1), n_d)
    return sample_3d(pre.table, u, v, w, weight_bits)
