"""Bivariate transfer functions: the `bivar-tf/1` format, its widgets and culling.

A transfer function is a list of widgets over the (scalar s, gradient magnitude g)
plane, each with an opacity profile ``a(s, g)``, a constant linear-RGB colour and
an axis-aligned support box, plus the optional 1D transfer function used by the
``1d`` mode, shading and silhouette settings (spec section 2).

Besides evaluating ``a(s, g)`` at points, every widget can describe its profile
*along a segment piece*: on a piece of a segment where ``s`` and ``g`` are linear
in the segment parameter ``t`` and no region or band boundary is crossed, the
profile is one closed-form function of ``t`` (a constant, a line, a Gaussian of a
quadratic, a raised cosine). ``integrate.py`` builds on those profiles.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .documents import real, shown
from .errors import TransferFunctionError
from .limits import PHASE_PERIODS
from .profiles import ConstantProfile, CosineProfile, GaussianProfile, LinearProfile

FORMAT = "bivar-tf/1"
EMISSION_MODELS = ("weighted", "paper")
#: A band's phase may be at most this many periods from 0 on any backend (the CPU's bound).
MAX_PHASE_PERIODS = PHASE_PERIODS["cpu"]


# ----------------------------------------------------------------------------
# Validation helpers: every message names the field, e.g. "widgets[2].sigma[0]".

def _finite(where: str, value) -> float:
    return real(value, TransferFunctionError, where)


def _positive(where: str, value) -> float:
    number = _finite(where, value)
    if number <= 0:
        raise TransferFunctionError(f"{where}: must be > 0, got {shown(value)}")
    return number


def _non_negative(where: str, value) -> float:
    number = _finite(where, value)
    if number < 0:
        raise TransferFunctionError(f"{where}: must be >= 0, got {shown(value)}")
    return number


def _vector(where: str, value, length: int) -> tuple:
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise TransferFunctionError(f"{where}: must be a list of {length} numbers, got {shown(value)}")
    return tuple(_finite(f"{where}[{k}]", v) for k, v in enumerate(value))


def _range(where: str, value) -> tuple:
    lo, hi = _vector(where, value, 2)
    if lo > hi:
        raise TransferFunctionError(f"{where}: has lo > hi ({lo} > {hi})")
    return lo, hi


def _color(where: str, value) -> tuple:
    rgb = _vector(where, value, 3)
    if min(rgb) < 0:
        raise TransferFunctionError(f"{where}: components must be >= 0, got {list(rgb)}")
    return rgb


def _object(where: str, value) -> dict:
    if not isinstance(value, dict):
        raise TransferFunctionError(f"{where}: must be an object, got {shown(value)}")
    return value


def _check_keys(where: str, data: dict, allowed: set) -> None:
    unknown = sorted(map(str, set(data) - allowed))
    if unknown:
        raise TransferFunctionError(
            f"{where}: unknown field(s) {', '.join(unknown)}; allowed: {', '.join(sorted(allowed))}")


# ----------------------------------------------------------------------------
# Widgets

@dataclass(frozen=True)
class ColorRamp:
    """A widget's colour along ``s`` (our extension): piecewise linear between knots, clamped at the ends."""

    s: tuple
    rgb: tuple

    def sample(self, s) -> np.ndarray:
        s = np.asarray(s, float)
        rgb = np.asarray(self.rgb, float)
        return np.stack([np.interp(s, self.s, rgb[:, c]) for c in range(3)], axis=-1)

    def to_dict(self) -> dict:
        return {"s": list(self.s), "rgb": [list(c) for c in self.rgb]}


def _parse_color_ramp(where: str, data) -> ColorRamp:
    _object(where, data)
    _check_keys(where, data, {"s", "rgb"})
    knots, rgb = data.get("s"), data.get("rgb")
    if isinstance(knots, np.ndarray):
        knots = knots.tolist()
    if isinstance(rgb, np.ndarray):
        rgb = rgb.tolist()
    if not isinstance(knots, (list, tuple)) or len(knots) < 1:
        raise TransferFunctionError(f"{where}.s: must be a non-empty list of knots, got {shown(knots)}")
    if not isinstance(rgb, (list, tuple)) or len(rgb) != len(knots):
        raise TransferFunctionError(f"{where}.rgb: must hold one [r, g, b] per knot ({len(knots)})")
    s = tuple(_finite(f"{where}.s[{k}]", v) for k, v in enumerate(knots))
    if any(b <= a for a, b in zip(s[:-1], s[1:])):
        raise TransferFunctionError(f"{where}.s: knots must be strictly increasing, got {shown(list(knots))}")
    return ColorRamp(s, tuple(_color(f"{where}.rgb[{k}]", v) for k, v in enumerate(rgb)))


