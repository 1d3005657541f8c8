"""What a render may cost and which input sizes its floating point can hold: the checks in one place.

Two kinds of refusal, both before the work starts:

- **Cost** (`CostError`): memory a step would take beyond what the machine has
  free now (``MemAvailable`` in /proc/meminfo, else ``os.sysconf``; at most
  `MEMORY_FRACTION` of it), or an estimated run time beyond
  `time_limit_seconds` (10 minutes, or ``BIVAR_MAX_SECONDS``). The message
  gives the estimate and the limit.
- **Range** (`NumericRangeError`): values that would overflow the floats of a
  backend (float64 on the CPU, float32 on the GPU and in every image): an
  optical depth, a colour, a Gaussian's or a band's argument, a camera too far
  from the mesh, a mesh whose gradient overflowed. Where such input went
  through before, the image came out with inf or NaN pixels, or blank.

The memory estimates are deliberately simple (per-segment and per-pixel counts
times bytes); they catch the inputs that are off by orders of magnitude. Time
is bounded below the same way (`check_segment_cost`, for any caller of the
integrator), and a CPU render's time is estimated by timing samples of its
segments (`check_sampled_time`): within 3x of the time it takes.
"""
from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

import numpy as np

from .errors import CostError, NumericRangeError

MEMORY_FRACTION = 0.5
DEFAULT_TIME_LIMIT = 600.0

# Bytes the CPU reference holds per pixel (rays, the float64 image and its
# compositing arrays) and per traced segment (ids, lengths, values, colours).
CPU_BYTES_PER_PIXEL = 200
CPU_BYTES_PER_SEGMENT = 400
# Per segment kept for the whole render: the trace's ray, tet, l_in, l_out, length and four values.
CPU_BYTES_PER_KEPT_SEGMENT = 72
# Per (ray, cell) candidate pair, the trace's result arrays at their bound (ray, tet, l_in, l_out).
TRACE_BYTES_PER_CANDIDATE = 32
# Bytes per (piece, widget) pair in the analytic integrator's arrays, and
# per (part or knot) of one segment in approx / 1d mode.
BYTES_PER_PIECE_WIDGET = 200
BYTES_PER_PART = 160
# Bytes the GL pass holds per pixel (RGBA32F target, the read-back copy, the flipped image).
GL_BYTES_PER_PIXEL = 64
# Seconds per (piece, widget) unit of the analytic CPU integrator and per (part or
# knot, widget) unit of approx and 1d mode, at the least: below the fastest
# measured (7e-8 .. 8e-7 s per unit analytic on a 2-core machine, whether pieces
# need quadrature or not), so that `check_segment_cost` refuses only what surely is
# over the limit; a render's estimate times a sample instead (`check_sampled_time`).
SECONDS_PER_PIECE_WIDGET = 3e-8
SECONDS_PER_PART = 1e-8
# Items timed to estimate an integration (`check_sampled_time`).
SAMPLE_FIRST = 32
SAMPLE_ITEMS = 512
SAMPLE_SECONDS = 0.1
SAMPLE_SHARE = 20
# The render's batches (up to millions of pieces) take longer per segment than a
# sample that stays in cache: 1.1x to 2.6x measured over the scenes of
# tests/core/test_cost_estimate.py.
SAMPLE_TO_BATCH = 1.6
#: Integrations of at most this many segments are not sampled (they are over in well under a second
#: unless one segment is enormous, which check_segment_cost's memory bound catches).
SAMPLE_FROM = 1000
# Shading and compositing a segment after its integration (measured 3e-7 .. 6e-7 s).
SECONDS_PER_SHADED_SEGMENT = 5e-7

# Largest magnitudes a backend computes with (with room for sums and squares).
FLOAT_LIMITS = {"cpu": 1e100, "gl": 1e30}
# A band's phase may be this many periods from 0 (peak index = (s - phase) / period).
PHASE_PERIODS = {"cpu": 1e12, "gl": 1e6}
# A pixel's colour must fit the float32 image.
MAX_PIXEL = 1e30
# The camera may be this many mesh diagonals away before the mesh is below
# the rounding of the rays' origins.
MAX_CAMERA_DISTANCE = 1e8


