"""Mesh summary, band-frequency bounds, (s, g) histogram and its figure."""
from __future__ import annotations


import numpy as np
import pytest

from bivar.core.analysis import (band_frequency_report, cell_scalar_ranges, histogram2d,
                                 max_single_peak_frequency, mesh_summary, unique_edges)
from bivar.core.mesh import build_mesh
from bivar.io.readers import read_plot3d
from support import SAMPLES



def _small_mesh():
    """Two tets sharing face 0-1-2, a sliver on that face, an unused point."""
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, -2], [5, 5, 5],
                    [0.3, 0.3, 1e-14]], float)
    tets = np.array([[0, 1, 2, 3], [0, 2, 1, 4], [0, 1, 2, 6]])
    s = np.array([0.0, 1.0, 0.0, 1.0, 0.0, 42.0, -100.0])
    return build_mesh(pts, tets, s, scalar_name="s")


def test_unique_edges():
    edges = unique_edges(np.array([[0, 1, 2, 3], [0, 2, 1, 4]]))
    assert len(edges) == 9  # 6 + 6 - 3 shared
    assert edges.tolist() == sorted(edges.tolist())
    assert np.all(edges[:, 0] < edges[:, 1])


def test_mesh_summary_by_hand():
    m = _small_mesh()
    info = mesh_summary(m)
    assert (info["points"], info["tets"], info["degenerate"]) == (7, 3, 1)
    assert info["bounds"] == [[0, 5], [0, 5], [-2, 5]]
    # s and g over points of non-degenerate tets only: not 42 (unused) or -100 (sliver).
    assert info["s_range"] == [0.0, 1.0]
    assert info["g_range"][0] == pytest.approx(1.0)
    assert info["g_range"][1] == pytest.approx(np.sqrt(2.0))
    # 9 edges of the 2 tets + 3 new sliver edges (to point 6).
    assert info["edges"] == 12
    lengths = [1, 1, 1, 2, np.sqrt(2), np.sqrt(2), np.sqrt(2), np.sqrt(5), np.sqrt(5)]
    p6 = np.array([0.3, 0.3, 1e-14])
    lengths += [np.linalg.norm(p6 - q) for q in ([0, 0, 0], [1, 0, 0], [0, 1, 0])]
    assert info["mean_edge_length"] == pytest.approx(np.mean(lengths), rel=1e-12)
    assert info["scalar_name"] == "s"


def _peaks_in(lo, hi, period, phase):
    """Number of points phase + k*period in the closed interval [lo, hi]."""
    k_lo = np.ceil((lo - phase) / period - 1e-12)
    k_hi = np.floor((hi - phase) / period + 1e-12)
    return int(max(0, k_hi - k_lo + 1))


def test_max_single_peak_frequency_is_a_strict_bound():
    m = _small_mesh()
    ranges = cell_scalar_ranges(m)
    assert ranges.tolist() == [1.0, 1.0]  # the sliver (range 100) is left out
    f = max_single_peak_frequency(m)
    assert f == pytest.approx(1.0)
    # Just below the bound no phase puts two peaks in a cell...
    period = 1.0 / (0.999 * f)
    for phase in np.linspace(0, period, 101):
        assert _peaks_in(0.0, 1.0, period, phase) <= 1
    # ...at the bound, phase 0 puts peaks on both ends of s in [0, 1].
    assert _peaks_in(0.0, 1.0, 1.0 / f, 0.0) == 2


def test_frequency_percentile_and_constant_field():
    rng = np.random.default_rng(7)
    n = 1000
    pts = rng.normal(size=(4 * n, 3))
    tets = np.arange(4 * n).reshape(n, 4)
    s = np.repeat(rng.uniform(0, 1, n), 4) + np.tile([0, 0, 0, 1.0], n) * rng.uniform(0.1, 2, n).repeat(4)
    m = build_mesh(pts, tets, s, scalar_name="s")
    r = cell_scalar_ranges(m)
    assert max_single_peak_frequency(m) == pytest.approx(1 / r.max())
    assert max_single_peak_frequency(m, percentile=99) == pytest.approx(1 / np.percentile(r, 99))
    assert max_single_peak_frequency(m, percentile=99) > max_single_peak_frequency(m)
    flat = build_mesh(pts, tets, np.zeros(4 * n), scalar_name="zero")
    assert max_single_peak_frequency(flat) == float("inf")


