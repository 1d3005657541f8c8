"""A starter transfer function read off a mesh's (s, g) histogram: something worth seeing at once.

Boundaries between materials or flow regions are where the gradient is high
at values that are distinct (Kindlmann and Durkin's observation, which the
paper's widgets build on). The homogeneous regions in between, low gradient
at any value, are what hides them. So the starter function:

1. histograms (s, g) over the mesh's volume (what a ray crosses, not how
   finely the mesh is cut there), from points spread over every cell;
2. follows the mean gradient as a function of s and takes its highest
   separated peaks, those clearly above the typical gradient: the boundaries
   (a smooth field with fewer than two gets thin shells at the quartiles of
   s as well, like iso-surfaces);
3. puts a Gaussian widget on each peak, as wide in s as the peak and centred on
   the gradient found there, narrow enough in g that g = 0 (the homogeneous
   regions) stays nearly transparent;
4. colours the widgets along a perceptual ramp by their value of s, so colour
   still tells values apart;
5. calibrates each opacity so that a ray through the mesh gets an optical
   depth of about `TARGET_DEPTH` from it, whatever the mesh's size and
   units (``unit_distance`` is half the mesh's diagonal);
6. adds the same peaks as a 1D transfer function (for ``--mode 1d``), its
   opacities scaled by the share of each value range the widget takes up.
"""
from __future__ import annotations

import numpy as np

from .mesh import TetMesh, signed_volumes
from .errors import TransferFunctionError
from .transfer import FORMAT, parse_transfer_function

#: Up to this many widgets.
MAX_WIDGETS = 3
#: Histogram bins along s and g.
BINS = (128, 64)
#: A peak must rise this much above the median mean gradient to count as a boundary.
PEAK_RATIO = 1.25
#: Peaks closer than this share of the s range are one boundary.
MIN_SEPARATION = 0.08
#: The optical depth a ray through the mesh gets from one widget.
TARGET_DEPTH = 1.2
#: A perceptual ramp (plasma, from 0.3 to 1: bright on dark and light backgrounds), by s.
RAMP = np.array([[0.57, 0.05, 0.64], [0.80, 0.28, 0.47], [0.95, 0.52, 0.29], [0.99, 0.75, 0.16],
                 [0.94, 0.98, 0.13]])


def ramp_colour(t: float) -> list:
    """The ramp's linear RGB at ``t`` in [0, 1]."""
    x = np.clip(t, 0.0, 1.0) * (len(RAMP) - 1)
    k = min(int(x), len(RAMP) - 2)
    return [round(float(v), 4) for v in RAMP[k] + (x - k) * (RAMP[k + 1] - RAMP[k])]


def _smooth(values, passes=2):
    out = np.asarray(values, dtype=np.float64)
    for _ in range(passes):
        padded = np.pad(out, 1, mode="edge")
        out = 0.25 * padded[:-2] + 0.5 * padded[1:-1] + 0.25 * padded[2:]
    return out


#: About this many (s, g) samples in all: under a second for any mesh.
SAMPLES = 1_000_000