@dataclass(frozen=True)
class Widget:
    """Common part of every widget: colour, peak opacity, support box.

    A widget checks its values when it is made, from a file or in Python
    alike: a bad one raises `TransferFunctionError` naming the field
    (``TriangleBandsWidget.phase: ...``; read from a file, ``widgets[2].phase``),
    so no value the parser refuses reaches the integrator through the API.
    """

    color: tuple
    opacity: float
    #: Our extension: colour piecewise linear in s (`ColorRamp`) instead of the constant ``color``,
    #: which then only names the widget's colour in pictures (default: the ramp's knots' mean).
    color_ramp: "ColorRamp | None" = field(default=None, kw_only=True)

    kind = "widget"
    is_banded = False

    def __post_init__(self):
        where = type(self).__name__
        if self.color_ramp is not None:
            # A ColorRamp made in Python is checked as one read from a file.
            ramp = self.color_ramp.to_dict() if isinstance(self.color_ramp, ColorRamp) else self.color_ramp
            ramp = _parse_color_ramp(f"{where}.color_ramp", ramp)
            self._set("color_ramp", ramp)
            if self.color is None:
                self._set("color", tuple(float(c) for c in np.mean(ramp.rgb, axis=0)))
        self._set("color", _color(f"{where}.color", self.color))
        self._set("opacity", _non_negative(f"{where}.opacity", self.opacity))
        self._check_fields(where)

    def _set(self, name: str, value) -> None:
        object.__setattr__(self, name, value)   # the dataclass is frozen: values are set once, here

    def _check_fields(self, where: str) -> None:
        """Check and normalize the subclass's own fields (``where`` starts each message)."""

    def region(self) -> tuple:
        """Support box ``(s_lo, s_hi, g_lo, g_hi)``, ends inclusive."""
        raise NotImplementedError

    def in_region(self, s, g) -> np.ndarray:
        s_lo, s_hi, g_lo, g_hi = self.region()
        return (s >= s_lo) & (s <= s_hi) & (g >= g_lo) & (g <= g_hi)

    def opacity_at(self, s, g) -> np.ndarray:
        """Opacity profile ``a(s, g)`` (0 outside the support box)."""
        s, g = np.broadcast_arrays(np.asarray(s, float), np.asarray(g, float))
        return np.where(self.in_region(s, g), self._profile_value(s, g), 0.0)

    def emission_weight(self, s, g, emission: str) -> np.ndarray:
        """Per-unit-distance emission weight: ``a`` ("weighted") or ``[a > 0]`` ("paper")."""
        a = self.opacity_at(s, g)
        return a if emission == "weighted" else (a > 0).astype(float)

    def along(self, s0, ds, g0, dg, t_mid):
        """Profile of ``a`` along pieces where ``s = s0 + ds t``, ``g = g0 + dg t``.

        ``t_mid`` is a parameter inside each piece; it picks the band a banded
        widget is in. The region test is the caller's.
        """
        raise NotImplementedError

    def _profile_value(self, s, g):
        raise NotImplementedError

    def s_kinks(self) -> tuple:
        """``s`` values inside the region where the profile has a kink (segment pieces end there)."""
        return ()

    def profile_polyline(self) -> tuple:
        """The opacity's shape for a histogram, as (s, g) points in the support box (0 at the bottom
        edge, ``opacity`` at the top); () where the box says it all."""
        return ()

    def color_at(self, s) -> np.ndarray:
        """Linear-RGB colour at ``s``, shape ``s.shape + (3,)``: the ramp's (clamped at its end knots)
        or the constant ``color``."""
        s = np.asarray(s, float)
        if self.color_ramp is None:
            return np.broadcast_to(np.asarray(self.color, float), s.shape + (3,))
        return self.color_ramp.sample(s)

    def s_breaks(self) -> tuple:
        """``s`` values inside the region where a segment piece must end: profile kinks and colour knots."""
        knots = () if self.color_ramp is None else tuple(
            k for k in self.color_ramp.s if self.region()[0] < k < self.region()[1])
        return tuple(sorted(set(self.s_kinks()) | set(knots)))

    def to_dict(self) -> dict:
        out = self._own_dict()
        if self.color_ramp is not None:
            out["color_ramp"] = self.color_ramp.to_dict()
        return out

    def _own_dict(self) -> dict:
        raise NotImplementedError

    def footprint(self, index: int, s_lo: float = -np.inf, s_hi: float = np.inf) -> dict:
        """What a histogram draws for this widget (peaks limited to ``[s_lo, s_hi]``)."""
        out = {"label": f"{index}: {self.kind}", "color": self.color, "box": self.region(), "kind": self.kind}
        if isinstance(self, GaussianWidget):
            out.update(center=self.center, sigma=self.sigma)
        if self.profile_polyline():
            out["profile"] = self.profile_polyline()
        if self.is_banded:
            lo, hi = max(self.s[0], s_lo), min(self.s[1], s_hi)
            first, last = (lo - self.phase) / self.period, (hi - self.phase) / self.period
            if not (math.isfinite(first) and math.isfinite(last)):
                out["peaks"] = []   # too many to draw (a period that is tiny beside the values)
                return out
            first = math.ceil(first)
            count = max(0, math.floor(last) - first + 1)
            out["peaks"] = [self.phase + (first + k) * self.period for k in range(min(count, 500))]
        return out


