"""Figures for people (not part of the numpy-only core).

matplotlib is imported inside the functions and drives its Agg canvas
directly, so importing this module costs nothing and never changes the
process-wide matplotlib backend.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .core.image import linear_to_srgb

_KINDS = ("box", "gaussian", "triangle_bands", "sine_bands")


def _display_color(rgb):
    """Footprint colours are linear RGB; matplotlib expects sRGB-encoded values."""
    c = np.clip(np.asarray(rgb, dtype=np.float64)[:3], 0.0, 1.0)
    return tuple(float(x) for x in linear_to_srgb(c))


def histogram_figure(counts, s_edges, g_edges, footprints, path, *, title=None,
                     dpi: int = 120) -> Path:
    """Draw an (s, g) histogram with transfer-function footprints over it; write a PNG.

    The histogram is shown as ``log(1 + counts)`` (s along x, g along y).
    Each footprint gets its support box outlined; a Gaussian also gets its
    1-sigma ellipse and a centre mark; band widgets get a thin vertical line
    at each peak inside the box. Outlines carry a dark halo so that light
    colours stay visible on the bright end of the colour map. The view is
    the histogram's extent (footprints outside it are clipped).

    Parameters
    ----------
    counts : (ns, ng) array_like
        ``counts[i, j]`` for s bin i and g bin j, as `bivar.core.analysis.histogram2d`.
    s_edges : (ns + 1,) array_like
    g_edges : (ng + 1,) array_like
    footprints : list of dict
        Each with ``"label"`` (str), ``"color"`` (linear r, g, b in 0..1),
        ``"box"`` ((s_lo, s_hi, g_lo, g_hi)), ``"kind"`` (one of "box",
        "gaussian", "triangle_bands", "sine_bands"); for gaussians
        ``"center"`` ((s0, g0)) and ``"sigma"`` ((ss, sg)); for bands an
        optional ``"peaks"`` (list of s values).
    path : str or path-like
        Output PNG.
    title : str, optional
        Default: "(s, g) histogram and transfer-function footprints".
    dpi : int

    Returns
    -------
    Path
        `path`.
    """
    from .extras import require

    require("matplotlib", "the histogram picture")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Ellipse, Rectangle
    import matplotlib.patheffects as pe

    counts = np.asarray(counts, dtype=np.float64)
    s_edges = np.asarray(s_edges, dtype=np.float64)
    g_edges = np.asarray(g_edges, dtype=np.float64)
    if counts.shape != (len(s_edges) - 1, len(g_edges) - 1):
        raise ValueError(f"counts shape {counts.shape} does not match {len(s_edges) - 1} s bins "
                         f"x {len(g_edges) - 1} g bins")

    fig = Figure(figsize=(8.0, 5.5), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    mesh = ax.pcolormesh(s_edges, g_edges, np.log1p(counts).T, cmap="viridis", shading="flat")
    cbar = fig.colorbar(mesh, ax=ax, pad=0.02)
    cbar.set_label("log(1 + vertex count)")
    halo = [pe.withStroke(linewidth=3.0, foreground=(0, 0, 0, 0.8))]
    thin_halo = [pe.withStroke(linewidth=2.2, foreground=(0, 0, 0, 0.7))]

    handles = []
    for i, fp in enumerate(footprints):
        kind = fp.get("kind", "box")
        if kind not in _KINDS:
            raise ValueError(f"footprint {i}: kind {kind!r} is not one of {_KINDS}")
        color = _display_color(fp.get("color", (1, 1, 1)))
        s_lo, s_hi, g_lo, g_hi = (float(x) for x in fp["box"])
        label = str(fp.get("label", f"{kind} {i}"))
        ax.add_patch(Rectangle((s_lo, g_lo), s_hi - s_lo, g_hi - g_lo, fill=False,
                               edgecolor=color, linewidth=1.6, path_effects=halo, zorder=3))
        if kind == "gaussian" and "center" in fp and "sigma" in fp:
            (s0, g0), (ss, sg) = fp["center"], fp["sigma"]
            ax.add_patch(Ellipse((s0, g0), 2 * ss, 2 * sg, fill=False, edgecolor=color,
                                 linewidth=1.4, linestyle="--", path_effects=halo, zorder=3))
            ax.plot([s0], [g0], marker="+", color=color, markersize=9, zorder=4,
                    path_effects=halo)
        if kind in ("triangle_bands", "sine_bands"):
            peaks = [p for p in fp.get("peaks", ()) if s_lo <= p <= s_hi]
            if peaks:
                ax.vlines(peaks, g_lo, g_hi, colors=[color], linewidths=0.8, zorder=3,
                          path_effects=thin_halo)
        handles.append(Line2D([], [], color=color, linewidth=2.0,
                              linestyle="--" if kind == "gaussian" else "-",
                              label=f"{label} ({kind.replace('_', ' ')})"))

    ax.set_xlim(s_edges[0], s_edges[-1])
    ax.set_ylim(g_edges[0], g_edges[-1])
    ax.set_xlabel("scalar s")
    ax.set_ylabel("gradient magnitude g")
    ax.set_title(title or "(s, g) histogram and transfer-function footprints")
    if handles:
        leg = ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.85,
                        facecolor=(0.15, 0.15, 0.15), labelcolor="white", edgecolor="none")
        leg.set_zorder(5)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, format="png")
    return path
