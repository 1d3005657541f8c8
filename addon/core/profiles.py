"""Closed-form opacity profiles of one widget along pieces of segments.

On a piece ``[t0, t1]`` of a segment (``s`` and ``g`` linear in ``t``, no region
or band boundary inside), a widget's opacity ``a(t)`` is one of four forms. Each
profile holds one row of parameters per piece and gives ``a(t)`` and its exact
integral; ``idx`` picks rows, so quadrature can evaluate many points of many
pieces at once.
"""
from __future__ import annotations

import numpy as np

from .special import erf, erfcx

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(16)
_SQRT_PI_2 = 0.5 * np.sqrt(np.pi)


def _rows(array, idx):
    return array if idx is None else array[idx]


class ConstantProfile:
    """``a(t) = a`` (box widgets)."""

    is_linear = True

    def __init__(self, a):
        self.a = np.asarray(a, float)
        self.positive = self.a > 0

    def value(self, t, idx=None):
        return _rows(self.a, idx) + 0.0 * t

    def integral(self, ta, tb, idx=None):
        return _rows(self.a, idx) * (tb - ta)


class LinearProfile:
    """``a(t) = a0 + a1 t`` (triangle bands: one flank of one band)."""

    is_linear = True

    def __init__(self, a0, a1, inside):
        self.a0, self.a1 = np.asarray(a0, float), np.asarray(a1, float)
        self.positive = np.asarray(inside, bool) & ((self.a0 != 0) | (self.a1 != 0))

    def value(self, t, idx=None):
        # Rounding can push the line a hair below zero at a band edge.
        return np.maximum(_rows(self.a0, idx) + _rows(self.a1, idx) * t, 0.0)

    def integral(self, ta, tb, idx=None):
        return 0.5 * (self.value(ta, idx) + self.value(tb, idx)) * (tb - ta)


class CosineProfile:
    """``a(t) = scale (1 + cos(w t + phi)) / 2`` (sine bands: one band)."""

    is_linear = False

    def __init__(self, scale, w, phi, inside):
        self.scale, self.w, self.phi = (np.asarray(x, float) for x in (scale, w, phi))
        self.positive = np.asarray(inside, bool) & (self.scale > 0)

    def value(self, t, idx=None):
        return 0.5 * _rows(self.scale, idx) * (1.0 + np.cos(_rows(self.w, idx) * t + _rows(self.phi, idx)))

    def integral(self, ta, tb, idx=None):
        w, phi = _rows(self.w, idx), _rows(self.phi, idx)
        length = tb - ta
        # (sin(w tb + phi) - sin(w ta + phi)) / w, written so that w -> 0 is exact.
        oscillation = length * np.cos(w * 0.5 * (ta + tb) + phi) * np.sinc(w * length / (2 * np.pi))
        return 0.5 * _rows(self.scale, idx) * (length + oscillation)


class GaussianProfile:
    """``a(t) = opacity exp(-((us t + vs)^2 + (ug t + vg)^2) / 2)`` (Gaussian widgets).

    ``us = ds/sigma_s``, ``vs = (s0 - center_s)/sigma_s`` and likewise for g.
    Written as ``exp(-(x^2) - c)`` with ``x = A t + B``; ``c`` comes from
    Lagrange's identity so it is never a difference of large numbers.
    """

    is_linear = False

    def __init__(self, opacity, us, vs, ug, vg):
        self.opacity = float(opacity)
        self.us, self.vs, self.ug, self.vg = np.broadcast_arrays(*(np.asarray(x, float) for x in (us, vs, ug, vg)))
        speed2 = self.us ** 2 + self.ug ** 2
        self.A = np.sqrt(0.5 * speed2)
        safe = np.where(speed2 > 0, speed2, 1.0)
        self.B = np.where(speed2 > 0, (self.us * self.vs + self.ug * self.vg) / np.sqrt(2 * safe), 0.0)
        self.c = np.where(speed2 > 0, (self.us * self.vg - self.ug * self.vs) ** 2 / (2 * safe),
                          0.5 * (self.vs ** 2 + self.vg ** 2))
        self.positive = np.full(self.A.shape, self.opacity > 0)

    def exponent(self, t, idx=None):
        us, vs, ug, vg = (_rows(x, idx) for x in (self.us, self.vs, self.ug, self.vg))
        return 0.5 * ((us * t + vs) ** 2 + (ug * t + vg) ** 2)

    def value(self, t, idx=None):
        return self.opacity * np.exp(-self.exponent(t, idx))

    def integral(self, ta, tb, idx=None):
        """Exact integral of ``a`` over ``[ta, tb]``; 1-D arrays (one entry per row of ``idx``)."""
        A, B, c = _rows(self.A, idx), _rows(self.B, idx), _rows(self.c, idx)
        ta, tb = np.broadcast_arrays(np.asarray(ta, float), np.asarray(tb, float))
        x0, x1 = A * ta + B, A * tb + B
        span = A * (tb - ta)
        result = np.empty_like(x0)
        # Short in x and little change of the exponent: Gauss-Legendre on the
        # integrand itself is exact to rounding (this also covers A -> 0, i.e.
        # s and g constant along the segment, where the erf form is 0/0).
        short = (span < 0.5) & (span * np.abs(x0 + x1) < 4.0)
        i = np.nonzero(short)[0]
        if len(i):
            half = 0.5 * (tb[i] - ta[i])
            nodes = (0.5 * (ta[i] + tb[i]))[:, None] + half[:, None] * _GL_NODES
            rows = i if idx is None else np.asarray(idx)[i]
            result[i] = half * (np.exp(-self.exponent(nodes, rows[:, None])) @ _GL_WEIGHTS)
        # Same sign: scaled complementary error functions, no underflow and no
        # cancellation in the tails; opposite signs: erf, no cancellation.
        same_sign = ~short & ((x0 >= 0) | (x1 <= 0))
        j = np.nonzero(same_sign)[0]
        if len(j):
            flip = np.where(x0[j] >= 0, 1.0, -1.0)
            near, far = np.where(flip > 0, x0[j], -x1[j]), np.where(flip > 0, x1[j], -x0[j])
            result[j] = _SQRT_PI_2 / A[j] * (np.exp(-c[j] - near ** 2) * erfcx(near)
                                             - np.exp(-c[j] - far ** 2) * erfcx(far))
        k = np.nonzero(~short & ~same_sign)[0]
        if len(k):
            result[k] = _SQRT_PI_2 / A[k] * np.exp(-c[k]) * (erf(x1[k]) - erf(x0[k]))
        return self.opacity * result
