"""Exact optical depth and colour of ray segments (spec sections 2, 4 and 5).

A segment has length ``D`` and linear ``s`` and ``g`` between its entry values
``(s_f, g_f)`` and exit values ``(s_b, g_b)``. In the segment parameter
``t = l / D`` in ``[0, 1]``::

    tau = D/u int_0^1 sum_i a_i(t) dt
    C   = D/u int_0^1 sum_i c_i w_i(t) exp(-tau(t)) dt

with ``w_i = a_i`` ("weighted" emission) or ``[a_i > 0]`` ("paper" emission).

``analytic`` splits each segment at every region crossing, band feature and
kink of a piecewise-linear profile (trapezoid, tent), so
that on each piece every widget's profile is one closed form (``profiles.py``);
``tau`` is then exact, and so is ``C`` wherever a closed form exists:

- one widget on the piece with weighted emission: ``C = c (1 - exp(-tau))``;
- only box, triangle-band, trapezoid, tent and ramp widgets (linear extinction): the linear-ramp
  weights ``F, B`` of ``ramp.py``;
- otherwise (Gaussian or sine profiles with paper emission, or several widgets
  of different colours overlapping): adaptive Gauss-Legendre quadrature of the
  closed-form integrand, to ~1e-13 relative.

The pieces of a segment are composited front to back. ``approx`` and ``1d``
follow the spec's definitions; their own error against ``analytic`` is measured
by the tests and the benchmarks, not assumed.
"""
from __future__ import annotations

import math

import numpy as np

from .errors import NumericRangeError
from .limits import check_memory, check_segment_cost, segment_costs
from .ramp import ramp_weights
from .transfer import TransferFunction, TransferFunctionError

MODES = ("analytic", "approx", "1d")
OPAQUE_DEPTH = 40.0
# Segments are integrated in runs of at most this many (piece x widget) units
# (bivar.core.limits.segment_costs): about 640 MB of arrays.
_MAX_UNITS_PER_CHUNK = 8_000_000
# A band feature's owner, first, peak index and parameter, each of the widget's feature offsets.
BYTES_PER_BAND_FEATURE = 64
# Intervals one quadrature batch may refine into (with 24 nodes each: ~25 MB per temporary array).
_QUADRATURE_INTERVALS = 1 << 17


def integrate_segments(tf: TransferFunction, length, s_front, g_front, s_back, g_back, *,
                       mode: str = "analytic", n_parts=10, approx_error: float | None = None,
                       ray_length: float | None = None, progress=None):
    """Optical depth and colour of each segment.

    Parameters
    ----------
    tf : TransferFunction
    length, s_front, g_front, s_back, g_back : (k,) float arrays
        Segment length ``D`` (world units) and entry / exit values.
    mode : {"analytic", "approx", "1d"}
    n_parts : int or (k,) ints
        Equal parts per segment in ``approx`` mode (one count, or one per segment).
    approx_error : float, optional
        ``approx`` mode: instead of `n_parts`, each segment takes the parts that keep a pixel
        within this error (`approx_parts`, capped at `APPROX_MAX_PARTS`); needs `ray_length`.
    ray_length : float, optional
        The longest a ray runs through the mesh (world units; the bounding box's diagonal),
        over which `approx_error` is shared out.
    progress : callable, optional
        Called with the fraction of segments done after each chunk.

    Returns
    -------
    tau : (k,) float64
    rgb : (k, 3) float64
        Colour ``C`` before shading and silhouette.

    Examples
    --------
    >>> tf = parse_transfer_function({"format": "bivar-tf/1", "widgets": [
    ...     {"type": "box", "s": [0, 1], "g": [0, 1], "color": [1, 1, 1], "opacity": 2}]})
    >>> tau, rgb = integrate_segments(tf, [0.5], [0.2], [0.1], [0.4], [0.3])
    >>> float(tau[0]), float(rgb[0, 0])  # doctest: +ELLIPSIS
    (1.0, 0.632...)
    """
    D, sf, gf, sb, gb = (np.atleast_1d(np.asarray(x, float)) for x in (length, s_front, g_front, s_back, g_back))
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    if mode == "approx" and approx_error is not None:
        if ray_length is None:
            raise ValueError("approx mode with an error bound needs ray_length (the mesh's diagonal)")
        n_parts = approx_parts(tf, sf, gf, sb, gb, approx_error, ray_length)[0]
    if mode == "approx":
        parts = np.asarray(n_parts)
        if not (parts.dtype.kind in "iu" and parts.ndim <= 1 and (parts.ndim == 0 or len(parts) == len(D)) and np.all(parts >= 1)):
            raise TransferFunctionError(f"approx mode needs a whole number of parts per segment >= 1, got {n_parts!r}")
        n_parts = parts.astype(np.int64)
    if mode == "1d" and tf.transfer1d is None:
        raise TransferFunctionError("mode 1d needs a 'transfer1d' in the transfer function")
    # Refused here when one segment's arrays or the whole work would not fit (bivar.core.limits).
    cost = segment_costs(tf, mode, n_parts, sf, sb, gf, gb)
    check_segment_cost(tf, mode, n_parts, cost)
    if mode == "approx":
        per_segment = np.broadcast_to(n_parts, D.shape)
        return _chunked(lambda tf, *a, part: _approx(tf, *a, per_segment[part]), tf, D, sf, gf, sb, gb, cost,
                        progress, sliced=True)
    kernel = {"analytic": _analytic, "1d": _transfer1d}[mode]
    return _chunked(kernel, tf, D, sf, gf, sb, gb, cost, progress)