@dataclass(frozen=True)
class BoxWidget(Widget):
    """Uniform opacity over an (s, g) box (the paper's "uniform" widget)."""

    s: tuple = (0.0, 1.0)
    g: tuple = (0.0, 1.0)
    kind = "box"

    def _check_fields(self, where):
        self._set("s", _range(f"{where}.s", self.s))
        self._set("g", _range(f"{where}.g", self.g))

    def region(self):
        return (*self.s, *self.g)

    def _profile_value(self, s, g):
        return np.full_like(s, self.opacity)

    def along(self, s0, ds, g0, dg, t_mid):
        return ConstantProfile(np.full_like(np.asarray(s0, float), self.opacity))

    def _own_dict(self):
        return {"type": self.kind, "s": list(self.s), "g": list(self.g),
                "color": list(self.color), "opacity": self.opacity}


@dataclass(frozen=True)
class GaussianWidget(Widget):
    """Axis-aligned 2D Gaussian, cut off at ``support`` standard deviations."""

    center: tuple = (0.5, 0.5)
    sigma: tuple = (0.1, 0.1)
    support: float = 3.0
    kind = "gaussian"

    def _check_fields(self, where):
        self._set("center", _vector(f"{where}.center", self.center, 2))
        sigma = _vector(f"{where}.sigma", self.sigma, 2)
        for k, value in enumerate(sigma):
            if value <= 0:
                raise TransferFunctionError(f"{where}.sigma[{k}]: must be > 0, got {value}")
        self._set("sigma", sigma)
        self._set("support", _positive(f"{where}.support", self.support))

    def region(self):
        (s0, g0), (ss, sg), k = self.center, self.sigma, self.support
        return (s0 - k * ss, s0 + k * ss, g0 - k * sg, g0 + k * sg)

    def _profile_value(self, s, g):
        (s0, g0), (ss, sg) = self.center, self.sigma
        return self.opacity * np.exp(-0.5 * ((s - s0) / ss) ** 2 - 0.5 * ((g - g0) / sg) ** 2)

    def along(self, s0, ds, g0, dg, t_mid):
        (cs, cg), (ss, sg) = self.center, self.sigma
        return GaussianProfile(self.opacity, np.asarray(ds, float) / ss, (np.asarray(s0, float) - cs) / ss,
                               np.asarray(dg, float) / sg, (np.asarray(g0, float) - cg) / sg)

    def _own_dict(self):
        return {"type": self.kind, "center": list(self.center), "sigma": list(self.sigma),
                "support": self.support, "color": list(self.color), "opacity": self.opacity}