def test_histogram2d_counts_only_rendered_points():
    m = _small_mesh()
    counts, s_edges, g_edges = histogram2d(m, bins=(4, 3))
    assert counts.shape == (4, 3) and s_edges.shape == (5,) and g_edges.shape == (4,)
    assert counts.sum() == 5  # points 0..4; not the unused point 5 nor the sliver's apex 6
    assert s_edges[0] == 0.0 and s_edges[-1] == 1.0
    # The g = sqrt(2) vertex (point 3, s = 1) sits in the last bin of both axes.
    assert counts[-1, -1] == 1
    counts, _, _ = histogram2d(m, bins=(2, 2), s_range=(0.5, 2.0))
    assert counts.sum() == 2  # only the s = 1 points


@pytest.fixture(scope="module")
def bluntfin():
    return read_plot3d(SAMPLES / "bluntfin" / "bluntfinxyz.bin", SAMPLES / "bluntfin" / "bluntfinq.bin")


def test_bluntfin_analysis(bluntfin):
    info = mesh_summary(bluntfin)
    assert (info["points"], info["tets"], info["degenerate"]) == (40960, 224874, 213)
    assert info["s_range"][0] == pytest.approx(0.1926, abs=1e-4)
    # 37,479 hexes: the structured edges plus 3 face diagonals per hex face
    # and a body diagonal per cell.
    nx, ny, nz = 40, 32, 32
    grid_edges = (nx - 1) * ny * nz + nx * (ny - 1) * nz + nx * ny * (nz - 1)
    face_diags = (nx - 1) * (ny - 1) * nz + (nx - 1) * ny * (nz - 1) + nx * (ny - 1) * (nz - 1)
    assert info["edges"] == grid_edges + face_diags + (nx - 1) * (ny - 1) * (nz - 1)
    rep = band_frequency_report(bluntfin)
    ranges = cell_scalar_ranges(bluntfin)
    assert rep["cells"] == 224874 - 213
    assert rep["max_frequency"] == pytest.approx(1 / ranges.max())
    assert rep["frequency_p99"] > rep["max_frequency"]
    counts, _, _ = histogram2d(bluntfin)
    # 26 points (on the collapsed grid line and next to it) belong to degenerate
    # tets only: they are never rendered and are not counted.
    live = np.unique(bluntfin.tets[~bluntfin.degenerate])
    assert len(live) == 40960 - 26
    assert counts.sum() == len(live)


def test_histogram_figure(tmp_path, bluntfin):
    from bivar.plots import histogram_figure
    counts, s_edges, g_edges = histogram2d(bluntfin, g_range=(0, 20))
    footprints = [
        {"label": "shock", "color": (1, 0.5, 0.1), "box": (0.2, 2.0, 0, 5), "kind": "box"},
        {"label": "core", "color": (0.2, 0.6, 1), "box": (1.6, 3.4, 3, 9), "kind": "gaussian",
         "center": (2.5, 6), "sigma": (0.3, 1.0)},
        {"label": "bands", "color": (1, 1, 1), "box": (0.5, 4.5, 0.5, 15), "kind": "sine_bands",
         "peaks": [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]},
        {"label": "tri", "color": (0.9, 0.2, 0.2), "box": (3, 4, 10, 18), "kind": "triangle_bands"},
    ]
    out = histogram_figure(counts, s_edges, g_edges, footprints, tmp_path / "h.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    with pytest.raises(ValueError, match="kind"):
        histogram_figure(counts, s_edges, g_edges, [{"box": (0, 1, 0, 1), "kind": "blob"}],
                         tmp_path / "x.png")
