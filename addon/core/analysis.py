"""Numbers about a mesh: a summary, band-frequency limits, the (s, g) histogram.

The band-frequency analysis follows the idea of the bivariate pre-integration
paper's Section 6.3: the closed forms for periodic (band) widgets assume that
a cell sees at most one band peak, so the band frequency a mesh supports is
limited by the largest range of ``s`` over the vertices of one cell.
"""
from __future__ import annotations

import numpy as np

from .mesh import TetMesh

# The 6 edges of a tet as pairs of local vertex columns.
_TET_EDGES = np.array([[0, 1], [0, 2], [0, 3], [1, 2], [1, 3], [2, 3]])


def unique_edges(tets: np.ndarray, n_points: int | None = None) -> np.ndarray:
    """The distinct edges of a tet mesh.

    Parameters
    ----------
    tets : (m, 4) int array
    n_points : int, optional
        Upper bound of the indices (default: max index + 1).

    Returns
    -------
    (e, 2) int64, each row sorted (smaller index first), rows sorted.
    """
    tets = np.asarray(tets, dtype=np.int64)
    if len(tets) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.sort(tets[:, _TET_EDGES].reshape(-1, 2), axis=1)
    n = int(n_points if n_points is not None else pairs.max() + 1)
    keys = np.unique(pairs[:, 0] * n + pairs[:, 1])  # n**2 < 2**63 for any mesh that fits in memory
    return np.stack([keys // n, keys % n], axis=1)


def _used_points(mesh: TetMesh) -> np.ndarray:
    """Indices of the points used by at least one non-degenerate tet."""
    used = np.zeros(mesh.n_points, dtype=bool)
    used[mesh.tets[~mesh.degenerate].ravel()] = True
    return np.flatnonzero(used)


def mesh_summary(mesh: TetMesh) -> dict:
    """Plain-number summary of a mesh, for the CLI and the import report.

    Parameters
    ----------
    mesh : TetMesh

    Returns
    -------
    dict with keys
        ``points``, ``tets``, ``degenerate`` (ints); ``bounds`` ((3, 2)
        nested list, min and max per axis, over all points);
        ``bbox_diagonal``; ``scalar_name``; ``s_range`` and ``g_range``
        ([min, max] over the points used by non-degenerate tets, or over
        all points if there are none); ``edges`` (number of distinct edges)
        and ``mean_edge_length`` (over the distinct edges of all tets,
        degenerate ones included, so zero-length edges of collapsed cells
        count); ``notes``.
    """
    pts = mesh.points
    used = _used_points(mesh)
    if len(used) == 0:
        used = np.arange(mesh.n_points)
    edges = unique_edges(mesh.tets, mesh.n_points)
    lengths = np.linalg.norm(pts[edges[:, 1]] - pts[edges[:, 0]], axis=1)
    s, g = mesh.scalar[used], mesh.gmag[used]
    return {
        "points": int(mesh.n_points),
        "tets": int(mesh.n_tets),
        "degenerate": int(np.count_nonzero(mesh.degenerate)),
        "bounds": np.stack([pts.min(axis=0), pts.max(axis=0)], axis=1).tolist(),
        "bbox_diagonal": float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0))),
        "scalar_name": mesh.scalar_name,
        "s_range": [float(s.min()), float(s.max())],
        "g_range": [float(g.min()), float(g.max())],
        "edges": int(len(edges)),
        "mean_edge_length": float(lengths.mean()) if len(lengths) else 0.0,
        "notes": list(mesh.notes),
    }


def cell_scalar_ranges(mesh: TetMesh) -> np.ndarray:
    """``max - min`` of ``s`` over the 4 vertices of every non-degenerate tet.

    Returns
    -------
    (k,) float64, k = number of non-degenerate tets
    """
    vals = mesh.scalar[mesh.tets[~mesh.degenerate]]
    return vals.max(axis=1) - vals.min(axis=1)


def max_single_peak_frequency(mesh: TetMesh, *, percentile: float = 100.0) -> float:
    """Highest band frequency (1 / period, in units of 1/s) at which no cell
    can hold two band peaks, whatever the phase.

    Along a segment inside a tet, ``s`` stays within the cell's vertex range
    ``[s_min, s_max]`` of width ``r``. Band peaks sit at ``phase + k *
    period``. A closed interval of width ``r`` contains at most one peak for
    every phase if and only if ``r < period``; at ``period == r`` a phase
    that puts a peak on ``s_min`` puts the next one on ``s_max``. So the
    condition on the frequency ``f = 1 / period`` is ``f < 1 / r_max``:
    the value returned, ``1 / r_max``, is a **strict** (supremum) bound,
    every lower frequency is safe and it is not.

    Parameters
    ----------
    mesh : TetMesh
    percentile : float
        100 (default) uses the largest cell range: the bound holds for all
        non-degenerate cells. A lower value (e.g. 99) uses that percentile
        of the cell ranges instead, giving the frequency at which that share
        of the cells is safe; for information only.

    Returns
    -------
    float
        ``1 / r``; ``inf`` if every non-degenerate cell has a constant
        ``s`` (or there is none).
    """
    ranges = cell_scalar_ranges(mesh)
    if len(ranges) == 0:
        return float("inf")
    r = float(np.max(ranges)) if percentile >= 100 else float(np.percentile(ranges, percentile))
    return float("inf") if r <= 0 else 1.0 / r