@dataclass(frozen=True)
class BandWidget(Widget):
    """Periodic bands in ``s`` over an (s, g) box; peaks at ``phase + k period``."""

    s: tuple = (0.0, 1.0)
    g: tuple = (0.0, 1.0)
    period: float = 0.1
    phase: float = 0.0
    half_width: float | None = None
    is_banded = True

    def _check_fields(self, where):
        self._set("s", _range(f"{where}.s", self.s))
        self._set("g", _range(f"{where}.g", self.g))
        period = _positive(f"{where}.period", self.period)
        phase = _finite(f"{where}.phase", self.phase)
        self._set("period", period)
        self._set("phase", phase)
        if self.half_width is not None:
            self._set("half_width", _positive(f"{where}.half_width", self.half_width))
        # Peak k sits at phase + k period: beyond this many periods from 0 the peaks are lost to rounding
        # on every backend (the render's range check holds the GPU to a tighter bound).
        periods = abs(phase) / period
        if not periods <= MAX_PHASE_PERIODS:
            raise TransferFunctionError(
                f"{where}.phase: {phase:.3g} is more than {MAX_PHASE_PERIODS:.0e} periods ({period:.3g}) from 0, "
                "where the peaks are lost to rounding: give the phase within one period (the bands repeat)")

    @property
    def h(self) -> float:
        return self.period / 2 if self.half_width is None else self.half_width

    def region(self):
        return (*self.s, *self.g)

    def distance_to_peak(self, s):
        """``d(s)``: distance from ``s`` to the nearest peak."""
        offset = np.asarray(s, float) - self.phase
        return np.abs(offset - self.period * np.round(offset / self.period))

    def nearest_peak(self, s):
        offset = np.asarray(s, float) - self.phase
        return self.phase + self.period * np.round(offset / self.period)

    def feature_offsets(self) -> tuple:
        """Offsets from each peak, in ``s``, where the profile has a kink or an edge.

        Between two consecutive features the profile is one smooth closed form.
        Bands narrower than half a period end at ``peak +- h``; wider ones overlap,
        and the nearest peak switches half-way between peaks.
        """
        h, half = self.h, self.period / 2
        if h < half:
            return (0.0, -h, h)
        return (0.0, half)

    def _own_dict(self):
        out = {"type": self.kind, "s": list(self.s), "g": list(self.g), "period": self.period,
               "phase": self.phase, "color": list(self.color), "opacity": self.opacity}
        if self.half_width is not None:
            out["half_width"] = self.half_width
        return out


@dataclass(frozen=True)
class TriangleBandsWidget(BandWidget):
    """Triangle-wave bands: ``opacity * max(0, 1 - d(s)/h)``."""

    kind = "triangle_bands"

    def _profile_value(self, s, g):
        return self.opacity * np.maximum(0.0, 1.0 - self.distance_to_peak(s) / self.h)

    def along(self, s0, ds, g0, dg, t_mid):
        s0, ds = np.asarray(s0, float), np.asarray(ds, float)
        s_mid = s0 + ds * t_mid
        peak = self.nearest_peak(s_mid)
        inside = self.distance_to_peak(s_mid) < self.h
        # Within the piece the sign of (s - peak) is fixed: a(t) is one line.
        side = np.where(s_mid >= peak, 1.0, -1.0)
        scale = np.where(inside, self.opacity, 0.0)
        return LinearProfile(scale * (1.0 - side * (s0 - peak) / self.h), -scale * side * ds / self.h, inside)


@dataclass(frozen=True)
class SineBandsWidget(BandWidget):
    """Raised-cosine bands: ``opacity * cos^2(pi d(s) / (2h))`` where ``d(s) < h``."""

    kind = "sine_bands"

    def _profile_value(self, s, g):
        d = self.distance_to_peak(s)
        return np.where(d < self.h, self.opacity * np.cos(np.pi * d / (2 * self.h)) ** 2, 0.0)

    def along(self, s0, ds, g0, dg, t_mid):
        s0, ds = np.asarray(s0, float), np.asarray(ds, float)
        s_mid = s0 + ds * t_mid
        peak = self.nearest_peak(s_mid)
        inside = self.distance_to_peak(s_mid) < self.h
        # cos^2(x/2) = (1 + cos x)/2 with x = pi (s - peak)/h, linear in t.
        scale = np.where(inside, self.opacity, 0.0)
        return CosineProfile(scale, np.pi * ds / self.h, np.pi * (s0 - peak) / self.h, inside)


