"""Exact pre-integration of a ray part with linear extinction and emission.

A part of length ``D`` whose extinction goes linearly from ``sigma_f`` to
``sigma_b`` and whose emission goes linearly from ``q_f`` to ``q_b`` (the
paper's Eq. 2-3, pre-classification mode) has

``tau = D (sigma_f + sigma_b) / 2`` and ``C = D (q_f F(a, b) + q_b B(a, b))``

with the optical thicknesses ``a = sigma_f D``, ``b = sigma_b D`` and, writing
``phi(x) = a x + (b - a) x^2 / 2`` for the optical depth reached at the
fraction ``x`` of the part,

``F(a, b) = int_0^1 (1 - x) exp(-phi(x)) dx``,
``B(a, b) = int_0^1 x exp(-phi(x)) dx``.

Scaling the part to unit length shows that ``F`` and ``B`` depend on ``a`` and
``b`` only, so a 2D table over ``(a, b)`` replaces the paper's 3D table over
``(alpha_f, alpha_b, D)``.

Evaluation
----------
The closed forms cancel badly in parts of the ``(a, b)`` quadrant, so four
regimes are used (``c = b - a``):

1. ``max(a, b) <= 4``: the integrand is an entire function with a tame
   exponent, and 16-point Gauss-Legendre quadrature is exact to rounding.
2. ``max(a, b) > 4`` and ``|c| <= 2.5e-4``: expansion in powers of ``c``
   around the exponential case, four terms, whose coefficients are the
   moments ``int_0^1 x^k exp(-a x) dx``.
3. ``c > 0``: completing the square gives Gaussian integrals written with
   ``erfcx`` and ``ierfcx`` (no overflow: every exponential factor is
   ``exp(-(a + b)/2) <= 1``).
4. ``c < 0``: the square has the other sign, and Dawson's integral and its
   repeated integral take the place of ``erfcx`` and ``ierfcx``.

In regimes 3 and 4 the only subtraction of similar numbers happens when
``exp(-(a + b)/2)`` is close to 1 *and* ``c`` is small, which is exactly what
regimes 1 and 2 remove.  The tests (tests/core/test_ramp.py) compare with mpmath
quadrature; the largest relative error found is stated in addon/lut/README.md.
"""
from __future__ import annotations

import numpy as np

from .special import dawson, dawson1, erfcx, ierfcx

__all__ = ["ramp_weights", "segment_weights"]

_SQRT_PI = 1.7724538509055160273
_HALF_SQRT_PI = 0.88622692545275801365

# Below this max(a, b) the quadrature of regime 1 is used.
_QUAD_MAX = 4.0
# Below this |b - a| (and above _QUAD_MAX) the series of regime 2 is used; the
# fifth term would be (|c|/2)^4/24 <= 1e-17 relative.
_SERIES_DC = 2.5e-4

_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


def _quadrature(a, b):
    f = np.zeros_like(a)
    g = np.zeros_like(a)
    for x, w in zip(_GL_X, _GL_W):
        # phi(x) written with non-negative terms only
        e = w * np.exp(-(a * (x * (1.0 - 0.5 * x)) + b * (0.5 * x * x)))
        f += (1.0 - x) * e
        g += x * e
    return f, g


def _moments(a, kmax):
    """``M_k(a) = int_0^1 x^k exp(-a x) dx`` for ``k = 0..kmax``, ``a >= 3.9``.

    From ``M_k = k!/a^(k+1) (1 - exp(-a) sum_{j<=k} a^j/j!)``; for ``a`` this
    large the bracket stays away from 0 for the low ``k`` that matter.
    """
    poisson = np.exp(-a)  # exp(-a) a^j / j!, built up so nothing overflows
    tail = np.zeros_like(a)  # exp(-a) sum_{j<=k} a^j / j!
    fact_over_pow = 1.0 / a  # k!/a^(k+1)
    out = []
    for k in range(kmax + 1):
        tail = tail + poisson
        out.append(fact_over_pow * (1.0 - tail))
        poisson = poisson * (a / (k + 1))
        fact_over_pow = fact_over_pow * ((k + 1) / a)
    return out


def _series(a, b):
    c = b - a
    m = _moments(a, 7)
    # F's leading term int (1-x) exp(-a x) in a form without cancellation
    f = ((a - 1.0 + np.exp(-a)) / a) / a
    g = m[1].copy()
    coef = np.ones_like(a)
    for n in range(1, 4):
        coef = coef * (-0.5 * c) / n
        f = f + coef * (m[2 * n] - m[2 * n + 1])
        g = g + coef * m[2 * n + 1]
    return f, g