def available_memory() -> int:
    """Bytes of memory free for new allocations now (MemAvailable), or the free physical pages."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return 4 << 30   # no way to ask (not Linux): assume a small machine


def memory_limit() -> int:
    """The most bytes one step may allocate: `MEMORY_FRACTION` of the memory available now."""
    return int(MEMORY_FRACTION * available_memory())


def time_limit_seconds() -> float:
    """The longest estimated run time a render may start with (``BIVAR_MAX_SECONDS`` overrides)."""
    try:
        value = float(os.environ.get("BIVAR_MAX_SECONDS", DEFAULT_TIME_LIMIT))
    except ValueError:
        return DEFAULT_TIME_LIMIT
    return value if value > 0 else DEFAULT_TIME_LIMIT


def format_bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("KB", 1e3)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def check_memory(nbytes: float, what: str, advice: str) -> None:
    """Refuse a step that would allocate ``nbytes`` beyond `memory_limit`."""
    limit = memory_limit()
    if not nbytes <= limit:
        raise CostError(f"{what} would need about {format_bytes(nbytes)} of memory, over the limit of "
                        f"{format_bytes(limit)} ({MEMORY_FRACTION:.0%} of the {format_bytes(available_memory())} "
                        f"available now); {advice}")


def check_time(seconds: float, what: str, advice: str) -> None:
    """Refuse work estimated to take longer than `time_limit_seconds`."""
    limit = time_limit_seconds()
    if not seconds <= limit:
        raise CostError(f"{what} would take about {seconds:.3g} s, over the limit of {limit:.0f} s "
                        f"(BIVAR_MAX_SECONDS); {advice}")


# ----------------------------------------------------------------------------
# Cost

def check_image_cost(width: int, height: int, backend: str) -> None:
    """Memory for a ``width x height`` image on ``backend`` ("cpu" or "gl")."""
    per_pixel = CPU_BYTES_PER_PIXEL if backend == "cpu" else GL_BYTES_PER_PIXEL
    check_memory(float(width) * float(height) * per_pixel, f"a {width}x{height} image on the {backend} backend",
                 "render a smaller image (--width/--height)")


def segment_costs(tf, mode: str, n_parts: int, s_front, s_back, g_front, g_back) -> np.ndarray:
    """Per segment, the size of its arrays in "units" (pieces x widgets, parts x widgets, knots).

    In analytic mode a segment has two pieces per widget whose support box it
    meets, plus its band features, and every piece holds one profile per lit
    widget. The widgets met are bounded by the smaller of the counts whose s
    and g ranges overlap the segment's (two sorted searches, not a test of
    every widget against every segment).
    """
    if mode == "approx":
        # n_parts: one count, or one per segment (approx mode with an error bound)
        return np.broadcast_to((np.asarray(n_parts, float) + 1.0) * (len(tf.widgets) + 1.0), (len(s_front),)).copy()
    if mode == "1d":
        return np.full(len(s_front), len(tf.transfer1d.s) + 2.0)
    widgets = [w for w in tf.widgets if w.opacity > 0]
    lit = max(1, len(widgets))
    s_front, s_back = np.asarray(s_front, float), np.asarray(s_back, float)
    g_front, g_back = np.asarray(g_front, float), np.asarray(g_back, float)
    pieces = np.full(len(s_front), 2.0)
    if widgets:
        boxes = np.array([w.region() for w in widgets])
        met_s = _overlapping(boxes[:, 0], boxes[:, 1], np.minimum(s_front, s_back), np.maximum(s_front, s_back))
        met_g = _overlapping(boxes[:, 2], boxes[:, 3], np.minimum(g_front, g_back), np.maximum(g_front, g_back))
        pieces += 2.0 * np.minimum(met_s, met_g)
    span = np.abs(s_back - s_front)
    for widget in widgets:
        pieces += len(widget.s_breaks())
        if widget.is_banded:
            with np.errstate(over="ignore"):
                pieces += len(widget.feature_offsets()) * (span / widget.period + 3)
    return pieces * lit


def _overlapping(lo_w, hi_w, lo, hi) -> np.ndarray:
    """Per interval [lo, hi], how many of the intervals [lo_w, hi_w] it meets."""
    # Those with lo_w <= hi, less those wholly below (hi_w < lo, so also lo_w <= hi).
    return (np.searchsorted(np.sort(lo_w), hi, side="right")
            - np.searchsorted(np.sort(hi_w), lo, side="left")).astype(float)


def check_segment_cost(tf, mode: str, n_parts: int, cost: np.ndarray) -> None:
    """Refuse integrating segments whose arrays (one segment cannot be split) or total work are too large."""
    if len(cost) == 0:
        return
    worst, total = float(cost.max()), float(cost.sum())
    per_unit = BYTES_PER_PART if mode != "analytic" else BYTES_PER_PIECE_WIDGET
    advice = segment_advice(mode)
    check_memory(worst * per_unit, f"one segment in {mode} mode ({worst:.3g} pieces x widgets)", advice)
    check_time(total * (SECONDS_PER_PART if mode != "analytic" else SECONDS_PER_PIECE_WIDGET),
               integration_what(len(cost), mode, total), advice)


def integration_what(n_segments: int, mode: str, units: float) -> str:
    return f"integrating {n_segments:,} segments in {mode} mode ({units:.3g} pieces x widgets)"


def segment_advice(mode: str) -> str:
    return {"approx": "use fewer parts per segment (--segments)", "1d": "use fewer knots",
            "analytic": "use fewer widgets, wider band periods, or --mode approx"}[mode]


def check_sampled_time(run, n: int, what: str, advice: str, *, per_item: float = 0.0, calls: int = 1,
                       seconds_so_far: float = 0.0) -> float:
    """Estimate how long ``run(index)`` takes on all ``n`` items, in ``calls`` calls, from random
    samples of them, and refuse (CostError) when that, plus ``seconds_so_far`` and ``per_item``
    seconds per item, is over `time_limit_seconds`. Returns the estimate.

    The unit counts of `segment_costs` bound memory but not time: the analytic integrator's cost
    per unit varies 10x with how many pieces need quadrature and how deep it refines, which only
    running it shows; the samples measure that and this machine's speed and load at once. Samples
    double from `SAMPLE_FIRST` items (the first refuses what is over 10x the limit before more
    runs) until one took `SAMPLE_SECONDS` over at least `SAMPLE_ITEMS` items (the mean of costs
    that vary 10x, timings long enough for a busy machine's scheduler), or they reach
    1/`SAMPLE_SHARE` of the items (the work they repeat). A line through (sample size, seconds)
    separates a call's fixed cost (numpy's overhead per step of the adaptive quadrature, tens of
    milliseconds) from the cost per item. Up to `SAMPLE_FROM` items nothing is sampled (the
    estimate is then ``seconds_so_far`` plus ``per_item`` each).
    """
    if n <= SAMPLE_FROM:
        return seconds_so_far + per_item * n
    order = np.random.default_rng(0).permutation(n)
    limit, budget = time_limit_seconds(), max(SAMPLE_FIRST, n // SAMPLE_SHARE)
    sizes, times, done = [], [], 0
    while done < budget:
        size = min(SAMPLE_FIRST << len(sizes), budget - done)
        times.append(_timed(run, np.sort(order[done:done + size])))
        sizes.append(size)
        done += size
        fixed, each = _line(sizes, times)
        estimate = seconds_so_far + fixed * calls + (SAMPLE_TO_BATCH * each + per_item) * n
        if size >= SAMPLE_ITEMS and times[-1] >= SAMPLE_SECONDS:
            break
        check_time_over(estimate, 10.0 * limit, what, advice)
    check_time_over(estimate, limit, what, advice)
    return estimate


def _line(sizes, seconds) -> tuple:
    """(fixed seconds per call, seconds per item) of samples: a least-squares line where its slope is
    positive, else all of it per item (an upper bound)."""
    if len(sizes) >= 3:
        slope, intercept = np.polyfit(np.asarray(sizes, float), np.asarray(seconds, float), 1)
        if slope > 0 and intercept >= 0:
            return float(intercept), float(slope)
    return 0.0, seconds[-1] / sizes[-1]


def _timed(run, index) -> float:
    clock = time.perf_counter()
    run(index)
    return time.perf_counter() - clock


def check_time_over(seconds: float, allowed: float, what: str, advice: str) -> None:
    """`check_time` where ``seconds`` exceeds ``allowed`` (a multiple of the limit, for a first guess)."""
    if not seconds <= allowed:
        check_time(seconds, what, advice)


def check_trace_cost(n_candidates: int) -> None:
    """Memory of tracing: its result arrays are sized by the (ray, cell) candidate pairs (a bound on the segments)."""
    check_memory(float(n_candidates) * TRACE_BYTES_PER_CANDIDATE, f"tracing {n_candidates:,} (ray, cell) pairs",
                 "render a smaller image, or cull more cells")


def check_segments_memory(n_segments: int, batch: int) -> None:
    """Memory of the traced segments (kept whole: ids, lengths, entry and exit values) and of one
    batch of them in shading (positions, gradients, colours) in the CPU reference."""
    check_memory(float(n_segments) * CPU_BYTES_PER_KEPT_SEGMENT + float(batch) * CPU_BYTES_PER_SEGMENT,
                 f"shading {n_segments:,} ray segments", "render a smaller image")


# ----------------------------------------------------------------------------
# Ranges

@dataclass(frozen=True)
class MeshExtent:
    """What `check_ranges` reads of a mesh: whether its fields are finite, its box and its value ranges
    (one pass over the arrays; a renderer keeps it for every frame of the mesh)."""

    finite: bool
    largest_s: float
    lo: np.ndarray
    hi: np.ndarray
    s_range: tuple
    g_range: tuple

    @classmethod
    def of(cls, mesh) -> "MeshExtent":
        finite = bool(np.all(np.isfinite(mesh.scalar)) and np.all(np.isfinite(mesh.gmag)))
        return cls(finite, _largest(mesh.scalar), mesh.points.min(axis=0), mesh.points.max(axis=0),
                   (float(mesh.scalar.min()), float(mesh.scalar.max())), (float(mesh.gmag.min()), float(mesh.gmag.max())))


def check_ranges(mesh, tf, mode: str, backend: str, eye=None, extent: MeshExtent | None = None) -> None:
    """Refuse input whose sizes overflow the floats of ``backend`` ("cpu": float64, "gl": float32).

    Checked: the mesh's values and gradient finite; the optical depth a ray
    can reach (the summed opacity over the unit distance, times the mesh's
    diagonal); the brightest pixel (colour times shading, and with paper
    emission times the depth in unit distances) within float32; each
    Gaussian's and band's argument (the data's distance from the centre over
    sigma, the data's span over the band's half width); the camera's distance
    from the mesh (``eye``, in the mesh's frame, when given). `extent`: the mesh's `MeshExtent`, kept.
    """
    big = FLOAT_LIMITS[backend]
    extent = extent if extent is not None else MeshExtent.of(mesh)
    if not extent.finite:
        raise NumericRangeError(f"the mesh's scalar or gradient magnitude is not finite (largest |s| "
                                f"{extent.largest_s:.3g}): the gradient overflowed float64; rescale the data")
    lo, hi = extent.lo, extent.hi
    with np.errstate(over="ignore", invalid="ignore"):
        diagonal = float(np.sqrt(np.sum((hi - lo) ** 2)))
    if not (math.isfinite(diagonal) and diagonal < big):
        raise NumericRangeError(f"the mesh spans {diagonal:.3g} units, too large for the {backend} backend "
                                f"(at most {big:.0e}); scale the mesh")
    (s_lo, s_hi), (g_lo, g_hi) = extent.s_range, extent.g_range
    u = tf.unit_distance
    if mode == "1d":
        extinction = float(tf.transfer1d.rgba[:, 3].max()) if tf.transfer1d is not None else 0.0
        colours = [tf.transfer1d.rgba[:, :3].max()] if tf.transfer1d is not None else [0.0]
    else:
        extinction = float(sum(w.opacity for w in tf.widgets))
        colours = [max(w.color) for w in tf.widgets] or [0.0]
    with np.errstate(over="ignore"):
        depth = extinction * diagonal / u
    if not depth <= big:
        raise NumericRangeError(f"unit_distance {u:.3g} with opacities up to {extinction:.3g} over a mesh "
                                f"{diagonal:.3g} across gives optical depths of {depth:.3g}, beyond the "
                                f"{backend} backend's {big:.0e}; raise unit_distance")
    shading = tf.shading.ambient + tf.shading.diffuse + tf.shading.specular
    emitters = len(tf.widgets) if mode != "1d" else 1
    pixel = float(max(colours)) * max(shading, 1.0)
    if tf.emission == "paper" and mode != "1d":
        pixel *= emitters * max(1.0, diagonal / u)
    if not pixel <= MAX_PIXEL:
        raise NumericRangeError(f"colours up to {max(colours):.3g}"
                                + (f" (paper emission over {diagonal / u:.3g} unit distances)"
                                   if tf.emission == "paper" and mode != "1d" else "")
                                + f" can make a pixel of {pixel:.3g}, beyond float32 images ({MAX_PIXEL:.0e}); "
                                  "scale the colours down")
    if mode != "1d":
        for index, widget in enumerate(tf.widgets):
            _check_widget(index, widget, (s_lo, s_hi), (g_lo, g_hi), big, backend)
    if eye is not None:
        _check_eye(np.asarray(eye, float), lo, hi, diagonal)


def _largest(values) -> float:
    finite = np.asarray(values)[np.isfinite(values)]
    return float(np.abs(finite).max()) if len(finite) else float("nan")


def _check_widget(index, widget, s_range, g_range, big, backend):
    where = f"widgets[{index}]"
    if widget.kind == "gaussian":
        for axis, (lo, hi), centre, sigma in (("s", s_range, widget.center[0], widget.sigma[0]),
                                               ("g", g_range, widget.center[1], widget.sigma[1])):
            with np.errstate(over="ignore"):
                reach = max(abs(lo - centre), abs(hi - centre), abs(hi - lo)) / sigma
            if not reach <= math.sqrt(big):
                k = 0 if axis == "s" else 1
                raise NumericRangeError(
                    f"{where}.sigma[{k}] = {sigma:.3g} is {reach:.3g} times smaller than the distance of the "
                    f"data's {axis} from the centre: its exponent overflows the {backend} backend's floats "
                    f"(at most {math.sqrt(big):.0e}); widen sigma")
    elif widget.is_banded:
        with np.errstate(over="ignore"):
            periods = abs(widget.phase) / widget.period
        if not periods <= PHASE_PERIODS[backend]:
            raise NumericRangeError(
                f"{where}.phase = {widget.phase:.3g} is {periods:.3g} periods from 0: the peaks' positions "
                f"are lost to rounding beyond {PHASE_PERIODS[backend]:.0e} on the {backend} backend; "
                "give the phase within one period (the bands repeat)")
        span = max(s_range[1] - s_range[0], abs(s_range[0]), abs(s_range[1]))
        for name, width in (("half_width", widget.h), ("period", widget.period)):
            # A width that underflows to 0 (period 5e-324 times a fraction) is an infinite ratio.
            try:
                ratio = span / width
            except (OverflowError, ZeroDivisionError):
                ratio = math.inf
            if not ratio <= big:
                raise NumericRangeError(
                    f"{where}.{name} = {width:.3g} beside data values up to {span:.3g} ({ratio:.3g} times "
                    f"larger) overflows the {backend} backend's floats (at most {big:.0e}); widen the bands")


def _check_eye(eye, lo, hi, diagonal):
    centre = 0.5 * (lo + hi)
    distance = float(np.linalg.norm(eye - centre))
    size = max(diagonal, 1e-300)
    if distance > MAX_CAMERA_DISTANCE * size:
        raise NumericRangeError(f"the camera is {distance:.3g} from the mesh's centre, {distance / size:.3g} "
                                f"times the mesh's size (at most {MAX_CAMERA_DISTANCE:.0e}): the mesh would lie "
                                "below the rounding of the rays; move the camera closer")