@dataclass(frozen=True)
class TrapezoidWidget(Widget):
    """Trapezoid in ``s`` over a ``g`` range (our extension, after Kniss): 0 at ``s[0]``, rising
    linearly to ``opacity`` at ``top[0]``, flat to ``top[1]``, falling linearly to 0 at ``s[1]``.

    Piecewise linear in ``s``, so along a segment piece between its kinks the
    profile is one line (`LinearProfile`) and every integral is closed-form.
    """

    s: tuple = (0.0, 1.0)
    top: tuple = (0.25, 0.75)
    g: tuple = (0.0, 1.0)
    kind = "trapezoid"

    def _check_fields(self, where):
        self._set("s", _range(f"{where}.s", self.s))
        self._set("g", _range(f"{where}.g", self.g))
        self._check_top(where)

    def _check_top(self, where):
        top = _range(f"{where}.top", self.top)
        if not (self.s[0] <= top[0] and top[1] <= self.s[1]):
            raise TransferFunctionError(f"{where}.top: {list(top)} must lie within s {list(self.s)}")
        self._set("top", top)

    def region(self):
        return (*self.s, *self.g)

    def s_kinks(self) -> tuple:
        """``s`` values inside the region where the profile has a kink (segment pieces end there)."""
        return tuple(k for k in dict.fromkeys(self.top) if self.s[0] < k < self.s[1])

    def profile_polyline(self):
        (lo, hi), (t0, t1), (g0, g1) = self.s, self.top, self.g
        return ((lo, g0), (t0, g1), (t1, g1), (hi, g0))

    def _profile_value(self, s, g):
        (lo, hi), (t0, t1), op = self.s, self.top, self.opacity
        # Written from the nearer end, so the flank is exact at its foot.
        up = op * (s - lo) / (t0 - lo) if t0 > lo else np.full_like(s, op)
        down = op * (hi - s) / (hi - t1) if hi > t1 else np.full_like(s, op)
        return np.clip(np.where(s < t0, up, np.where(s > t1, down, op)), 0.0, op)

    def along(self, s0, ds, g0, dg, t_mid):
        (lo, hi), (t0, t1), op = self.s, self.top, self.opacity
        s0, ds = np.asarray(s0, float), np.asarray(ds, float)
        s_mid = s0 + ds * t_mid
        rising, falling = s_mid < t0, s_mid > t1
        # a(t) = op (s(t) - foot) / width on a flank, relative to the foot so that a(foot) = 0 exactly.
        foot = np.where(rising, lo, np.where(falling, hi, 0.0))
        slope = np.where(rising, op / (t0 - lo if t0 > lo else 1.0),
                         np.where(falling, -op / (hi - t1 if hi > t1 else 1.0), 0.0))
        flank = rising | falling
        return LinearProfile(np.where(flank, slope * (s0 - foot), op), np.where(flank, slope * ds, 0.0),
                             np.ones(s0.shape, bool))

    def _own_dict(self):
        return {"type": self.kind, "s": list(self.s), "top": list(self.top), "g": list(self.g),
                "color": list(self.color), "opacity": self.opacity}


@dataclass(frozen=True)
class TentWidget(TrapezoidWidget):
    """Tent in ``s`` over a ``g`` range: a trapezoid whose top is the one point ``peak``
    (default: the middle of ``s``)."""

    top: tuple = None
    peak: float | None = None
    kind = "tent"

    def _check_top(self, where):
        if self.top is not None:
            raise TransferFunctionError(f"{where}.top: a tent has a peak, not a top")
        peak = 0.5 * (self.s[0] + self.s[1]) if self.peak is None else _finite(f"{where}.peak", self.peak)
        if not self.s[0] <= peak <= self.s[1]:
            raise TransferFunctionError(f"{where}.peak: {peak} must lie within s {list(self.s)}")
        self._set("peak", peak)
        self._set("top", (peak, peak))

    def _own_dict(self):
        return {"type": self.kind, "s": list(self.s), "peak": self.peak, "g": list(self.g),
                "color": list(self.color), "opacity": self.opacity}


@dataclass(frozen=True)
class RampWidget(Widget):
    """Linear ramp over an (s, g) box (our extension): along ``axis`` ("s" or "g") the opacity goes
    linearly from ``ends[0] * opacity`` at the low end of that range to ``ends[1] * opacity`` at the
    high end (default ``[0, 1]``: rising from 0); constant along the other axis."""

    s: tuple = (0.0, 1.0)
    g: tuple = (0.0, 1.0)
    axis: str = "s"
    ends: tuple = (0.0, 1.0)
    kind = "ramp"

    def _check_fields(self, where):
        self._set("s", _range(f"{where}.s", self.s))
        self._set("g", _range(f"{where}.g", self.g))
        if self.axis not in ("s", "g"):
            raise TransferFunctionError(f"{where}.axis: must be \"s\" or \"g\", got {shown(self.axis)}")
        lo, hi = self.s if self.axis == "s" else self.g
        if not hi > lo:
            raise TransferFunctionError(f"{where}.{self.axis}: a ramp along {self.axis} needs lo < hi, got {[lo, hi]}")
        ends = _vector(f"{where}.ends", self.ends, 2)
        for k, value in enumerate(ends):
            if not 0.0 <= value <= 1.0:
                raise TransferFunctionError(f"{where}.ends[{k}]: must be in [0, 1] (a fraction of the opacity), "
                                            f"got {value}")
        self._set("ends", ends)

    def region(self):
        return (*self.s, *self.g)

    def line(self):
        """``a = c0 + c1 v`` with ``v`` the ramp's axis value, written about the low end."""
        lo, hi = self.s if self.axis == "s" else self.g
        slope = self.opacity * (self.ends[1] - self.ends[0]) / (hi - lo)
        return lo, self.opacity * self.ends[0], slope

    def profile_polyline(self):
        (s0, s1), (g0, g1), (f0, f1) = self.s, self.g, self.ends
        if self.axis == "s":
            return ((s0, g0 + f0 * (g1 - g0)), (s1, g0 + f1 * (g1 - g0)))
        return ((s0 + f0 * (s1 - s0), g0), (s0 + f1 * (s1 - s0), g1))   # along g: opacity grows to the right

    def _profile_value(self, s, g):
        lo, base, slope = self.line()
        v = s if self.axis == "s" else g
        return np.maximum(base + slope * (v - lo), 0.0)

    def along(self, s0, ds, g0, dg, t_mid):
        lo, base, slope = self.line()
        v0, dv = (s0, ds) if self.axis == "s" else (g0, dg)
        v0, dv = np.asarray(v0, float), np.asarray(dv, float)
        return LinearProfile(base + slope * (v0 - lo), slope * dv, np.ones(v0.shape, bool))

    def _own_dict(self):
        return {"type": self.kind, "s": list(self.s), "g": list(self.g), "axis": self.axis,
                "ends": list(self.ends), "color": list(self.color), "opacity": self.opacity}