def _samples(mesh: TetMesh):
    """(s, g, weight) where rays meet the mesh: points spread uniformly over the volume.

    s and g are linear inside a cell (what a ray integrates), so each cell
    gives points uniform in it (barycentric weights from a flat Dirichlet
    law), weighted by its volume: the volume's distribution of (s, g). A few
    fixed points per cell (quadrature) would leave gaps in s on coarse
    meshes, where a cell spans much of a boundary. Fixed seed: the same mesh
    gives the same function.
    """
    rng = np.random.default_rng(0)
    tets = mesh.live_tets
    per_cell = int(np.clip(SAMPLES // max(len(tets), 1), 1, 32))
    if len(tets) > SAMPLES:
        tets = tets[rng.choice(len(tets), SAMPLES, replace=False)]
    bary = rng.exponential(size=(len(tets), per_cell, 4))
    bary /= bary.sum(axis=2, keepdims=True)
    s = np.einsum("ckv,cv->ck", bary, mesh.scalar[tets]).ravel()
    g = np.einsum("ckv,cv->ck", bary, mesh.gmag[tets]).ravel()
    volume = np.repeat(np.abs(signed_volumes(mesh.points, tets)) / per_cell, per_cell)
    ok = np.isfinite(s) & np.isfinite(g) & np.isfinite(volume)
    return s[ok], g[ok], volume[ok]


def _peaks(profile, populated, n_max, min_gap):
    """Indices of the highest local maxima of `profile` among `populated` bins, at least `min_gap` apart."""
    p = np.where(populated, profile, -np.inf)
    left = np.concatenate([[-np.inf], p[:-1]])
    right = np.concatenate([p[1:], [-np.inf]])
    candidates = np.flatnonzero(populated & (p >= left) & (p >= right))
    chosen = []
    for k in candidates[np.argsort(-p[candidates], kind="stable")]:
        if all(abs(k - c) >= min_gap for c in chosen):
            chosen.append(int(k))
        if len(chosen) == n_max:
            break
    return chosen


def starter_transfer_function(mesh: TetMesh, *, max_widgets: int = MAX_WIDGETS, s_range=None,
                              g_max=None) -> dict:
    """A ``bivar-tf/1`` document (JSON-ready, validated) that shows `mesh`'s boundaries; see the module.

    `s_range` and `g_max` (a time series' ranges over all steps) replace the
    histogram's own range, so that the function means the same at every step.
    """
    s, g, volume = _samples(mesh)
    if len(s) == 0 or not volume.sum() > 0:
        raise TransferFunctionError("starter transfer function: the mesh has no cell with a volume to show")
    def distinct(lo, hi):
        return hi - lo > 1e-9 * max(abs(lo), abs(hi), 1e-300)

    s_lo, s_hi = (float(v) for v in (np.quantile(s, [0.002, 0.998]) if s_range is None else s_range))
    if not distinct(s_lo, s_hi):
        s_lo, s_hi = float(s.min()), float(s.max())
    if not distinct(s_lo, s_hi):   # a constant field: one widget over its value, all gradients
        span = max(abs(s_lo), abs(s_hi), 1e-300) * 1e-3
        s_lo, s_hi = s_lo - span, s_hi + span
    g_hi = (float(np.quantile(g, 0.995)) or float(g.max()) if g_max is None else float(g_max)) or 1.0
    counts, s_edges, g_edges = np.histogram2d(s, g, bins=BINS, range=[[s_lo, s_hi], [0.0, g_hi]], weights=volume)
    s_mid, g_mid = 0.5 * (s_edges[1:] + s_edges[:-1]), 0.5 * (g_edges[1:] + g_edges[:-1])
    ds = s_edges[1] - s_edges[0]
    per_s = counts.sum(axis=1)
    populated = per_s > 1e-3 * per_s.max()
    mean_g = _smooth(np.divide(counts @ g_mid, per_s, out=np.zeros_like(per_s), where=per_s > 0))
    typical = float(np.median(mean_g[populated]))
    peaks = _peaks(mean_g, populated, max_widgets, max(2, int(MIN_SEPARATION * BINS[0])))
    total = float(volume.sum())
    widgets, knots = [], []

    def add(k, sigma_s, g0, sigma_g):
        # The volume share the widget covers, weighted by its profile: its optical depth
        # along a ray of half the diagonal is opacity x share (unit_distance = that length).
        along_s = np.exp(-0.5 * ((s_mid - s_mid[k]) / sigma_s) ** 2)
        share = float(np.sum(counts * along_s[:, None] * np.exp(-0.5 * ((g_mid - g0) / sigma_g) ** 2))) / total
        opacity = float(np.clip(TARGET_DEPTH / max(share, 1e-6), 0.5, 1e3))
        colour = ramp_colour((s_mid[k] - s_lo) / (s_hi - s_lo))
        widgets.append({"type": "gaussian", "center": [float(s_mid[k]), g0], "sigma": [sigma_s, sigma_g],
                        "support": 3.0, "color": colour, "opacity": round(opacity, 4)})
        in_s = float(np.sum(counts * along_s[:, None])) / total
        knots.append((float(s_mid[k]), sigma_s, colour, opacity * share / max(in_s, 1e-12)))

    strong = sorted(k for k in peaks if mean_g[k] >= PEAK_RATIO * typical)
    for k in strong:
        # Width in s: where the mean gradient falls to halfway between the peak and typical.
        half = 0.5 * (mean_g[k] + typical)
        lo = k
        while lo > 0 and populated[lo - 1] and mean_g[lo - 1] > half:
            lo -= 1
        hi = k
        while hi < BINS[0] - 1 and populated[hi + 1] and mean_g[hi + 1] > half:
            hi += 1
        sigma_s = float(np.clip(0.5 * (hi - lo + 1) * ds, 3.0 * ds, 0.1 * (s_hi - s_lo)))
        # In g: centred on the gradient at this value, at most centre / 2.5 wide, so that
        # g = 0 gets under exp(-3) of the peak opacity.
        row = counts[max(lo, k - 1):min(hi, k + 1) + 1].sum(axis=0)
        g0 = float(mean_g[k])
        spread = float(np.sqrt(np.sum(row * (g_mid - g0) ** 2) / max(row.sum(), 1e-300)))
        add(k, sigma_s, g0, float(np.clip(spread, 0.1 * g0, g0 / 2.5)) if g0 > 0 else 0.1 * g_hi)
    if len(strong) < 2:
        # A smooth field with at most one boundary to pick out: thin shells at the
        # quartiles of the volume's values too, like iso-surfaces, whatever the gradient;
        # not where the field is homogeneous (mean gradient under a tenth of the top).
        cumulative = np.cumsum(per_s) / per_s.sum()
        gap = MIN_SEPARATION * BINS[0]
        for q in np.linspace(0, 1, max_widgets + 2)[1:-1]:
            k = min(int(np.searchsorted(cumulative, q)), BINS[0] - 1)
            if len(widgets) < max_widgets and all(abs(k - j) >= gap for j in strong) and \
                    mean_g[k] >= 0.1 * g_hi:
                add(k, 3.0 * ds, 0.5 * g_hi, 2.0 * g_hi)
    if not widgets:   # homogeneous throughout (a constant field): one shell at the highest peak
        add(peaks[0] if peaks else BINS[0] // 2, 3.0 * ds, 0.5 * g_hi, 2.0 * g_hi)
    doc = {"format": FORMAT, "unit_distance": 0.5 * mesh.bbox_diagonal,
           "widgets": widgets, "transfer1d": _transfer1d(knots, s_lo, s_hi),
           "shading": {"ambient": 0.45, "diffuse": 0.55}}
    parse_transfer_function(doc)   # what we hand out is valid
    return doc


def _transfer1d(peaks, s_lo, s_hi) -> dict:
    """Tents at the peaks (0 at +-2 sigma), their maximum where they overlap, as strictly increasing knots."""
    xs = []
    for x in sorted({x for s0, sig, _, _ in peaks for x in (s0 - 2 * sig, s0, s0 + 2 * sig)} | {s_lo, s_hi}):
        # knots stay apart in float32 (Blender stores them so): 1e-5 of the range at least
        if not xs or x - xs[-1] > 1e-5 * (s_hi - s_lo):
            xs.append(x)
    rgba = []
    for x in xs:
        best = max(peaks, key=lambda p: p[3] * max(0.0, 1.0 - abs(x - p[0]) / (2 * p[1])))
        alpha = best[3] * max(0.0, 1.0 - abs(x - best[0]) / (2 * best[1]))
        rgba.append(list(best[2]) + [round(alpha, 6)])
    return {"s": xs, "rgba": rgba}
