"""High-precision reference for one segment, straight from the spec, in mpmath.

Independent of bivar's closed forms: opacity profiles are evaluated from their
definitions, breakpoints are found by brute force, and both integrals are done
by mpmath quadrature (the inner optical depth nested in the outer colour).
"""
import bisect

import mpmath as mp

mp.mp.dps = 20


def _distance_to_peak(widget, s):
    period, phase = mp.mpf(widget["period"]), mp.mpf(widget.get("phase", 0.0))
    k = mp.nint((s - phase) / period)
    return abs(s - (phase + k * period))


def _top(widget):
    if widget["type"] == "tent":
        peak = mp.mpf(widget.get("peak", (mp.mpf(widget["s"][0]) + widget["s"][1]) / 2))
        return peak, peak
    return mp.mpf(widget["top"][0]), mp.mpf(widget["top"][1])


def _region(widget):
    if widget["type"] == "gaussian":
        (s0, g0), (ss, sg), k = widget["center"], widget["sigma"], widget.get("support", 3.0)
        return (mp.mpf(s0) - k * mp.mpf(ss), mp.mpf(s0) + k * mp.mpf(ss),
                mp.mpf(g0) - k * mp.mpf(sg), mp.mpf(g0) + k * mp.mpf(sg))
    return (mp.mpf(widget["s"][0]), mp.mpf(widget["s"][1]), mp.mpf(widget["g"][0]), mp.mpf(widget["g"][1]))


def opacity(widget, s, g):
    s_lo, s_hi, g_lo, g_hi = _region(widget)
    if not (s_lo <= s <= s_hi and g_lo <= g <= g_hi):
        return mp.mpf(0)
    op = mp.mpf(widget["opacity"])
    kind = widget["type"]
    if kind == "box":
        return op
    if kind == "gaussian":
        (s0, g0), (ss, sg) = widget["center"], widget["sigma"]
        return op * mp.exp(-((s - s0) / mp.mpf(ss)) ** 2 / 2 - ((g - g0) / mp.mpf(sg)) ** 2 / 2)
    if kind in ("trapezoid", "tent"):
        top0, top1 = _top(widget)
        if s < top0:
            return op * (s - s_lo) / (top0 - s_lo)
        if s > top1:
            return op * (s_hi - s) / (s_hi - top1)
        return op
    if kind == "ramp":
        lo, hi, v = (s_lo, s_hi, s) if widget.get("axis", "s") == "s" else (g_lo, g_hi, g)
        f0, f1 = (mp.mpf(x) for x in widget.get("ends", [0, 1]))
        return op * (f0 + (f1 - f0) * (v - lo) / (hi - lo))
    h = mp.mpf(widget.get("half_width", widget["period"] / 2))
    d = _distance_to_peak(widget, s)
    if kind == "triangle_bands":
        return op * max(mp.mpf(0), 1 - d / h)
    return op * mp.cos(mp.pi * d / (2 * h)) ** 2 if d < h else mp.mpf(0)


def _breakpoints(widgets, sf, gf, sb, gb):
    """Parameters t in (0, 1) where some profile has a kink or a jump."""
    points = {mp.mpf(0), mp.mpf(1)}
    ds, dg = sb - sf, gb - gf
    for w in widgets:
        s_lo, s_hi, g_lo, g_hi = _region(w)
        for v0, dv, bounds in ((sf, ds, (s_lo, s_hi)), (gf, dg, (g_lo, g_hi))):
            if dv != 0:
                points.update((b - v0) / dv for b in bounds)
        if w["type"] in ("trapezoid", "tent") and ds != 0:
            points.update((k - sf) / ds for k in _top(w))
        if w.get("color_ramp") and ds != 0:   # the colour's kinks
            points.update((mp.mpf(k) - sf) / ds for k in w["color_ramp"]["s"])
        if w["type"] in ("triangle_bands", "sine_bands") and ds != 0:
            period, phase = mp.mpf(w["period"]), mp.mpf(w.get("phase", 0.0))
            h = mp.mpf(w.get("half_width", w["period"] / 2))
            lo, hi = min(sf, sb), max(sf, sb)
            k = mp.floor((lo - phase) / period) - 1
            while phase + k * period - period <= hi:
                for offset in (0, -h, h, period / 2):
                    points.add((phase + k * period + offset - sf) / ds)
                k += 1
    return sorted(p for p in points if 0 <= p <= 1)


def color(widget, s, c):
    """Channel c of a widget's colour at s: its colour ramp (linear between knots, clamped), else `color`."""
    ramp = widget.get("color_ramp")
    if ramp is None:
        return mp.mpf(widget["color"][c])
    knots, rgb = [mp.mpf(k) for k in ramp["s"]], [mp.mpf(v[c]) for v in ramp["rgb"]]
    if s <= knots[0]:
        return rgb[0]
    for k in range(len(knots) - 1):
        if s <= knots[k + 1]:
            return rgb[k] + (rgb[k + 1] - rgb[k]) * (s - knots[k]) / (knots[k + 1] - knots[k])
    return rgb[-1]