WIDGET_TYPES = {cls.kind: cls for cls in (BoxWidget, GaussianWidget, TriangleBandsWidget, SineBandsWidget,
                                          TrapezoidWidget, TentWidget, RampWidget)}
#: Our extension of `bivar-tf/1` (docs/guide.md, "Extension widgets"): piecewise linear profiles.
EXTENSION_TYPES = ("trapezoid", "tent", "ramp")


def _parse_widget(index: int, data) -> Widget:
    where = f"widgets[{index}]"
    _object(where, data)
    kind = data.get("type")
    if not isinstance(kind, str) or kind not in WIDGET_TYPES:
        raise TransferFunctionError(
            f"{where}.type: unknown type {shown(kind)}; expected one of {', '.join(WIDGET_TYPES)}")
    common = {"type", "color", "opacity", "color_ramp"}
    fields = {"box": {"s", "g"}, "gaussian": {"center", "sigma", "support"}, "trapezoid": {"s", "top", "g"},
              "tent": {"s", "peak", "g"}, "ramp": {"s", "g", "axis", "ends"}}.get(
        kind, {"s", "g", "period", "phase", "half_width"})
    _check_keys(f"{where} ({kind})", data, common | fields)
    required = ("color", "opacity") + {"gaussian": ("center", "sigma"), "box": ("s", "g"),
                                       "trapezoid": ("s", "top", "g"), "tent": ("s", "g"),
                                       "ramp": ("s", "g")}.get(kind, ("s", "g", "period"))
    for name in required:
        if name not in data and not (name == "color" and "color_ramp" in data):
            raise TransferFunctionError(f"{where} ({kind}): missing field {name!r}")
    cls = WIDGET_TYPES[kind]
    values = {"color": None, **{name: value for name, value in data.items() if name != "type"}}
    try:
        return cls(**values)   # the widget checks its values (Widget.__post_init__)
    except TransferFunctionError as error:
        # Name the field as the file has it: "widgets[2].phase", not "TriangleBandsWidget.phase".
        message = str(error)
        raise TransferFunctionError(where + message[len(cls.__name__):] if message.startswith(cls.__name__)
                                    else message) from None


# ----------------------------------------------------------------------------
# The 1D transfer function of the `1d` mode

@dataclass(frozen=True)
class Transfer1D:
    """Piecewise-linear RGBA over ``s`` (alpha is an extinction per unit distance)."""

    s: np.ndarray
    rgba: np.ndarray

    def sample(self, s) -> np.ndarray:
        """RGBA at ``s`` (clamped to the end knots), shape ``s.shape + (4,)``."""
        s = np.asarray(s, float)
        return np.stack([np.interp(s, self.s, self.rgba[:, c]) for c in range(4)], axis=-1)

    def support_intervals(self) -> list:
        """``s`` intervals where the opacity can be > 0 (the ends extend to infinity)."""
        a = self.rgba[:, 3]
        intervals = []
        if a[0] > 0:
            intervals.append((-np.inf, self.s[0]))
        for k in range(len(a) - 1):
            if a[k] > 0 or a[k + 1] > 0:
                intervals.append((self.s[k], self.s[k + 1]))
        if a[-1] > 0:
            intervals.append((self.s[-1], np.inf))
        return intervals

    def to_dict(self):
        return {"s": self.s.tolist(), "rgba": self.rgba.tolist()}