def band_frequency_report(mesh: TetMesh) -> dict:
    """Both band-frequency bounds and the cell ranges behind them.

    Returns
    -------
    dict with keys
        ``max_frequency`` (strict bound for every cell, see
        `max_single_peak_frequency`), ``min_period`` (its inverse, the
        largest cell range), ``frequency_p99`` and ``period_p99`` (the same
        at the 99th percentile of cells), ``cells`` (non-degenerate tets
        considered), ``s_range`` (the mesh's [min, max] of ``s``) and
        ``max_bands_over_range`` (how many periods of the strict bound fit
        in the mesh's s range).
    """
    ranges = cell_scalar_ranges(mesh)
    f_all = max_single_peak_frequency(mesh)
    f_99 = max_single_peak_frequency(mesh, percentile=99.0)
    s = mesh.scalar[_used_points(mesh)] if len(ranges) else mesh.scalar
    span = float(s.max() - s.min())
    return {
        "max_frequency": f_all,
        "min_period": 1.0 / f_all if f_all > 0 else float("inf"),
        "frequency_p99": f_99,
        "period_p99": 1.0 / f_99 if f_99 > 0 else float("inf"),
        "cells": int(len(ranges)),
        "s_range": [float(s.min()), float(s.max())],
        "max_bands_over_range": span * f_all if np.isfinite(f_all) else float("inf"),
    }


def histogram2d(mesh: TetMesh, bins=(256, 128), s_range=None, g_range=None):
    """Histogram of the per-vertex ``(s, g)`` pairs, for transfer-function design.

    Only points used by at least one non-degenerate tet are counted, each
    once (points that are never rendered would only mislead).

    Parameters
    ----------
    mesh : TetMesh
    bins : (int, int)
        Number of bins along ``s`` and along ``g``.
    s_range, g_range : (float, float), optional
        Histogram limits; values outside are not counted. Default: the data's
        min and max (numpy widens a zero-width range to +-0.5).

    Returns
    -------
    counts : (bins[0], bins[1]) int64, ``counts[i, j]`` for s bin i, g bin j
    s_edges : (bins[0] + 1,) float64
    g_edges : (bins[1] + 1,) float64
    """
    used = _used_points(mesh)
    s, g = mesh.scalar[used], mesh.gmag[used]
    if s_range is None:
        s_range = (float(s.min()), float(s.max())) if len(s) else (0.0, 1.0)
    if g_range is None:
        g_range = (float(g.min()), float(g.max())) if len(g) else (0.0, 1.0)
    s_range, g_range = _widen(s_range), _widen(g_range)
    counts, s_edges, g_edges = np.histogram2d(s, g, bins=bins, range=[s_range, g_range])
    return counts.astype(np.int64), s_edges, g_edges


def _widen(r):
    lo, hi = float(r[0]), float(r[1])
    return (lo - 0.5, hi + 0.5) if lo == hi else (lo, hi)


#: A banded widget is reported as finer than the mesh when more than this share of the cells it covers
#: spans a whole period (the 99% that `bivar info` prints as "99% of cells").
BAND_WARNING_SHARE = 0.01


def band_warnings(mesh: TetMesh, tf) -> list:
    """The banded widgets of `tf` whose bands are finer than `mesh` resolves, named: one line (none if none).

    A cell whose vertex range of ``s`` is a whole period or more can hold two
    band peaks (`max_single_peak_frequency`): the bands merge into a blur
    there. Among the cells whose (s, g) box meets the widget's region, a
    widget is reported when more than `BAND_WARNING_SHARE` of them do; the
    line says which share and the period that keeps 99% of them to one peak
    (for several widgets, the range of each over them).
    """
    banded = [(k, w) for k, w in enumerate(tf.widgets) if getattr(w, "is_banded", False)]
    if not banded:
        return []
    tets = mesh.tets[~mesh.degenerate]
    s, g = mesh.scalar[tets], mesh.gmag[tets]
    s_lo, s_hi, g_lo, g_hi = s.min(axis=1), s.max(axis=1), g.min(axis=1), g.max(axis=1)
    found = []
    for k, widget in banded:
        ws0, ws1, wg0, wg1 = widget.region()
        covered = (s_hi >= ws0) & (s_lo <= ws1) & (g_hi >= wg0) & (g_lo <= wg1)
        ranges = (s_hi - s_lo)[covered]
        if len(ranges) == 0:
            continue
        share = float(np.mean(ranges >= widget.period))
        if share > BAND_WARNING_SHARE:
            found.append((k, widget, share, len(ranges), float(np.percentile(ranges, 99.0))))
    if len(found) == 1:
        k, widget, share, cells, needed = found[0]
        return [f"widget {k} ({widget.kind}): period {widget.period:.4g} is finer than the mesh resolves: "
                f"{100 * share:.1f}% of the {cells:,} cells it covers span a whole period, where neighbouring "
                f"bands merge; a period above {needed:.4g} keeps 99% of them to one band (bivar info prints the "
                "mesh's limits)"]
    if not found:
        return []

    def span(values, form):
        lo, hi = min(values), max(values)
        return f"{lo:{form}}" if f"{lo:{form}}" == f"{hi:{form}}" else f"{lo:{form}} to {hi:{form}}"

    names = ", ".join(f"{k} ({w.kind})" for k, w, *_ in found)
    return [f"widgets {names}: periods {span([w.period for _, w, *_ in found], '.4g')} are finer than the mesh "
            f"resolves: {span([100 * f[2] for f in found], '.1f')}% of the cells each covers span a whole period, "
            f"where neighbouring bands merge; periods above {span([f[4] for f in found], '.4g')} keep 99% of them "
            "to one band (bivar info prints the mesh's limits)"]