def _rising(a, b):
    """Regime 3, ``b > a``: Gaussian integrals via erfcx / ierfcx."""
    s = np.sqrt(0.5 * (b - a))
    u0 = a / (2.0 * s)
    u1 = b / (2.0 * s)
    e1 = np.exp(-0.5 * (a + b))
    x1 = erfcx(u1)
    i0 = (_HALF_SQRT_PI / s) * (erfcx(u0) - e1 * x1)
    i1 = (_HALF_SQRT_PI / (s * s)) * (ierfcx(u0) - e1 * (ierfcx(u1) + s * x1))
    return i0 - i1, i1


def _falling(a, b):
    """Regime 4, ``b < a``: the same integrals via Dawson's integral."""
    s = np.sqrt(0.5 * (a - b))
    v0 = a / (2.0 * s)
    v1 = b / (2.0 * s)
    e1 = np.exp(-0.5 * (a + b))
    d1 = dawson(v1)
    i0 = (dawson(v0) - e1 * d1) / s
    i1 = (dawson1(v0) - e1 * (dawson1(v1) + s * d1)) / (s * s)
    return i0 - i1, i1


def ramp_weights(a, b):
    """Colour weights of a unit-length part with linearly varying extinction.

    Parameters
    ----------
    a, b : array_like
        Optical thickness of the part at its front and back end, i.e.
        ``sigma_f * D`` and ``sigma_b * D``; ``>= 0`` (``inf`` allowed),
        broadcast together.

    Returns
    -------
    F, B : ndarray
        ``F = int_0^1 (1 - x) exp(-phi(x)) dx`` and
        ``B = int_0^1 x exp(-phi(x)) dx`` with
        ``phi(x) = a x + (b - a) x^2 / 2``.  The part's colour is
        ``D (q_f F + q_b B)``.  ``F = B = 1/2`` at ``a = b = 0``; both are 0
        where ``a`` or ``b`` is infinite, and nan where an input is negative
        or nan.  Relative accuracy is a few ulps for ``a, b <= 1e150``.

    Notes
    -----
    ``a F + b B = 1 - exp(-(a + b)/2)`` (the part's opacity) holds exactly
    for the true values, a handy check.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a, b = np.broadcast_arrays(a, b)
    shape = a.shape
    a = a.ravel()
    b = b.ravel()
    f = np.full(a.shape, np.nan)
    g = np.full(a.shape, np.nan)
    valid = (a >= 0) & (b >= 0)  # False for nan
    infinite = valid & (np.isinf(a) | np.isinf(b))
    f[infinite] = 0.0
    g[infinite] = 0.0
    ok = valid & ~infinite
    with np.errstate(invalid="ignore"):
        hi = np.maximum(a, b)
        c = b - a
    regimes = [
        (ok & (hi <= _QUAD_MAX), _quadrature),
        (ok & (hi > _QUAD_MAX) & (np.abs(c) <= _SERIES_DC), _series),
        (ok & (hi > _QUAD_MAX) & (c > _SERIES_DC), _rising),
        (ok & (hi > _QUAD_MAX) & (c < -_SERIES_DC), _falling),
    ]
    with np.errstate(under="ignore"):
        for mask, fn in regimes:
            if np.any(mask):
                f[mask], g[mask] = fn(a[mask], b[mask])
    return f.reshape(shape), g.reshape(shape)


def segment_weights(sigma_f, sigma_b, length):
    """Weights and optical depth of a part of any length.

    Parameters
    ----------
    sigma_f, sigma_b : array_like
        Extinction coefficients (per unit length) at the part's two ends.
    length : array_like
        The part's length ``D >= 0``.

    Returns
    -------
    wf, wb, tau : ndarray
        ``C = wf q_f + wb q_b`` for emissions ``q_f, q_b`` at the two ends,
        and ``tau = D (sigma_f + sigma_b) / 2``, so ``alpha = 1 - exp(-tau)``.
    """
    sigma_f = np.asarray(sigma_f, dtype=np.float64)
    sigma_b = np.asarray(sigma_b, dtype=np.float64)
    length = np.asarray(length, dtype=np.float64)
    f, g = ramp_weights(sigma_f * length, sigma_b * length)
    return length * f, length * g, 0.5 * length * (sigma_f + sigma_b)