def _parse_transfer1d(data) -> Transfer1D:
    where = "transfer1d"
    _object(where, data)
    _check_keys(where, data, {"s", "rgba"})
    knots, rgba = data.get("s"), data.get("rgba")
    if not isinstance(knots, list) or len(knots) < 1:
        raise TransferFunctionError(f"{where}.s: must be a non-empty list of knots, got {shown(knots)}")
    if not isinstance(rgba, list) or len(rgba) != len(knots):
        raise TransferFunctionError(f"{where}.rgba: must hold one [r, g, b, a] per knot ({len(knots)})")
    s = np.array([_finite(f"{where}.s[{k}]", v) for k, v in enumerate(knots)])
    values = np.array([_vector(f"{where}.rgba[{k}]", v, 4) for k, v in enumerate(rgba)]).reshape(-1, 4)
    if np.any(np.diff(s) <= 0):
        raise TransferFunctionError(f"{where}.s: knots must be strictly increasing, got {shown(knots)}")
    if np.any(values < 0):
        k = int(np.nonzero((values < 0).any(axis=1))[0][0])
        raise TransferFunctionError(f"{where}.rgba[{k}]: values must be >= 0, got {values[k].tolist()}")
    return Transfer1D(s, values)


# ----------------------------------------------------------------------------
# Shading and the transfer function itself

@dataclass(frozen=True)
class Shading:
    """Headlight shading factor ``ambient + diffuse |n.v| + specular |n.v|^shininess``."""

    ambient: float = 1.0
    diffuse: float = 0.0
    specular: float = 0.0
    shininess: float = 32.0

    @property
    def is_identity(self) -> bool:
        return self.ambient == 1.0 and self.diffuse == 0.0 and self.specular == 0.0


@dataclass(frozen=True)
class TransferFunction:
    """A validated `bivar-tf/1` transfer function."""

    widgets: tuple = ()
    unit_distance: float = 1.0
    emission: str = "weighted"
    transfer1d: Transfer1D | None = None
    shading: Shading = field(default_factory=Shading)
    silhouette_power: float = 0.0

    def __post_init__(self):
        # Made in Python as from a file, a bad field is named here, not deep in a render.
        widgets = tuple(self.widgets) if isinstance(self.widgets, (list, tuple)) else None
        if widgets is None:
            raise TransferFunctionError(f"TransferFunction.widgets: must be a list of widgets, got {shown(self.widgets)}")
        for k, widget in enumerate(widgets):
            if not isinstance(widget, Widget):
                raise TransferFunctionError(f"TransferFunction.widgets[{k}]: must be a widget (BoxWidget, "
                                            f"GaussianWidget, ...), got {shown(widget)}")
        object.__setattr__(self, "widgets", widgets)
        object.__setattr__(self, "unit_distance", _positive("TransferFunction.unit_distance", self.unit_distance))
        if not isinstance(self.emission, str) or self.emission not in EMISSION_MODELS:
            raise TransferFunctionError(f"TransferFunction.emission: must be one of {', '.join(EMISSION_MODELS)}, "
                                        f"got {shown(self.emission)}")
        if self.transfer1d is not None and not isinstance(self.transfer1d, Transfer1D):
            raise TransferFunctionError(f"TransferFunction.transfer1d: must be a Transfer1D or None, "
                                        f"got {shown(self.transfer1d)}")
        if not isinstance(self.shading, Shading):
            raise TransferFunctionError(f"TransferFunction.shading: must be a Shading, got {shown(self.shading)}")
        for name in ("ambient", "diffuse", "specular", "shininess"):
            _non_negative(f"TransferFunction.shading.{name}", getattr(self.shading, name))
        object.__setattr__(self, "silhouette_power",
                           _non_negative("TransferFunction.silhouette_power", self.silhouette_power))

    def opacity_at(self, s, g) -> np.ndarray:
        """Summed widget opacity ``sum_i a_i(s, g)``."""
        return sum((w.opacity_at(s, g) for w in self.widgets), np.zeros(np.broadcast(s, g).shape))

    def to_dict(self) -> dict:
        out = {"format": FORMAT, "unit_distance": self.unit_distance, "emission": self.emission,
               "widgets": [w.to_dict() for w in self.widgets],
               "shading": {"ambient": self.shading.ambient, "diffuse": self.shading.diffuse,
                           "specular": self.shading.specular, "shininess": self.shading.shininess},
               "silhouette": {"power": self.silhouette_power}}
        if self.transfer1d is not None:
            out["transfer1d"] = self.transfer1d.to_dict()
        return out