def segment(tf: dict, D, sf, gf, sb, gb):
    """(tau, [r, g, b]) of one segment for a transfer-function dict, as mpf."""
    widgets = [w for w in tf["widgets"]]
    u = mp.mpf(tf.get("unit_distance", 1.0))
    paper = tf.get("emission", "weighted") == "paper"
    D, sf, gf, sb, gb = (mp.mpf(x) for x in (D, sf, gf, sb, gb))
    if D == 0:
        return mp.mpf(0), [mp.mpf(0)] * 3
    points = _breakpoints(widgets, sf, gf, sb, gb)

    def values(t):
        s, g = sf + (sb - sf) * t, gf + (gb - gf) * t
        return [opacity(w, s, g) for w in widgets]

    def sigma(t):
        return sum(values(t)) * D / u

    # Optical depth at each breakpoint, then inside a piece on demand.
    depth_at = [mp.mpf(0)]
    for a, b in zip(points[:-1], points[1:]):
        depth_at.append(depth_at[-1] + mp.quad(sigma, [a, b]))

    known = {}  # piece -> sorted [(t, depth)] already computed

    def depth(t, piece):
        # Start from the nearest parameter below t whose depth is known: the
        # colour channels share nodes, and later nodes fall between earlier ones.
        table = known.setdefault(piece, [(points[piece], depth_at[piece])])
        k = bisect.bisect_right(table, (t, mp.inf)) - 1
        t_known, d_known = table[k]
        if t_known == t:
            return d_known
        value = d_known + mp.quad(sigma, [t_known, t], method="gauss-legendre")
        table.insert(k + 1, (t, value))
        return value

    rgb = [mp.mpf(0)] * 3
    for piece, (a, b) in enumerate(zip(points[:-1], points[1:])):
        if depth_at[piece] > 80:  # exp(-80): far below float64 resolution of the result
            break
        for c in range(3):
            def integrand(t, c=c):
                weights = values(t)
                s = sf + (sb - sf) * t
                q = sum((1 if (paper and a_i > 0) else (0 if paper else a_i)) * color(w, s, c)
                        for a_i, w in zip(weights, widgets))
                return q * D / u * mp.exp(-depth(t, piece)) if q else mp.mpf(0)
            # Gauss-Legendre is fast on these smooth pieces; a piece that turns
            # opaque needs tanh-sinh for its steep exp(-tau).
            steep = depth_at[piece + 1] - depth_at[piece] > 4
            rgb[c] += mp.quad(integrand, [a, b], method="tanh-sinh" if steep else "gauss-legendre")
    return depth_at[-1], rgb


def approx_segment(tf: dict, D, sf, gf, sb, gb, n_parts):
    """The spec's approx mode in high precision: sampled ends, linear parts."""
    widgets = tf["widgets"]
    u = mp.mpf(tf.get("unit_distance", 1.0))
    paper = tf.get("emission", "weighted") == "paper"
    D, sf, gf, sb, gb = (mp.mpf(x) for x in (D, sf, gf, sb, gb))
    samples = []
    for k in range(n_parts + 1):
        t = mp.mpf(k) / n_parts
        weights = [opacity(w, sf + (sb - sf) * t, gf + (gb - gf) * t) for w in widgets]
        q = [sum((1 if (paper and a > 0) else (0 if paper else a)) * w["color"][c]
                 for a, w in zip(weights, widgets)) / u for c in range(3)]
        samples.append((sum(weights) / u, q))
    h = D / n_parts
    depth, rgb = mp.mpf(0), [mp.mpf(0)] * 3
    for (s0, q0), (s1, q1) in zip(samples[:-1], samples[1:]):
        for c in range(3):
            rgb[c] += mp.exp(-depth) * mp.quad(
                lambda x: ((1 - x) * q0[c] + x * q1[c]) * h * mp.exp(-h * (s0 * x + (s1 - s0) * x * x / 2)), [0, 1])
        depth += h * (s0 + s1) / 2
    return depth, rgb


def transfer1d_segment(tf: dict, D, sf, sb):
    """Exact 1D pre-integrated segment (mode 1d) in high precision."""
    knots = [mp.mpf(x) for x in tf["transfer1d"]["s"]]
    rgba = [[mp.mpf(v) for v in row] for row in tf["transfer1d"]["rgba"]]
    u = mp.mpf(tf.get("unit_distance", 1.0))
    D, sf, sb = mp.mpf(D), mp.mpf(sf), mp.mpf(sb)

    def sample(s, c):
        if s <= knots[0]:
            return rgba[0][c]
        if s >= knots[-1]:
            return rgba[-1][c]
        for k in range(len(knots) - 1):
            if knots[k] <= s <= knots[k + 1]:
                x = (s - knots[k]) / (knots[k + 1] - knots[k])
                return (1 - x) * rgba[k][c] + x * rgba[k + 1][c]

    points = [mp.mpf(0), mp.mpf(1)]
    if sb != sf:
        points += [(k - sf) / (sb - sf) for k in knots if 0 < (k - sf) / (sb - sf) < 1]
    points.sort()

    def sigma(t):
        return sample(sf + (sb - sf) * t, 3) * D / u

    def depth(t):
        return mp.quad(sigma, [p for p in points if p < t] + [t])

    tau = mp.quad(sigma, points)
    rgb = [mp.quad(lambda t, c=c: sample(sf + (sb - sf) * t, c) * sigma(t) * mp.exp(-depth(t)), points)
           for c in range(3)]
    return tau, rgb
