"""Figures for people (not part of the numpy-only core).

matplotlib is imported inside the functions and drives its Agg canvas
directly, so importing this module costs nothing and never changes the
process-wide matplotlib backend.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .core.errors import CostError
from .core.image import linear_to_srgb
from .io.output import open_output

_KINDS = ("box", "gaussian", "triangle_bands", "sine_bands", "trapezoid", "tent", "ramp")
# The legend lists this many widgets, then how many more there are.
MAX_LEGEND_ENTRIES = 12
# Marks a histogram draws at most (boxes, ellipses, band peaks): far above any transfer function drawn by
# hand (tens of widgets, hundreds of peaks), a few seconds of drawing.
MAX_FOOTPRINT_MARKS = 2_000_000


def check_footprint_cost(footprints) -> None:
    """Refuse, before drawing, footprints with more marks than `MAX_FOOTPRINT_MARKS`, naming the count."""
    marks = sum(2 + len(fp.get("peaks", ())) for fp in footprints)
    if marks > MAX_FOOTPRINT_MARKS:
        raise CostError(f"the histogram would draw {marks:,} footprint marks ({len(footprints):,} widgets and "
                        f"their band peaks), over the limit of {MAX_FOOTPRINT_MARKS:,}; draw fewer widgets")


def _display_color(rgb):
    """Footprint colours are linear RGB; matplotlib expects sRGB-encoded values."""
    c = np.clip(np.asarray(rgb, dtype=np.float64)[:3], 0.0, 1.0)
    return tuple(float(x) for x in linear_to_srgb(c))


def _outlined(ax, collection, arguments, options, colors, width, halo_width, style) -> None:
    """Add a collection of outlines in ``colors`` over the same outlines in translucent black, wider."""
    for edge, line_width, zorder in (((0, 0, 0, 0.75), halo_width, 2.9), (colors, width, 3.0)):
        ax.add_collection(collection(*arguments, edgecolors=edge, linewidths=line_width, linestyles=style,
                                     zorder=zorder, rasterized=True, **options))


def _draw_footprints(ax, footprints, scale: float = 1.0) -> list:
    """Draw each widget's support box, Gaussian ellipse and centre, band peaks on ``ax``; return legend handles.

    ``scale`` multiplies the line widths and marker sizes (a small inset draws thinner lines).
    """
    from matplotlib.collections import EllipseCollection, LineCollection, PolyCollection
    from matplotlib.lines import Line2D

    # Each kind of mark is one collection (one artist, rasterized), however many widgets: 10,000
    # footprints draw in about a second where one patch per widget took minutes.
    boxes, box_colors = [], []
    ellipses, ellipse_colors, centres = [], [], []
    peak_lines, peak_colors = [], []
    profile_lines, profile_colors = [], []
    handles = []
    for i, fp in enumerate(footprints):
        kind = fp.get("kind", "box")
        if kind not in _KINDS:
            raise ValueError(f"footprint {i}: kind {kind!r} is not one of {_KINDS}")
        color = _display_color(fp.get("color", (1, 1, 1)))
        s_lo, s_hi, g_lo, g_hi = (float(x) for x in fp["box"])
        label = str(fp.get("label", f"{kind} {i}"))
        boxes.append([(s_lo, g_lo), (s_hi, g_lo), (s_hi, g_hi), (s_lo, g_hi)])
        box_colors.append(color)
        if kind == "gaussian" and "center" in fp and "sigma" in fp:
            (s0, g0), (ss, sg) = fp["center"], fp["sigma"]
            ellipses.append((s0, g0, 2 * ss, 2 * sg))
            ellipse_colors.append(color)
            centres.append((s0, g0))
        if len(fp.get("profile", ())) >= 2:
            profile_lines.append([(float(s), float(g)) for s, g in fp["profile"]])
            profile_colors.append(color)
        if kind in ("triangle_bands", "sine_bands"):
            for p in fp.get("peaks", ()):
                if s_lo <= p <= s_hi:
                    peak_lines.append([(p, g_lo), (p, g_hi)])
                    peak_colors.append(color)
        if len(handles) < MAX_LEGEND_ENTRIES:
            handles.append(Line2D([], [], color=color, linewidth=2.0,
                                  linestyle="--" if kind == "gaussian" else "-",
                                  label=f"{label} ({kind.replace('_', ' ')})"))
    if len(footprints) > MAX_LEGEND_ENTRIES:
        handles.append(Line2D([], [], color=(0, 0, 0, 0),
                              label=f"... and {len(footprints) - MAX_LEGEND_ENTRIES:,} more widgets"))
    # The dark halo under each outline is the same collection drawn wider in black first (a path
    # effect would make matplotlib draw the collection's paths one by one).
    if boxes:
        _outlined(ax, PolyCollection, (boxes,), dict(facecolors="none"), box_colors, 1.6 * scale, 3.0 * scale, "-")
    if ellipses:
        e = np.asarray(ellipses, dtype=np.float64)
        _outlined(ax, EllipseCollection, (e[:, 2], e[:, 3], np.zeros(len(e))),
                  dict(units="xy", offsets=e[:, :2], offset_transform=ax.transData, facecolors="none"),
                  ellipse_colors, 1.4 * scale, 2.8 * scale, "--")
        c = np.asarray(centres, dtype=np.float64)
        ax.scatter(c[:, 0], c[:, 1], marker="+", c="black", s=81 * scale ** 2, linewidths=3.0 * scale, zorder=4, rasterized=True)
        ax.scatter(c[:, 0], c[:, 1], marker="+", c=ellipse_colors, s=81 * scale ** 2, linewidths=1.4 * scale, zorder=4,
                   rasterized=True)
    if peak_lines:
        _outlined(ax, LineCollection, (peak_lines,), {}, peak_colors, 0.8 * scale, 2.2 * scale, "-")
    if profile_lines:
        _outlined(ax, LineCollection, (profile_lines,), {}, profile_colors, 1.2 * scale, 2.6 * scale, ":")

    return handles


def histogram_figure(counts, s_edges, g_edges, footprints, path=None, *, title=None,
                     dpi: int = 120, log: bool = True):
    """Draw an (s, g) histogram with transfer-function footprints over it; write a PNG (or return the figure).

    The histogram is shown as ``log(1 + counts)`` (``log``, the default) or
    as the counts themselves (s along x, g along y).
    Each footprint gets its support box outlined; a Gaussian also gets its
    1-sigma ellipse and a centre mark; band widgets get a thin vertical line
    at each peak inside the box; trapezoids, tents and ramps a dotted line of
    their opacity's shape across the box. Outlines carry a dark halo so that light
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
        "gaussian", "triangle_bands", "sine_bands", "trapezoid", "tent",
        "ramp"); for gaussians ``"center"`` ((s0, g0)) and ``"sigma"``
        ((ss, sg)); for bands an optional ``"peaks"`` (list of s values);
        for piecewise-linear widgets an optional ``"profile"`` (a polyline
        of (s, g) points).
    path : str or path-like, optional
        Output PNG (written whole or not at all: `bivar.io.output`); without
        it the matplotlib ``Figure`` is returned instead (`bivar.histogram`).
    title : str, optional
        Default: "(s, g) histogram and transfer-function footprints".
    dpi : int

    Returns
    -------
    Path or matplotlib.figure.Figure
        `path`, or the figure when no `path` is given.
    """
    from .extras import require

    require("matplotlib", "the histogram picture")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    counts = np.asarray(counts, dtype=np.float64)
    s_edges = np.asarray(s_edges, dtype=np.float64)
    g_edges = np.asarray(g_edges, dtype=np.float64)
    if counts.shape != (len(s_edges) - 1, len(g_edges) - 1):
        raise ValueError(f"counts shape {counts.shape} does not match {len(s_edges) - 1} s bins "
                         f"x {len(g_edges) - 1} g bins")
    check_footprint_cost(footprints)

    fig = Figure(figsize=(8.0, 5.5), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    mesh = ax.pcolormesh(s_edges, g_edges, (np.log1p(counts) if log else counts).T, cmap="viridis", shading="flat")
    cbar = fig.colorbar(mesh, ax=ax, pad=0.02)
    cbar.set_label("log(1 + vertex count)" if log else "vertex count")

    handles = _draw_footprints(ax, footprints)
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
    if path is None:
        return fig
    path = Path(path)
    with open_output(path) as handle:
        fig.savefig(handle, format="png")
    return path


def _png_bytes(fig) -> bytes:
    import io

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    return buffer.getvalue()


def compact_png(png: bytes, colors: int = 256) -> bytes:
    """``png`` re-encoded with a palette of at most ``colors`` (dithered) and zlib's best compression.

    For the pictures committed to the documentation: a 1024x768 volume picture
    drops from about 1 MB of RGB to a few hundred KB with no visible change.
    """
    import io

    from .extras import require

    require("PIL", "compact documentation pictures")
    from PIL import Image

    image = Image.open(io.BytesIO(png)).convert("RGB")
    quantized = image.quantize(colors=colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.FLOYDSTEINBERG)
    out = io.BytesIO()
    quantized.save(out, format="png", optimize=True)
    return out.getvalue()


def gallery_picture(pixels, path, *, title: str, histogram=None, footprints=(), light: bool = False,
                    note: str | None = None, background=(0.0, 0.0, 0.0)) -> Path:
    """A rendered picture, labelled: a band under it with ``title`` (and ``note``) and the transfer function.

    Parameters
    ----------
    pixels : (h, w, 3) uint8
        The picture (sRGB), drawn pixel for pixel at the top of a w-pixel-wide figure.
    path : path-like
        Output PNG (palette, `compact_png`; written whole or not at all).
    title : str
        One line naming the picture.
    histogram : (counts, s_edges, g_edges), optional
        The mesh's (s, g) histogram (`bivar.core.analysis.histogram2d`), shown
        as log(1 + count) at the band's right with ``footprints`` (as
        `histogram_figure` takes them) drawn over it.
    light : bool
        Dark text on a light background (else light text on a dark one).
    note : str, optional
        Smaller text under the title (wrapped).
    background : 3 floats
        The band's colour (sRGB, 0..1): the picture's background, so that the two read as one.
    """
    import textwrap

    from .extras import require

    require("matplotlib", "the gallery pictures")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    pixels = np.asarray(pixels)
    height, width = pixels.shape[:2]
    band = int(round(0.2 * width))
    total = height + band
    dpi = 100
    fig = Figure(figsize=(width / dpi, total / dpi), dpi=dpi, facecolor=tuple(background))
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, band / total, 1, height / total))
    ax.imshow(pixels, interpolation="nearest")
    ax.set_axis_off()
    ink = (0.1, 0.1, 0.12) if light else (0.93, 0.93, 0.93)
    scale = width / 1024
    fig.text(16 / width, (band - 18 * scale) / total, title, ha="left", va="top", color=ink,
             fontsize=17 * scale, weight="bold")
    if note:
        fig.text(16 / width, (band - 52 * scale) / total, "\n".join(textwrap.wrap(note, 58)), ha="left", va="top",
                 color=ink, fontsize=11 * scale, linespacing=1.4)
    if histogram is not None:
        counts, s_edges, g_edges = (np.asarray(a, dtype=np.float64) for a in histogram)
        check_footprint_cost(footprints)
        left, bottom = 0.63 * width, 34 * scale
        inset = fig.add_axes((left / width, bottom / total, 0.35, (band - bottom - 30 * scale) / total))
        shown = np.log1p(counts).T
        top = float(np.percentile(shown[shown > 0], 99)) if (shown > 0).any() else 1.0
        inset.pcolormesh(s_edges, g_edges, shown, cmap="Greys" if light else "gray", vmin=0.0, vmax=top,
                         shading="flat", rasterized=True)
        _draw_footprints(inset, list(footprints), scale=0.6 * scale)
        inset.set_xlim(s_edges[0], s_edges[-1])
        inset.set_ylim(g_edges[0], g_edges[-1])
        inset.tick_params(colors=ink, labelsize=7.5 * scale, length=2)
        for axis in (inset.xaxis, inset.yaxis):
            axis.get_offset_text().set_fontsize(7 * scale)
            axis.get_offset_text().set_color(ink)
        for spine in inset.spines.values():
            spine.set_color(ink)
        inset.set_xlabel("s", color=ink, fontsize=8.5 * scale, labelpad=1)
        inset.set_ylabel("|grad s|", color=ink, fontsize=8.5 * scale, labelpad=2)
        inset.text(0.0, 1.0 + 16 * scale / (band - bottom - 30 * scale), "transfer function over the (s, |grad s|) "
                   "histogram", transform=inset.transAxes, ha="left", va="bottom", color=ink, fontsize=8.5 * scale)
    path = Path(path)
    with open_output(path) as handle:
        handle.write(compact_png(_png_bytes(fig)))
    return path


def difference_picture(difference, path, *, title: str, vmax: float) -> Path:
    """A map of per-pixel differences (max over RGBA), 0 to ``vmax`` on a colour scale with its bar."""
    from .extras import require

    require("matplotlib", "the gallery pictures")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    difference = np.asarray(difference, dtype=np.float64)
    height, width = difference.shape
    dpi = 100
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0, 0, 1, 1))
    shown = ax.imshow(difference, cmap="magma", vmin=0.0, vmax=vmax, interpolation="nearest")
    ax.set_axis_off()
    scale = width / 1024
    fig.text(0.012, 0.985, title, ha="left", va="top", color="white", fontsize=15 * scale, weight="bold",
             bbox=dict(boxstyle="round,pad=0.35", facecolor=(0, 0, 0, 0.55), edgecolor="none"))
    bar_axes = fig.add_axes((0.76, 0.07, 0.2, 0.025))
    bar = fig.colorbar(shown, cax=bar_axes, orientation="horizontal")
    bar.ax.tick_params(colors="white", labelsize=8 * scale)
    bar.set_label("max abs difference over RGBA", color="white", fontsize=8 * scale)
    path = Path(path)
    with open_output(path) as handle:
        handle.write(compact_png(_png_bytes(fig)))
    return path


def frame_time_figure(series, path, *, title: str, note: str | None = None) -> Path:
    """ms per frame against the cell count, log-log, one line per renderer.

    ``series``: ``{label: [(cells, ms), ...]}`` (benchmarks/bench_gl.py: bivar's
    projected tetrahedra and ray casting per mode, VTK's projected tetrahedra).
    A label ending in "VTK ..." is drawn dashed, rays solid, projected tetrahedra dotted.
    """
    from .extras import require

    require("matplotlib", "the benchmark plot")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.4), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for label, points in series.items():
        points = sorted(points)
        if not points:
            continue
        style = "--" if label.startswith("VTK") else ("-" if "rays" in label else ":")
        marker = "s" if label.startswith("VTK") else ("o" if "rays" in label else "D")
        ax.loglog([c for c, _ in points], [ms for _, ms in points], style, marker=marker, label=label)
    ax.set_xlabel("tetrahedra")
    ax.set_ylabel("ms per frame (median, camera turning)")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if note:
        fig.text(0.01, 0.01, note, fontsize=7, ha="left", va="bottom")
    fig.tight_layout(rect=(0, 0.04 if note else 0, 1, 1))
    path = Path(path)
    with open_output(path) as handle:
        handle.write(compact_png(_png_bytes(fig), colors=64))
    return path