def parse_transfer_function(data: dict) -> TransferFunction:
    """Validate a `bivar-tf/1` document (already parsed JSON) and build it."""
    if not isinstance(data, dict):
        raise TransferFunctionError(f"transfer function: the document must be a JSON object, got {shown(data)}")
    if data.get("format") != FORMAT:
        raise TransferFunctionError(f"format: must be {FORMAT!r}, got {shown(data.get('format'))}")
    _check_keys("transfer function", data,
                {"format", "unit_distance", "emission", "widgets", "transfer1d", "shading", "silhouette"})
    emission = data.get("emission", "weighted")
    if not isinstance(emission, str) or emission not in EMISSION_MODELS:
        raise TransferFunctionError(f"emission: must be one of {', '.join(EMISSION_MODELS)}, got {shown(emission)}")
    widgets = data.get("widgets", [])
    if not isinstance(widgets, list):
        raise TransferFunctionError(f"widgets: must be a list, got {shown(widgets)}")
    shading = _object("shading", data.get("shading", {}))
    _check_keys("shading", shading, {"ambient", "diffuse", "specular", "shininess"})
    silhouette = _object("silhouette", data.get("silhouette", {}))
    _check_keys("silhouette", silhouette, {"power"})
    return TransferFunction(
        widgets=tuple(_parse_widget(k, w) for k, w in enumerate(widgets)),
        unit_distance=_positive("unit_distance", data.get("unit_distance", 1.0)),
        emission=emission,
        transfer1d=None if data.get("transfer1d") is None else _parse_transfer1d(data["transfer1d"]),
        shading=Shading(**{k: _non_negative(f"shading.{k}", shading.get(k, getattr(Shading, k)))
                           for k in ("ambient", "diffuse", "specular", "shininess")}),
        silhouette_power=_non_negative("silhouette.power", silhouette.get("power", 0.0)))


# ----------------------------------------------------------------------------
# Culling

def cell_value_boxes(mesh) -> tuple:
    """Per-tet ``(s_min, s_max, g_min, g_max)`` over its four vertices."""
    s, g = mesh.scalar[mesh.tets], mesh.gmag[mesh.tets]
    return s.min(axis=1), s.max(axis=1), g.min(axis=1), g.max(axis=1)


def visible_cells(mesh, tf: TransferFunction, mode: str = "analytic") -> np.ndarray:
    """Conservative culling: a bool mask of the tets that may be visible.

    A tet is kept when the (s, g) bounding box of its four vertices overlaps a
    widget's support box (for mode ``1d``: when its s range overlaps an interval
    where the 1D opacity can be > 0). Inside a tet, s and g are convex
    combinations of the vertex values, so every value a ray can meet lies in
    that box: no visible cell is dropped. Degenerate tets are never kept.
    """
    return boxes_visible(cell_value_boxes(mesh), tf, mode) & ~mesh.degenerate


def boxes_visible(boxes, tf: TransferFunction, mode: str = "analytic") -> np.ndarray:
    """:func:`visible_cells` for precomputed :func:`cell_value_boxes` (degenerate cells not excluded)."""
    s_min, s_max, g_min, g_max = boxes
    keep = np.zeros(len(s_min), bool)
    if mode == "1d":
        if tf.transfer1d is None:
            raise TransferFunctionError("mode 1d needs a 'transfer1d' in the transfer function")
        for lo, hi in tf.transfer1d.support_intervals():
            keep |= (s_max >= lo) & (s_min <= hi)
        return keep
    for mask in widget_hits(boxes, tf):
        keep |= mask
    return keep


def widget_hits(boxes, tf: TransferFunction) -> list:
    """Per widget, the bool mask of cells whose (s, g) box meets its support box (all False at opacity 0)."""
    s_min, s_max, g_min, g_max = boxes
    hits = []
    for widget in tf.widgets:
        if widget.opacity == 0:
            hits.append(np.zeros(len(s_min), bool))
            continue
        r_s_lo, r_s_hi, r_g_lo, r_g_hi = widget.region()
        hits.append((s_max >= r_s_lo) & (s_min <= r_s_hi) & (g_max >= r_g_lo) & (g_min <= r_g_hi))
    return hits


def paper_visible_cells(mesh, tf: TransferFunction) -> np.ndarray:
    """The paper's culling rule (Section 3.1), kept for comparison only.

    A tet is kept when one of its vertices has non-zero opacity. It drops tets
    whose values pass through a widget that no vertex falls in (a narrow band
    or Gaussian between the vertex values).
    """
    vertex_visible = tf.opacity_at(mesh.scalar, mesh.gmag) > 0
    return vertex_visible[mesh.tets].any(axis=1) & ~mesh.degenerate