def _chunked(kernel, tf, D, sf, gf, sb, gb, cost, progress=None, sliced=False):
    """Run ``kernel`` over runs of segments whose summed ``cost`` stays bounded (``sliced``: it is
    also told the run, ``part=``, to pick its own per-segment values)."""
    tau = np.zeros(len(D))
    rgb = np.zeros((len(D), 3))
    running = np.cumsum(cost)
    cuts = np.searchsorted(running, np.arange(1, int(running[-1] // _MAX_UNITS_PER_CHUNK) + 1)
                           * _MAX_UNITS_PER_CHUNK) if len(D) else []
    bounds = np.unique(np.concatenate([[0], cuts, [len(D)]]).astype(int))
    for start, stop in zip(bounds[:-1], bounds[1:]):
        part = slice(start, stop)
        args = (tf, D[part], sf[part], gf[part], sb[part], gb[part])
        tau[part], rgb[part] = kernel(*args, part=part) if sliced else kernel(*args)
        if progress is not None:
            progress(stop / len(D))
    return tau, rgb


# ----------------------------------------------------------------------------
# Compositing

def composite_front_to_back(group, n_groups: int, color, transmit):
    """Front-to-back compositing of ordered items within groups.

    ``group`` must be sorted, and within a group the items in front-to-back
    order. Returns the groups' colour ``sum_k T_k color_k`` and transmittance
    ``prod_k transmit_k``, with ``T_k`` the product of the earlier ``transmit``.
    Done one depth rank at a time, so no running sum crosses from one group
    to the next (which would cost precision on long arrays).
    """
    group = np.asarray(group)
    out = np.zeros((n_groups, color.shape[1]))
    through = np.ones(n_groups)
    for items in _depth_ranks(group):
        owners = group[items]
        out[owners] += through[owners, None] * color[items]
        through[owners] *= transmit[items]
    return out, through


def transmittance_in_front(group, n_groups: int, transmit) -> np.ndarray:
    """``T_k`` of `composite_front_to_back` for every item: the product of the earlier ``transmit``
    of its group (1 for a group's first item)."""
    group = np.asarray(group)
    before = np.ones(len(group))
    through = np.ones(n_groups)
    for items in _depth_ranks(group):
        owners = group[items]
        before[items] = through[owners]
        through[owners] *= transmit[items]
    return before


def _depth_ranks(group):
    """The items of a sorted `group` array one depth rank at a time: every group's first item, then
    every group's second item, and so on."""
    if len(group) == 0:
        return []
    first = np.r_[True, group[1:] != group[:-1]]
    start = np.maximum.accumulate(np.where(first, np.arange(len(group)), 0))
    rank = np.arange(len(group)) - start
    order = np.argsort(rank, kind="stable")
    edges = np.searchsorted(rank[order], np.arange(rank.max() + 2))
    return [order[edges[r]:edges[r + 1]] for r in range(rank.max() + 1)]


# ----------------------------------------------------------------------------
# Analytic mode

def _region_interval(region, sf, ds, gf, dg):
    """Parameter interval ``[lo, hi]`` (within [0, 1]) where the segment is in a box."""
    s_lo, s_hi, g_lo, g_hi = region
    lo, hi = np.zeros(len(sf)), np.ones(len(sf))
    for v0, dv, r_lo, r_hi in ((sf, ds, s_lo, s_hi), (gf, dg, g_lo, g_hi)):
        moving = dv != 0
        safe = np.where(moving, dv, 1.0)
        with np.errstate(over="ignore"):   # a tiny dv: the crossing is far outside [0, 1]
            ta, tb = (r_lo - v0) / safe, (r_hi - v0) / safe
        inside = (v0 >= r_lo) & (v0 <= r_hi)
        lo = np.maximum(lo, np.where(moving, np.minimum(ta, tb), np.where(inside, -np.inf, np.inf)))
        hi = np.minimum(hi, np.where(moving, np.maximum(ta, tb), np.where(inside, np.inf, -np.inf)))
    return lo, hi


def _band_peak_range(widget, sf, ds, lo, hi):
    """First and last peak index whose features can fall in ``[lo, hi]``."""
    s_a, s_b = sf + ds * lo, sf + ds * hi
    with np.errstate(over="ignore"):   # values beyond float range in periods: refused by core.limits in a render
        k0 = np.floor((np.minimum(s_a, s_b) - widget.phase) / widget.period) - 1
        k1 = np.ceil((np.maximum(s_a, s_b) - widget.phase) / widget.period) + 1
    return k0, k1


def _band_features(widget, sf, ds, lo, hi):
    """Segment ids and parameters of a band widget's features inside ``(lo, hi)``."""
    candidates = np.nonzero((hi > lo) & (ds != 0))[0]
    if len(candidates) == 0:
        return np.zeros(0, int), np.zeros(0)
    k0, k1 = _band_peak_range(widget, sf[candidates], ds[candidates], lo[candidates], hi[candidates])
    with np.errstate(invalid="ignore", over="ignore"):
        spans = k1 - k0 + 1
    # A period tiny beside the values (the range checks of a render refuse it first) is refused here too, by
    # name, rather than as numpy's "negative repeats" or an allocation of every peak.
    if not np.all(np.isfinite(spans)):
        raise NumericRangeError(f"{widget.kind} widget with period {widget.period:.3g} and phase "
                                f"{widget.phase:.3g}: its peak numbers overflow beside the data's values; "
                                "widen the period")
    check_memory(BYTES_PER_BAND_FEATURE * float(spans.sum()), f"the {widget.kind} widget's band crossings",
                 "widen the period")
    count = spans.astype(np.int64)
    owner = np.repeat(candidates, count)
    first = np.repeat(np.cumsum(count) - count, count)
    k = np.repeat(k0, count) + (np.arange(count.sum()) - first)
    ids, ts = [], []
    for offset in widget.feature_offsets():
        with np.errstate(over="ignore"):
            t = (widget.phase + k * widget.period + offset - sf[owner]) / ds[owner]
        keep = (t > lo[owner]) & (t < hi[owner])
        ids.append(owner[keep])
        ts.append(t[keep])
    return np.concatenate(ids), np.concatenate(ts)


def _kink_crossings(kink, sf, ds, lo, hi):
    """Segment ids and parameters where ``s`` crosses the value ``kink`` inside ``(lo, hi)``."""
    moving = np.nonzero((hi > lo) & (ds != 0))[0]
    with np.errstate(over="ignore"):
        t = (kink - sf[moving]) / ds[moving]
    keep = (t > lo[moving]) & (t < hi[moving])
    return moving[keep], t[keep]


def _analytic(tf, D, sf, gf, sb, gb):
    n = len(D)
    ds, dg = sb - sf, gb - gf
    widgets = [w for w in tf.widgets if w.opacity > 0]
    if not widgets or n == 0:
        return np.zeros(n), np.zeros((n, 3))
    intervals = [_region_interval(w.region(), sf, ds, gf, dg) for w in widgets]

    # Breakpoints: the segment ends, every region crossing, every band feature.
    ids, ts = [np.arange(n), np.arange(n)], [np.zeros(n), np.ones(n)]
    for widget, (lo, hi) in zip(widgets, intervals):
        valid = np.nonzero(hi > lo)[0]
        ids += [valid, valid]
        ts += [lo[valid], hi[valid]]
        if widget.is_banded:
            feature_ids, feature_ts = _band_features(widget, sf, ds, lo, hi)
            ids.append(feature_ids)
            ts.append(feature_ts)
        for kink in widget.s_breaks():
            kink_ids, kink_ts = _kink_crossings(kink, sf, ds, lo, hi)
            ids.append(kink_ids)
            ts.append(kink_ts)
    ids, ts = np.concatenate(ids), np.concatenate(ts)
    order = np.lexsort((ts, ids))
    ids, ts = ids[order], ts[order]
    is_piece = (ids[1:] == ids[:-1]) & (ts[1:] > ts[:-1])
    seg, t0, t1 = ids[:-1][is_piece], ts[:-1][is_piece], ts[1:][is_piece]
    tm = 0.5 * (t0 + t1)
    dt = t1 - t0

    # Each widget's profile on each piece, zeroed where the piece is outside its region.
    density = D[seg] / tf.unit_distance
    profiles, scales = [], []
    for widget, (lo, hi) in zip(widgets, intervals):
        active = (lo[seg] <= tm) & (tm <= hi[seg])
        profiles.append(widget.along(sf[seg], ds[seg], gf[seg], dg[seg], tm))
        scales.append(np.where(active & profiles[-1].positive, density, 0.0))
    tau = sum(scale * profile.integral(t0, t1) for scale, profile in zip(scales, profiles))
    tau = np.maximum(tau, 0.0)

    n_lit = sum((scale > 0).astype(int) for scale in scales)
    linear = np.logical_and.reduce([(scale == 0) | profile.is_linear for scale, profile in zip(scales, profiles)])
    # A widget's colour is linear in t on each piece (pieces end at its colour ramp's knots), so each
    # piece's colour is sum_i (front_i c_i(t0) + back_i c_i(t1)): the weights of the colour at the
    # piece's two ends (all in front_i for a constant colour).
    front = np.zeros((len(seg), len(widgets)))
    back = np.zeros((len(seg), len(widgets)))
    paper = tf.emission == "paper"
    ramped = sum(((scale > 0) & (w.color_ramp is not None)).astype(int) for scale, w in zip(scales, widgets)) > 0

    # One widget, weighted emission: C = c (1 - e^-tau); with a colour ramp and a linear profile the
    # 1D pre-integration weights of a linear colour on a linear extinction (emission_weights).
    single = (n_lit == 1) & (not paper) & ~ramped
    if single.any():
        lit = np.stack([scale[single] > 0 for scale in scales], axis=1)
        front[single] = lit * -np.expm1(-tau[single])[:, None]
    single_ramp = (n_lit == 1) & (not paper) & ramped & linear
    if single_ramp.any():
        r = np.nonzero(single_ramp)[0]
        lit = np.stack([scales[i][r] > 0 for i in range(len(widgets))], axis=1)
        thick_f = sum(scales[i][r] * profiles[i].value(t0[r], r) for i in range(len(widgets))) * dt[r]
        thick_b = sum(scales[i][r] * profiles[i].value(t1[r], r) for i in range(len(widgets))) * dt[r]
        e_f, e_b = emission_weights(thick_f, thick_b)
        front[r], back[r] = lit * e_f[:, None], lit * e_b[:, None]

    # Linear extinction: the F/B ramp weights (paper emission: a linear colour times F, B; weighted:
    # each widget's linear opacity times F, B, for constant colours).
    ramp = linear & (n_lit > 0) & ~single & ~single_ramp & (paper | ~ramped)
    if ramp.any():
        r = np.nonzero(ramp)[0]
        a_front = np.stack([scales[i][r] * profiles[i].value(t0[r], r) for i in range(len(widgets))], axis=1)
        a_back = np.stack([scales[i][r] * profiles[i].value(t1[r], r) for i in range(len(widgets))], axis=1)
        F, B = ramp_weights(a_front.sum(axis=1) * dt[r], a_back.sum(axis=1) * dt[r])
        if paper:
            lit = np.stack([scales[i][r] for i in range(len(widgets))], axis=1)
            front[r], back[r] = lit * (dt[r] * F)[:, None], lit * (dt[r] * B)[:, None]
        else:
            front[r], back[r] = dt[r, None] * a_front * F[:, None], dt[r, None] * a_back * B[:, None]

    rest = np.nonzero((n_lit > 0) & ~single & ~single_ramp & ~ramp)[0]
    if len(rest):
        def integrand(piece, t):
            shape = t.shape
            piece_flat = np.broadcast_to(piece[:, None], shape).ravel()
            t_flat = t.ravel()
            through = np.exp(-depth_to(t_flat, piece_flat)).reshape(shape)
            x = (t - t0[piece][:, None]) / np.where(dt[piece] > 0, dt[piece], 1.0)[:, None]
            columns = []
            for scale, profile in zip(scales, profiles):
                if paper:
                    weight = scale[piece][:, None] * through
                else:
                    weight = scale[piece][:, None] * profile.value(t, piece[:, None]) * through
                columns += [weight * (1.0 - x), weight * x]
            return np.stack(columns, axis=-1)

        def depth_to(t, piece):
            return sum(scale[piece] * profile.integral(t0[piece], t, piece)
                       for scale, profile in zip(scales, profiles))

        # Past optical depth OPAQUE_DEPTH nothing more shows (exp(-40) ~ 4e-18),
        # and quadrature nodes there would miss a thin lit layer at the start.
        end = t1[rest].copy()
        deep = tau[rest] > OPAQUE_DEPTH
        end[deep] = _depth_crossing(depth_to, rest[deep], t0[rest][deep], t1[rest][deep])
        bound = np.where(paper, density[rest] * (end - t0[rest]), 1.0)
        # In batches, so that the quadrature's (intervals x nodes x widgets) arrays stay bounded
        # however many pieces a segment has (each piece is integrated on its own anyway).
        max_intervals = max(64, min(_QUADRATURE_INTERVALS, (1 << 21) // len(widgets)))
        size = max(1, max_intervals // 16)
        for first in range(0, len(rest), size):
            part = slice(first, first + size)
            both = adaptive_integrate(integrand, rest[part], t0[rest[part]], end[part],
                                      scale=bound[part], max_intervals=max_intervals)
            front[rest[part]], back[rest[part]] = both[:, 0::2], both[:, 1::2]

    piece_rgb = np.zeros((len(seg), 3))
    s_front, s_back = sf[seg] + ds[seg] * t0, sf[seg] + ds[seg] * t1
    for i, widget in enumerate(widgets):
        if widget.color_ramp is None:
            piece_rgb += (front[:, i] + back[:, i])[:, None] * np.asarray(widget.color, float)
        else:
            piece_rgb += front[:, i, None] * widget.color_at(s_front) + back[:, i, None] * widget.color_at(s_back)
    rgb, _ = composite_front_to_back(seg, n, piece_rgb, np.exp(-tau))
    return np.bincount(seg, weights=tau, minlength=n), rgb


# ----------------------------------------------------------------------------
# Adaptive quadrature

def _depth_crossing(depth_to, piece, lo, hi):
    """Parameter where the (increasing) optical depth from ``lo`` reaches OPAQUE_DEPTH."""
    a, b = lo.copy(), hi.copy()
    for _ in range(60):
        mid = 0.5 * (a + b)
        beyond = depth_to(mid, piece) >= OPAQUE_DEPTH
        a, b = np.where(beyond, a, mid), np.where(beyond, mid, b)
    return b

_NODES_8, _WEIGHTS_8 = np.polynomial.legendre.leggauss(8)
_NODES_16, _WEIGHTS_16 = np.polynomial.legendre.leggauss(16)


def adaptive_integrate(integrand, owners, lo, hi, *, scale, rtol=1e-13, max_depth=48,
                       max_intervals=1 << 20):
    """Integrate a vector-valued function of ``t`` over ``[lo, hi]`` per owner.

    ``integrand(owners, t)`` takes owner ids (k,) and points (k, q) and returns
    (k, q, c). Intervals are halved until 8- and 16-point Gauss-Legendre agree
    to ``rtol`` of the result or of ``scale`` (an upper bound of the integral,
    shared out by interval length), or down to the floating-point noise of
    ``t`` itself: a feature of width w near ``t`` is resolved to about
    ``eps |t| / w`` only, and asking for more would halve forever. Vectorized
    over all intervals at once; ``max_intervals`` bounds the work list.
    """
    owners = np.asarray(owners)
    slot = np.arange(len(owners))
    result = None
    a, b = np.asarray(lo, float), np.asarray(hi, float)
    total = b - a
    nodes = np.concatenate([_NODES_8, _NODES_16])
    for depth in range(max_depth):
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        values = integrand(owners[slot], mid[:, None] + half[:, None] * nodes)
        coarse = half[:, None] * np.einsum("kqc,q->kc", values[:, :8], _WEIGHTS_8)
        fine = half[:, None] * np.einsum("kqc,q->kc", values[:, 8:], _WEIGHTS_16)
        if result is None:
            result = np.zeros((len(owners), values.shape[2]))
        error = np.abs(fine - coarse).max(axis=1)
        size = np.abs(fine).max(axis=1)
        noise = 64 * np.finfo(float).eps * np.maximum(np.abs(a), np.abs(b)) / np.maximum(b - a, 1e-300)
        allowed = np.maximum(rtol, noise) * np.maximum(size, scale[slot] * (b - a) / total[slot])
        done = (error <= allowed) | (depth == max_depth - 1) | (2 * len(slot) > max_intervals)
        np.add.at(result, slot[done], fine[done])
        keep = ~done
        slot, a, b, mid = slot[keep], a[keep], b[keep], mid[keep]
        if len(slot) == 0:
            break
        slot, a, b = np.concatenate([slot, slot]), np.concatenate([a, mid]), np.concatenate([mid, b])
    return result


# ----------------------------------------------------------------------------
# Approximated pre-integration (pre-classification)

#: Parts one segment may take in approx mode with an error bound, on the CPU reference and in the GL
#: pass alike (addon/shaders/integrate.glsl defines MAX_PARTS to it then); a segment whose bound needs
#: more is capped, and counted (`approx_parts`).
APPROX_MAX_PARTS = 256
_SLOPE_AT_INFLECTION = math.exp(-0.5)   # max |f'| of exp(-x^2 / 2)


def approx_budget(tf: TransferFunction, error: float, ray_length: float) -> tuple:
    """``(eps, w_sigma, w_q)``: the per-unit-density budget and weights of `approx_parts`' rule.

    A pixel composites its segments front to back, so its error is at most the
    sum over its segments of ``S |dC_k| + B |dtau_k|`` (colour; ``|dtau_k|``
    alone for alpha), with ``S`` the largest shading factor and ``B`` the largest
    colour behind a segment. With ``rho = D / unit`` and ``e_sigma``, ``e_q`` the
    L1 errors of the linear interpolants of the extinction and the emission over
    the segment parameter, ``|dtau| <= rho e_sigma`` and
    ``|dC| <= rho e_q + c_max rho e_sigma e^(rho e_sigma) W`` (``W`` = 1 for weighted
    emission, ``rho`` for paper emission). Giving each segment the share
    ``error * rho / rho_L`` of the budget, where ``rho_L`` is the optical length
    of the longest ray through the mesh, every pixel stays within `error`
    when ``w_q e_q + w_sigma e_sigma <= eps = error / rho_L`` on every segment
    (then ``rho e_sigma <= error``, which bounds the exponential by ``e^error``).
    """
    error = float(error)
    if not (math.isfinite(error) and 0.0 < error <= 1.0):
        raise TransferFunctionError(f"approx mode's error bound must be in (0, 1] (a pixel's value), got {error!r}")
    length = float(ray_length) / tf.unit_distance
    if not (math.isfinite(length) and length > 0.0):
        raise ValueError(f"approx mode's error bound needs the longest ray's length (> 0), got {ray_length!r}")
    shading = tf.shading
    shade = 1.0 if shading.is_identity else shading.ambient + shading.diffuse + shading.specular
    c_max = max([_ramp_terms(w)[0] for w in tf.widgets if w.opacity > 0], default=0.0)
    paper = tf.emission == "paper"
    behind = shade * c_max * (length if paper else 1.0)
    w_sigma = max(1.0, shade * c_max * math.exp(error) * (length if paper else 1.0) + behind)
    return error / length, w_sigma, shade


def _ramp_terms(widget) -> tuple:
    """``(c_max, slope, curvature)`` of a widget's colour in ``s``: its largest component, the largest
    |dc/ds| of a component and the largest total variation of a component's dc/ds (its kinks; 0 and 0
    for a constant colour)."""
    if widget.color_ramp is None:
        return float(max(widget.color)), 0.0, 0.0
    s, rgb = np.asarray(widget.color_ramp.s, float), np.asarray(widget.color_ramp.rgb, float)
    slopes = np.zeros((len(s) + 1, 3))      # 0 beyond the end knots (the ramp is clamped there)
    if len(s) > 1:
        slopes[1:-1] = np.diff(rgb, axis=0) / np.diff(s)[:, None]
    return (float(rgb.max()), float(np.abs(slopes).max()),
            float(np.abs(np.diff(slopes, axis=0)).sum(axis=0).max()))


def approx_widget_rows(tf: TransferFunction) -> list:
    """Per widget ``(c_max, slope, curvature, 0)`` of `_ramp_terms`: the GL pass's ``wapprox`` rows."""
    return [(*_ramp_terms(w), 0.0) for w in tf.widgets]


def _crossings(lo, hi, period, phase, offset):
    """How many of ``phase + offset + k period`` lie in ``(lo, hi]``."""
    with np.errstate(over="ignore", invalid="ignore"):
        return np.floor((hi - phase - offset) / period) - np.floor((lo - phase - offset) / period)


def approx_parts(tf: TransferFunction, s_front, g_front, s_back, g_back, error: float, ray_length: float,
                 max_parts: int = APPROX_MAX_PARTS) -> tuple:
    """Parts per segment that keep every pixel of approx mode within `error`, from an a-priori bound.

    Per widget and segment (parameter ``t`` in [0, 1], ``h = 1/n``): the linear
    interpolant of a function ``f`` on ``n`` equal parts errs in L1 by at most
    ``h^2/8 K + h/2 J``, where ``K`` is the total variation of ``f'`` (its
    curvature and kinks) and ``J`` the sum of its jumps (the Peano kernel of
    linear interpolation integrates to ``(t - a)(b - t)/2 <= h^2/8`` over a
    part; a jump costs at most ``J h/2``). ``K`` and ``J`` of each widget's
    opacity along the segment are bounded in closed form (`_widget_terms`): a
    box jumps where the segment crosses its edges, a Gaussian curves at most
    ``4 e^-1/2 a_peak sqrt(2A)`` over the line (``A`` its exponent's quadratic
    coefficient in ``t``), triangle bands and trapezoids kink where ``s``
    crosses their features, sine bands curve by ``op pi^2 ds^2 / 2h^2``; the
    emission adds the colour ramp's slope and kinks. Summed with the weights of
    `approx_budget`, ``n = ceil(max(sqrt(K / 4 eps), J / eps))`` meets the share
    of every segment. The GL pass computes the same rule per fragment
    (addon/shaders/integrate.glsl, ``approx_parts``).

    Returns
    -------
    parts : (k,) int64, in ``[1, max_parts]``
    bound : (k,) float64
        The rule's error bound per unit optical length (``rho``) at ``parts``:
        a pixel errs by at most the sum of ``rho * bound`` over its segments
        (``error * rho / rho_L`` where no segment was capped).
    capped : (k,) bool
        Segments whose bound needed more than `max_parts` parts.
    """
    sf, gf, sb, gb = (np.atleast_1d(np.asarray(x, float)) for x in (s_front, g_front, s_back, g_back))
    eps, w_sigma, w_q = approx_budget(tf, error, ray_length)
    ds, dg = sb - sf, gb - gf
    curve, jumps = np.zeros(len(sf)), np.zeros(len(sf))
    for widget in tf.widgets:
        if widget.opacity <= 0:
            continue
        lo, hi = _region_interval(widget.region(), sf, ds, gf, dg)
        k = np.nonzero(hi > lo)[0]
        if len(k) == 0:
            continue
        lo, hi, s0, g0, dsk, dgk = lo[k], hi[k], sf[k], gf[k], ds[k], dg[k]
        r = widget.region()
        enter, leave = lo > 0.0, hi < 1.0

        def inside(t):   # the opacity just inside the box where the segment crosses its edge
            return widget._profile_value(np.clip(s0 + dsk * t, r[0], r[1]), np.clip(g0 + dgk * t, r[2], r[3]))

        peak = None
        if widget.kind == "gaussian":   # the Gaussian's largest value on the segment's line
            (cs, cg), (ss, sg) = widget.center, widget.sigma
            zs0, zs1, zg0, zg1 = (s0 - cs) / ss, dsk / ss, (g0 - cg) / sg, dgk / sg
            quad, lin = 0.5 * (zs1 * zs1 + zg1 * zg1), zs0 * zs1 + zg0 * zg1
            with np.errstate(divide="ignore", invalid="ignore"):
                least = 0.5 * (zs0 * zs0 + zg0 * zg0) - np.where(quad > 0, lin * lin / (4.0 * quad), 0.0)
            peak = widget.opacity * np.exp(-np.maximum(least, 0.0))
        s_a, s_b = s0 + dsk * lo, s0 + dsk * hi
        kinks, jump, q_kinks, q_jumps = _widget_terms(
            widget, tf.emission == "paper", dsk, dgk, np.minimum(s_a, s_b), np.maximum(s_a, s_b), hi - lo,
            np.where(enter, inside(lo), 0.0) + np.where(leave, inside(hi), 0.0), enter.astype(float) + leave, peak)
        curve[k] += w_sigma * kinks + w_q * q_kinks
        jumps[k] += w_sigma * jump + w_q * q_jumps
    return _parts_for(curve, jumps, eps, max_parts)


def _parts_for(curve, jumps, eps, max_parts):
    """(parts, bound, capped) of `approx_parts` from the weighted K and J sums."""
    with np.errstate(over="ignore", invalid="ignore"):
        need = np.ceil(np.maximum(np.sqrt(curve / (4.0 * eps)), jumps / eps))
    need = np.where(np.isfinite(need), need, np.inf)
    parts = np.clip(need, 1, max_parts).astype(np.int64)
    bound = curve / (8.0 * parts * parts) + jumps / (2.0 * parts)
    return parts, bound, need > max_parts


def approx_cells_capped(tf: TransferFunction, boxes, hits, error: float, ray_length: float,
                        max_parts: int = APPROX_MAX_PARTS) -> np.ndarray:
    """Cells in which some segment may need more than `max_parts` parts (the GL pass caps there).

    The rule of `approx_parts` for the worst segment a cell can hold: its ``s``
    and ``g`` spans the cell's (``boxes``: s_min, s_max, g_min, g_max per cell),
    its features all those in the cell's s range, two edge crossings of the
    widget's full opacity, a Gaussian's peak its opacity. ``hits``: per widget,
    the cells its support box meets (`bivar.core.transfer.widget_hits`).
    """
    s_min, s_max, g_min, g_max = (np.asarray(b, float) for b in boxes)
    eps, w_sigma, w_q = approx_budget(tf, error, ray_length)
    curve, jumps = np.zeros(len(s_min)), np.zeros(len(s_min))
    for widget, hit in zip(tf.widgets, hits):
        k = np.nonzero(hit)[0]
        if widget.opacity <= 0 or len(k) == 0:
            continue
        r = widget.region()
        ones = np.ones(len(k))
        # A Gaussian's box edges lie `support` deviations out: its jumps there are that much smaller.
        edge = widget.opacity * (math.exp(-0.5 * widget.support ** 2) if widget.kind == "gaussian" else 1.0)
        kinks, jump, q_kinks, q_jumps = _widget_terms(
            widget, tf.emission == "paper", s_max[k] - s_min[k], g_max[k] - g_min[k],
            np.maximum(s_min[k], r[0]), np.minimum(s_max[k], r[1]), ones, 2.0 * edge * ones, 2.0 * ones,
            widget.opacity * ones)
        curve[k] += w_sigma * kinks + w_q * q_kinks
        jumps[k] += w_sigma * jump + w_q * q_jumps
    return _parts_for(curve, jumps, eps, max_parts)[2]


def _widget_terms(widget, paper, ds, dg, s_lo, s_hi, span, jump, crossings, peak=None) -> tuple:
    """``(K, J, K_q, J_q)`` of one widget on segments: the total variation of the opacity's slope in
    t and its jumps, and the same of the emission (for its largest colour component).

    ``ds``, ``dg``: the segments' value changes; ``[s_lo, s_hi]``: the s range they cover inside the
    widget's box, over ``span`` of t; ``jump``: the opacity jumps where they cross the box's edges,
    ``crossings`` times; ``peak``: a Gaussian's largest value on their lines.
    """
    op = widget.opacity
    ads = np.abs(ds)
    zero = np.zeros(len(ads))
    kinks, slope, vary, edges = zero, zero, zero, zero    # edges: support edges inside the box (paper)
    if widget.kind == "gaussian":
        (ss, sg) = widget.sigma
        quad = 0.5 * ((ds / ss) ** 2 + (dg / sg) ** 2)
        root = np.sqrt(2.0 * quad)
        kinks = peak * np.minimum(4.0 * _SLOPE_AT_INFLECTION * root, 2.0 * quad * span)
        slope, vary = peak * root * _SLOPE_AT_INFLECTION, 2.0 * peak
    elif widget.is_banded:
        period, phase, half = widget.period, widget.phase, widget.h
        peaks = _crossings(s_lo, s_hi, period, phase, 0.0)
        narrow = half < 0.5 * period
        others = (_crossings(s_lo, s_hi, period, phase, -half) + _crossings(s_lo, s_hi, period, phase, half)
                  if narrow else _crossings(s_lo, s_hi, period, phase, 0.5 * period))
        if narrow:
            edges = others
        if widget.kind == "triangle_bands":
            slope = op * ads / half
            kinks = slope * (2.0 * peaks + (others if narrow else 2.0 * others))
        else:
            slope = op * np.pi * ads / (2.0 * half)
            kinks = op * np.pi ** 2 * ds * ds / (2.0 * half * half) * span
            if half > 0.5 * period:
                kinks = kinks + others * op * np.pi * ads * math.sin(np.pi * period / (2.0 * half)) / half
        vary = op * (peaks + others + 1.0)
    elif widget.kind in ("trapezoid", "tent"):
        (foot0, foot1), (top0, top1) = widget.s, widget.top
        widths = [w for w in (top0 - foot0, foot1 - top1) if w > 0]
        for a, b, width in ((foot0, top0, top0 - foot0), (top1, foot1, foot1 - top1)):
            if width > 0:
                for point in (a, b):
                    kinks = kinks + ((s_lo <= point) & (point <= s_hi)) * (op * ads / width)
        slope = op * ads / min(widths) if widths else zero
        vary = np.full(len(ads), 2.0 * op)
    elif widget.kind == "ramp":
        slope = np.abs(widget.line()[2] * (ds if widget.axis == "s" else dg))
        vary = slope * span
    kinks = kinks + crossings * slope
    c_max, c_slope, c_curve = _ramp_terms(widget)
    if paper:
        support = crossings + edges
        return kinks, jump, ads * (c_curve + c_slope * support), c_max * support
    return kinks, jump, c_max * kinks + op * c_curve * ads + c_slope * ads * (2.0 * vary + jump), c_max * jump


def _approx(tf, D, sf, gf, sb, gb, n_parts):
    """Approx mode with ``n_parts`` parts per segment (an int, or one per segment)."""
    n_parts = np.broadcast_to(np.asarray(n_parts, np.int64), D.shape)
    tau, rgb = np.zeros(len(D)), np.zeros((len(D), 3))
    for n in np.unique(n_parts):
        k = np.nonzero(n_parts == n)[0]
        tau[k], rgb[k] = _approx_equal(tf, D[k], sf[k], gf[k], sb[k], gb[k], int(n))
    return tau, rgb


def _approx_equal(tf, D, sf, gf, sb, gb, n_parts):
    t = np.linspace(0.0, 1.0, n_parts + 1)
    s = sf[:, None] + (sb - sf)[:, None] * t
    g = gf[:, None] + (gb - gf)[:, None] * t
    sigma = np.zeros(s.shape)
    q = np.zeros(s.shape + (3,))
    for widget in tf.widgets:
        sigma += widget.opacity_at(s, g)
        q += widget.emission_weight(s, g, tf.emission)[..., None] * widget.color_at(s)
    part = (D / n_parts / tf.unit_distance)[:, None]
    a, b = sigma[:, :-1] * part, sigma[:, 1:] * part
    F, B = ramp_weights(a, b)
    part_rgb = part[..., None] * (q[:, :-1] * F[..., None] + q[:, 1:] * B[..., None])
    part_tau = 0.5 * (a + b)
    before = np.exp(-(np.cumsum(part_tau, axis=1) - part_tau))
    return part_tau.sum(axis=1), np.einsum("kp,kpc->kc", before, part_rgb)


# ----------------------------------------------------------------------------
# The 1D pre-integrated transfer function

_GL_T = 0.5 * (_NODES_16 + 1.0)   # 16-point Gauss-Legendre on [0, 1]
_GL_W = 0.5 * _WEIGHTS_16
# Up to this optical thickness at either end of a piece its colour weights are
# integrated directly (an entire integrand with non-negative terms: exact to
# rounding, as ramp.py's own quadrature regime); beyond it, by parts with F, B.
_DIRECT_MAX = 4.0


def emission_weights(a, b):
    """Colour weights ``(E_f, E_b)`` of a piece with linear extinction and linear colour.

    On a piece of unit length whose optical thickness goes linearly from ``a``
    to ``b`` (``sigma(x) = a (1 - x) + b x``, ``phi(x) = a x + (b - a) x^2 / 2``)
    and whose colour goes linearly from ``c_f`` to ``c_b``, the emitted colour
    is ``C = c_f E_f + c_b E_b`` with

    ``E_f = int_0^1 (1 - x) sigma(x) exp(-phi(x)) dx``,
    ``E_b = int_0^1 x sigma(x) exp(-phi(x)) dx``,

    and ``E_f + E_b = 1 - exp(-(a + b) / 2)``. By parts, ``E_f = 1 - (F + B)``
    and ``E_b = F + B - exp(-(a + b)/2)``; both differences cancel where the
    piece is thin (``F + B -> 1``: all digits lost below an optical depth of
    1e-16), so there the integrals are taken as they stand. Both weights are
    >= 0.
    """
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    e_f, e_b = np.zeros(a.shape), np.zeros(a.shape)
    top = np.maximum(a, b)
    thin = (top > 0) & (top <= _DIRECT_MAX)     # a piece of zero thickness emits nothing
    at, bt = a[thin], b[thin]
    f_sum, b_sum = np.zeros(at.shape), np.zeros(at.shape)
    for x, w in zip(_GL_T, _GL_W):
        # sigma and phi written with non-negative terms only
        weight = (w * (at * (1.0 - x) + bt * x)) * np.exp(-(at * (x * (1.0 - 0.5 * x)) + bt * (0.5 * x * x)))
        f_sum += (1.0 - x) * weight
        b_sum += x * weight
    e_f[thin], e_b[thin] = f_sum, b_sum
    thick = top > _DIRECT_MAX
    if thick.any():
        F, B = ramp_weights(a[thick], b[thick])
        mean_through = F + B
        e_f[thick] = np.maximum(1.0 - mean_through, 0.0)
        e_b[thick] = np.maximum(mean_through - np.exp(-0.5 * (a[thick] + b[thick])), 0.0)
    return e_f, e_b


def _transfer1d(tf, D, sf, gf, sb, gb):
    """Pieces between the knots a segment crosses, taken at the knots themselves.

    The knots are visited in the direction of travel; a knot that the segment
    does not cross strictly sits at the segment's nearer end (a piece of zero
    length). Each piece's length is its ``s`` span over ``|s_b - s_f|``, and its
    end values are the knot's own (or the ends' samples), so a segment and its
    reverse are cut into the same pieces with the same values, mirrored.
    """
    knots, rgba = tf.transfer1d.s, tf.transfer1d.rgba
    ds = sb - sf
    backwards = ds < 0
    # Knot order along each segment: ascending when s increases, else descending.
    order_s = np.where(backwards[:, None], knots[::-1][None, :], knots[None, :])
    order_rgba = np.where(backwards[:, None, None], rgba[::-1][None], rgba[None])
    lo, hi = np.minimum(sf, sb)[:, None], np.maximum(sf, sb)[:, None]
    crossed = (order_s > lo) & (order_s < hi)
    behind = np.where(backwards[:, None], order_s >= sf[:, None], order_s <= sf[:, None])
    front, back = tf.transfer1d.sample(sf), tf.transfer1d.sample(sb)
    values = np.where(crossed[..., None], order_rgba,
                      np.where(behind[..., None], front[:, None], back[:, None]))
    values = np.concatenate([front[:, None], values, back[:, None]], axis=1)
    positions = np.concatenate([sf[:, None], np.clip(order_s, lo, hi), sb[:, None]], axis=1)
    span = np.abs(ds)
    moving = span > 0
    fraction = np.abs(np.diff(positions, axis=1)) / np.where(moving, span, 1.0)[:, None]
    fraction[~moving, 0] = 1.0       # s constant: one piece, the whole segment
    thickness = fraction * (D / tf.unit_distance)[:, None]
    a, b = values[:, :-1, 3] * thickness, values[:, 1:, 3] * thickness
    part_tau = 0.5 * (a + b)
    e_f, e_b = emission_weights(a, b)
    part_rgb = values[:, :-1, :3] * e_f[..., None] + values[:, 1:, :3] * e_b[..., None]
    before = np.exp(-(np.cumsum(part_tau, axis=1) - part_tau))
    return part_tau.sum(axis=1), np.einsum("kp,kpc->kc", before, part_rgb)
