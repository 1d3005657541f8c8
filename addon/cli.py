"""The `bivar` command line: inspect meshes, draw their histogram, render images.

    bivar info MESH
    bivar histogram MESH [--tf TF.json] --out hist.png
    bivar render MESH [--tf TF.json] [--camera CAM.json] --out OUT.npy|OUT.png
                 [--backend gl|cpu] [--mode analytic|approx|1d] [--segments N] [--approx-error E]
                 [--frames N --orbit DEGREES] [--stats-json stats.json]

MESH is any file pyvista reads, or PLOT3D given as ``--xyz F --q F``. Bad input
ends with one line naming the problem and exit status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from . import __version__
from .api import BACKENDS, DEFAULT_SIZE, METHODS, MODES, starter_tf
from .core.camera import MAX_IMAGE_SIDE
from .core.errors import BivarError, NumericRangeError
from .io.images import IMAGE_SUFFIXES, PNG_BIT_DEPTHS
from .io.output import check_output, write_output


def _mesh_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mesh", nargs="?", help="mesh file (.vtu, .vts, .vtr, .vti, .vtk; .pvtu, .pvts, .vtm; .exo, "
                                                ".msh, ... through VTK in a child process), or a time series: .pvd, "
                                                "Exodus, a numbered sequence 'flow_*.vtu' or flow_%%04d.vtu")
    parser.add_argument("--xyz", help="PLOT3D grid file (instead of MESH)")
    parser.add_argument("--q", help="PLOT3D solution file (with --xyz)")
    parser.add_argument("--scalar", help="point array to render (default: the active scalars, else a physical field: id and "
                             "index arrays come last; a note names the choice)")
    parser.add_argument("--gmag", help="point array to use as gradient magnitude (default: |grad s|)")
    parser.add_argument("--drop-nonfinite", action="store_true",
                        help="drop cells touching NaN/inf values instead of failing")
    from .series_cli import add_series_arguments
    add_series_arguments(parser)


def _load_mesh(args):
    from .io.readers import read_plot3d

    if args.xyz or args.q:
        if not (args.xyz and args.q) or args.mesh:
            raise BivarError("PLOT3D input needs both --xyz and --q, and no MESH argument")
        return read_plot3d(args.xyz, args.q, scalar=args.scalar or "Density", gmag=args.gmag,
                           drop_nonfinite=args.drop_nonfinite)
    if not args.mesh:
        raise BivarError("no mesh given: pass a mesh file, or --xyz and --q for PLOT3D")
    from .series_cli import read_input_mesh
    return read_input_mesh(args)   # a time series' step, or read_mesh of the one file


# The files a command reads, as messages name them: an output may be none of them.
_INPUT_OPTIONS = (("mesh", "the mesh"), ("xyz", "the --xyz grid"), ("q", "the --q solution"),
                  ("tf", "the --tf transfer function"), ("camera", "the --camera file"),
                  ("reference", "the --reference image"))


def _command_inputs(args) -> dict:
    """``{label: path}`` of the input files given to this command (`bivar.io.output.check_output`)."""
    return {label: getattr(args, name) for name, label in _INPUT_OPTIONS if getattr(args, name, None)}


def _timed_load(args):
    clock = time.perf_counter()
    mesh = _load_mesh(args)
    seconds = time.perf_counter() - clock
    for note in mesh.notes:
        print(f"note: {note}", file=sys.stderr)
    return mesh, seconds


def cmd_info(args) -> int:
    from .core.analysis import band_frequency_report, mesh_summary

    mesh, seconds = _timed_load(args)
    summary = mesh_summary(mesh)
    bands = band_frequency_report(mesh)
    from .series_cli import series_lines, series_report
    series = series_report(args)   # a time series' steps and ranges over all of them, else None
    _check_finite_report({"summary": summary, "series": series or {}})
    if args.json:
        # A constant field has no band limit: its periods are infinite, written as null (JSON has no Infinity).
        bands = {k: (None if isinstance(v, float) and math.isinf(v) else v) for k, v in bands.items()}
        print(json.dumps({"summary": summary, "bands": bands, "import_seconds": seconds,
                          **({"series": series} if series else {})}, indent=2,
                         default=float, allow_nan=False))
        return 0
    (x0, x1), (y0, y1), (z0, z1) = summary["bounds"]
    lines = [
        ("scalar", summary["scalar_name"]),
        ("points", f"{summary['points']:,}"),
        ("tets", f"{summary['tets']:,}"),
        ("degenerate tets", f"{summary['degenerate']:,}"),
        ("bounds", f"x [{x0:.6g}, {x1:.6g}]  y [{y0:.6g}, {y1:.6g}]  z [{z0:.6g}, {z1:.6g}]"),
        ("s range", "[{:.6g}, {:.6g}]".format(*summary["s_range"])),
        ("g range", "[{:.6g}, {:.6g}]".format(*summary["g_range"])),
        ("mean edge length", f"{summary['mean_edge_length']:.6g}"),
        ("max band frequency", f"{bands['max_frequency']:.6g} per unit s (period > {bands['min_period']:.6g}):"
                               " every cell holds at most one band peak"),
        ("  99% of cells", f"{bands['frequency_p99']:.6g} per unit s"),
        ("import + gradients", f"{seconds:.2f} s"),
    ] + (series_lines(series) if series else [])
    width = max(len(k) for k, _ in lines)
    for key, value in lines:
        print(f"{key:<{width}}  {value}")
    return 0


def _check_finite_report(report, where: str = "") -> None:
    """Refuse a report with an inf or NaN number (JSON has none), naming the entry (``summary.g_range[1]``)."""
    if isinstance(report, dict):
        for key, value in report.items():
            _check_finite_report(value, f"{where}.{key}" if where else str(key))
    elif isinstance(report, (list, tuple)):
        for k, value in enumerate(report):
            _check_finite_report(value, f"{where}[{k}]")
    elif isinstance(report, (float, np.floating)) and not math.isfinite(report):
        raise NumericRangeError(f"{where} is {report}: the mesh's values overflow float64 there (scalars "
                                "near 1e307 give an infinite gradient); rescale the data")


def cmd_histogram(args) -> int:
    from .core.analysis import histogram2d
    from .io.documents import load_transfer_function
    from .plots import histogram_figure

    bins = _whole_number("--bins", args.bins, 2, 8192)
    out = check_output(args.out, option="--out", suffixes=(".png",), inputs=_command_inputs(args))
    tf = load_transfer_function(args.tf) if args.tf else None
    mesh, _ = _timed_load(args)
    _check_finite_report({"s range": [float(mesh.scalar.min()), float(mesh.scalar.max())],
                          "g range": [float(mesh.gmag.min()), float(mesh.gmag.max())]})
    # Gradient magnitudes have long tails (the Blunt Fin's 99th percentile is
    # 26, its maximum 168): by default the g axis ends at the 99.5th percentile.
    if mesh.degenerate.all():
        raise BivarError(f"{args.mesh or args.q}: all {mesh.n_tets:,} tetrahedra have zero volume: the "
                         "histogram counts the points of cells that are rendered, and there are none")
    g_min = float(mesh.gmag.min()) if args.g_min is None else _real_option("--g-min", args.g_min)
    if args.g_max is None:
        # A constant |grad| (a linear field) makes the default equal the minimum: histogram2d widens it.
        g_max = max(float(np.percentile(mesh.gmag, 99.5)), g_min)
    else:
        g_max = _real_option("--g-max", args.g_max)
        if not g_max > g_min:
            raise BivarError(f"--g-max {args.g_max}: the g axis must end above its start, {g_min:.6g}")
    s_range = None
    if args.s_range is not None:   # a zoom onto part of the s axis
        try:
            s_range = [float(v) for v in args.s_range.split(",")]
        except ValueError:
            s_range = []
        if len(s_range) != 2 or not all(math.isfinite(v) for v in s_range) or not s_range[1] > s_range[0]:
            raise BivarError(f"--s-range {args.s_range!r}: give two finite numbers LO,HI with LO < HI, e.g. 0.2,0.6")
    counts, s_edges, g_edges = histogram2d(mesh, bins=(bins, max(1, bins // 2)), s_range=s_range,
                                           g_range=(g_min, g_max))
    footprints = [] if tf is None else [w.footprint(k, float(s_edges[0]), float(s_edges[-1]))
                                        for k, w in enumerate(tf.widgets)]
    histogram_figure(counts, s_edges, g_edges, footprints, out, log=args.scale == "log",
                     title=f"{Path(args.mesh or args.q).name}: {mesh.scalar_name} x |grad|")
    print(f"wrote {args.out}")
    return 0


def _progress_printer():
    """Progress of a long (CPU) render on stderr, one line rewritten in place, when stderr is a terminal.

    Into a file or a pipe nothing is written: a log keeps only the results. At most ten updates a second.
    """
    if not sys.stderr.isatty():
        return None
    last = [0.0]

    def show(stage: str, fraction: float) -> None:
        now = time.perf_counter()
        if fraction >= 1 or now - last[0] >= 0.1:
            last[0] = now
            print(f"\r{stage:>10} {100 * fraction:5.1f}%", end="\n" if fraction >= 1 else "", file=sys.stderr,
                  flush=True)
    return show


# Frame numbers in output names: the output module's, shared with `bivar convert`'s numbered steps.
from .io.output import NUMBER_RUN as _FRAME_RUN, frame_path  # noqa: E402


def _frame_count(text: str) -> int:
    try:
        frames = int(text)
    except ValueError:
        raise BivarError(f"--frames {text!r}: give a whole number of frames, 1 to {MAX_FRAMES:,} (or steps: one a "
                         "time step)") from None
    if not 1 <= frames <= MAX_FRAMES:
        raise BivarError(f"--frames {text}: give a whole number of frames, 1 to {MAX_FRAMES:,}")
    return frames


def _orbit_degrees(text: str) -> float:
    try:
        degrees = float(text)
    except ValueError:
        raise BivarError(f"--orbit {text!r}: give the turn in degrees, a finite number such as 360") from None
    if not math.isfinite(degrees):
        raise BivarError(f"--orbit {text!r}: give the turn in degrees, a finite number such as 360")
    return degrees


MAX_SEGMENTS = 1 << 20
MAX_FRAMES = 100_000


def _whole_number(option: str, text, lo: int, hi: int) -> int:
    """``text`` as an int in ``[lo, hi]``, or one line naming the option."""
    try:
        value = int(str(text).strip())
    except ValueError:
        value = None
    if value is None or not lo <= value <= hi:
        raise BivarError(f"{option} {text!r}: give a whole number from {lo:,} to {hi:,}")
    return value


def _approx_error(args) -> float:
    """``--approx-error`` as a bound in (0, 1], for approx mode on one machine."""
    if args.mode != "approx":
        raise BivarError(f"--approx-error {args.approx_error}: the error bound is approx mode's; add --mode approx")
    if args.workers is not None or args.scheduler is not None:
        raise BivarError("--approx-error: the frames on Dask (--workers, --scheduler) take --segments; "
                         "render without them")
    value = _real_option("--approx-error", args.approx_error)
    if not 0.0 < value <= 1.0:
        raise BivarError(f"--approx-error {args.approx_error}: give the bound on a pixel's error, "
                         "above 0 and at most 1 (such as 0.01)")
    return value


def _approx_report(stats: dict, frame: int) -> None:
    """Say where approx mode's error bound may not hold (segments capped at the most parts)."""
    from .core.integrate import APPROX_MAX_PARTS

    if stats.get("approx_capped") and stats["approx_bound"] > stats["approx_error"]:
        print(f"warning: frame {frame}: {stats['approx_capped']:,} segments needed more than {APPROX_MAX_PARTS} "
              f"parts for --approx-error {stats['approx_error']:g}; the bound reached is "
              f"{stats['approx_bound']:.3g} (use --mode analytic for the exact image)", file=sys.stderr)
    elif stats.get("approx_capped_cells") and "approx_bound" not in stats:
        print(f"warning: frame {frame}: in {stats['approx_capped_cells']:,} cells a segment may need more than "
              f"{APPROX_MAX_PARTS} parts for --approx-error {stats['approx_error']:g}; their pixels may exceed "
              "it (--backend cpu gives the bound reached; --mode analytic the exact image)", file=sys.stderr)


def _real_option(option: str, text: str) -> float:
    """``text`` as a finite float, or one line naming the option."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise BivarError(f"{option} {text!r}: give a finite number")
    return value


def _background(text: str) -> list:
    """``R,G,B`` as three finite linear values >= 0."""
    try:
        rgb = [float(v) for v in text.split(",")]
    except ValueError:
        rgb = []
    if len(rgb) != 3 or not all(math.isfinite(v) and 0.0 <= v <= 1e30 for v in rgb):
        raise BivarError(f"--background {text!r}: give three finite numbers >= 0 (linear RGB), e.g. 1,1,1")
    return rgb


def _reference_image(path: str, camera) -> np.ndarray:
    """The ``--reference`` image: a float RGBA .npy of the camera's size, finite (checked before rendering)."""
    import io

    from .io.inputs import read_input_bytes

    # A float64 RGBA array of the camera's size and a header of at most 64 KiB: no larger file is one.
    limit = (1 << 16) + 8 * 4 * camera.width * camera.height
    raw = read_input_bytes(path, BivarError, "--reference image", limit, "a float64 RGBA .npy of the camera's size")
    if not raw.startswith(b"\x93NUMPY"):
        raise BivarError(f"--reference {path}: not a .npy file (no NumPy header)")
    try:
        reference = np.load(io.BytesIO(raw), allow_pickle=False)
    except (ValueError, OSError, EOFError) as error:
        raise BivarError(f"--reference {path}: not a .npy array ({str(error).splitlines()[0][:80]})") from None
    if not isinstance(reference, np.ndarray):
        raise BivarError(f"--reference {path}: not a single .npy array (an .npz archive?)")
    expected = (camera.height, camera.width, 4)
    if reference.shape != expected or reference.dtype.kind not in "fiu":
        raise BivarError(f"--reference {path}: a {reference.dtype} array of shape {reference.shape}, expected "
                         f"float RGBA of shape {expected} (height, width, 4) as the render")
    if not np.all(np.isfinite(reference)):
        raise BivarError(f"--reference {path}: holds NaN or inf values")
    return reference


def cmd_render(args) -> int:
    from .api import Renderer
    from .core.analysis import band_warnings
    from .core.camera import Camera, orbit_camera
    from .core.limits import check_image_cost
    from .core.render import image_error
    from .io.documents import document_text, load_camera, load_transfer_function
    from .io.images import check_image_format

    from .series_cli import FrameRenderers, frame_count_text, frame_steps
    n_frames = _frame_count(frame_count_text(args))   # --frames steps: one frame a step of a time series
    degrees = _orbit_degrees(args.orbit)
    bit_depth = int(args.bit_depth)
    out = Path(args.out)
    check_image_format(out, bit_depth, option="--out")
    if n_frames > 1 and not _FRAME_RUN.search(out.name):
        raise BivarError(f"--out {out}: with --frames {n_frames} put a run of # in the file name for the "
                         "frame number, e.g. frame_####.png")
    if n_frames > 1 and args.reference:
        raise BivarError("--reference compares one image: use it without --frames, or with --frames 1")
    # Every output is checked before the inputs are read and the frames rendered.
    inputs = _command_inputs(args)
    for frame in range(1, n_frames + 1):
        check_output(frame_path(out, frame), option="--out", suffixes=IMAGE_SUFFIXES, inputs=inputs)
    stats_json = Path(args.stats_json) if args.stats_json else None
    if stats_json is not None:
        frames = {f"the --out image of frame {k}": frame_path(out, k) for k in range(1, n_frames + 1)}
        check_output(stats_json, option="--stats-json", inputs={**inputs, **frames})
    n_parts = _whole_number("--segments", args.segments, 1, MAX_SEGMENTS)
    approx_error = None if args.approx_error is None else _approx_error(args)
    width = None if args.width is None else _whole_number("--width", args.width, 1, MAX_IMAGE_SIDE)
    height = None if args.height is None else _whole_number("--height", args.height, 1, MAX_IMAGE_SIDE)
    background = None if args.background is None else _background(args.background)
    # What the user did not give is made from the mesh and written beside the image, to edit.
    made = {name: out.with_name(f"{out.name.split('#')[0].removesuffix(out.suffix).rstrip('_-.') or 'bivar'}"
                                f"_{name}.json")
            for name in ("tf", "camera") if getattr(args, name) is None}
    for name, path in made.items():
        check_output(path, option=f"the starter --{name} file", suffixes=(".json",), inputs=inputs)
    tf = None if args.tf is None else load_transfer_function(args.tf)
    camera = None if args.camera is None else load_camera(args.camera)
    if camera is not None and (width is not None or height is not None):
        camera = dataclasses.replace(camera, width=width or camera.width, height=height or camera.height)
    size = (camera.width, camera.height) if camera is not None else (width or DEFAULT_SIZE[0], height or DEFAULT_SIZE[1])
    reference = None if args.reference is None or camera is None else _reference_image(args.reference, camera)
    check_image_cost(*size, args.backend)   # before the mesh is read
    if args.backend == "gl":
        # Fail early (before the import) when there is no EGL / GL 3.3.
        from .gl.context import shared_context
        shared_context()
    mesh, load_seconds = _timed_load(args)
    shown_steps = frame_steps(args, n_frames)   # the time step of each frame of a series, else None
    if camera is None:
        camera = Camera.fit(mesh, *size)
        write_output(made["camera"], document_text(camera), option="the starter camera")
        print(f"camera: framing the whole mesh, {size[0]}x{size[1]}; wrote {made['camera']}", file=sys.stderr)
        reference = None if args.reference is None else _reference_image(args.reference, camera)
    if tf is None:
        tf = starter_tf(mesh)
        where = ", ".join(f"s = {w.center[0]:.4g}" for w in tf.widgets)
        write_output(made["tf"], document_text(tf), option="the starter transfer function")
        print(f"transfer function: starter, {len(tf.widgets)} widgets on {mesh.scalar_name!r} at {where}; "
              f"wrote {made['tf']}", file=sys.stderr)
    if args.mode != "1d":
        for line in band_warnings(mesh, tf):
            print(f"warning: {line}", file=sys.stderr)

    if args.workers is not None or args.scheduler is not None:     # the frames on Dask (bivar.parallel)
        from .parallel.frames import cli_render_frames
        return cli_render_frames(args, tf, camera, n_frames=n_frames, degrees=degrees, frame_path=frame_path,
                                 n_parts=n_parts, background=background, stats_json=stats_json,
                                 load_seconds=load_seconds, steps=shown_steps)
    records, total_seconds, image = [], 0.0, None
    progress = _progress_printer() if args.backend == "cpu" else None
    # One renderer a mesh: a turntable uploads once, a time series once a step.
    with FrameRenderers(args, mesh, shown_steps, lambda m, cells: Renderer(m, backend=args.backend, cells=cells)) as renderers:
        for k in range(n_frames):
            renderer = renderers.frame(k)
            # Frame k + 1 at k * DEGREES / N: a 360 orbit loops without repeating frame 1.
            frame, angle = k + 1, k * degrees / n_frames
            view = orbit_camera(camera, angle)  # angle 0: the camera itself, bit for bit
            path = frame_path(out, frame)
            image = renderer.render(tf, view, mode=args.mode, method=args.method, segments=n_parts,
                                    approx_error=approx_error, progress=progress, warn_bands=False)
            stats = image.stats
            total_seconds += 1e-3 * stats["total_ms"]
            if approx_error is not None:
                _approx_report(stats, frame)
            image.save(path, background=background, bit_depth=bit_depth)
            records.append({"frame": frame, "file": str(path), "degrees": angle, **renderers.record(), **stats})
            steps = ", ".join(f"{name.removesuffix('_ms')} {1e-3 * v:.2f} s" for name, v in stats.items()
                              if name.endswith("_ms") and name != "total_ms" and v > 0)
            if n_frames == 1:
                if args.backend == "gl":
                    extra = f"method {stats['method']} ({stats['method_reason']})" + (
                        f", order {stats['order']}" if stats["method"] == "pt"
                        else f", {stats['ray_layers']} entry layers")
                else:
                    extra = f"{stats['segments']:,} segments"
                setup = (f"; GL setup {renderers.setup_seconds + renderer.setup_seconds:.2f} s"
                         if args.backend == "gl" else "")
                print(f"{path}: {camera.width}x{camera.height}, mode {args.mode}, backend {args.backend}; "
                      f"{stats['cells_drawn']:,} of {stats['cells_total']:,} cells drawn "
                      f"({stats['cells_total'] - stats['cells_drawn']:,} culled), {extra}; "
                      f"render {1e-3 * stats['total_ms']:.2f} s ({steps}){setup}; import {load_seconds:.2f} s")
            else:
                at = "" if renderers.step is None else f"step {renderers.step}, "
                print(f"frame {frame}/{n_frames} {path}: {at}{angle:.6g} deg, {stats['cells_drawn']:,} cells drawn, "
                      f"render {1e-3 * stats['total_ms']:.2f} s ({steps})", flush=True)
    setup_seconds = renderers.setup_seconds
    if n_frames > 1:
        setup = f", GL setup {setup_seconds:.2f} s" if args.backend == "gl" else ""
        print(f"{n_frames} frames, {degrees:.6g} deg in all: {camera.width}x{camera.height}, mode {args.mode}, "
              f"backend {args.backend}; render {total_seconds:.2f} s ({1e3 * total_seconds / n_frames:.1f} ms "
              f"a frame){setup}; import {load_seconds:.2f} s")
    if stats_json is not None:
        from .api import stats_document
        report = stats_document(records, import_seconds=load_seconds, setup_seconds=setup_seconds,
                                orbit_degrees=degrees)
        write_output(stats_json, json.dumps(report, indent=1, allow_nan=False) + "\n", option="--stats-json")
        print(f"wrote {stats_json}")
    if reference is not None:
        error = image_error(image.pixels, reference)
        print(f"error against {args.reference}: RMSE {error['rmse']:.3e}, max abs {error['max_abs']:.3e}")
    return 0


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Each option's default shown in --help (unless its help says it, or there is none); epilogs as written."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("default" in text or action.default in (None, False, argparse.SUPPRESS)
                or action.option_strings == [] and action.nargs in ("?", "*")):
            return text
        return f"{text} (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors as one line, like every other bad input (exit status 2)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message):
        self.exit(2, f"bivar: error: {message} (see {self.prog} --help)\n")


# The examples at the end of each command's --help (paths are the checkout's samples).
EXAMPLES = {
    "info": """examples:
  bivar info samples/lox_post/post_tets.vtu
  bivar info --xyz samples/bluntfin/bluntfinxyz.bin --q samples/bluntfin/bluntfinq.bin --json
  bivar info 'flow_*.vtu'          # a time series: its steps and the s and g ranges over all of them""",
    "histogram": """examples:
  bivar histogram samples/lox_post/post_tets.vtu --scalar Pressure --out hist.png
  bivar histogram samples/lox_post/post_tets.vtu --tf samples/gallery/lox_box_tf.json --out hist.png""",
    "render": """examples:
  bivar render mesh.vtu --out picture.png     # writes picture_tf.json and picture_camera.json to edit
  bivar render mesh.vtu --tf picture_tf.json --camera picture_camera.json --out picture.exr
  bivar render mesh.vtu --out picture.png --bit-depth 16 --background 1,1,1
  bivar render mesh.vtu --backend cpu --out exact.npy --width 320 --height 240
  bivar render mesh.vtu --frames 36 --orbit 360 --out turn_##.png --stats-json turn.json
  bivar render series.pvd --time 0.5 --out half.png
  bivar render series.pvd --frames steps --orbit 90 --out step_###.png""",
    "doctor": """examples:
  bivar doctor                 # GL context, Blender's gpu module, limits, a small render per backend and mode
  bivar doctor --no-blender --json""",
    "convert": """examples:
  bivar convert samples/notch_stress/notch_stress_fixed.vtk notch.vtu""",
    "gallery": """examples:
  bivar gallery docs/                       # every picture, the histograms, the strips and docs/gallery.md
  bivar gallery /tmp/out --only lox_box --backend cpu""",
}


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="bivar", description=__doc__.split("\n")[0])
    parser.add_argument("--version", action="version", version=f"bivar {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    info = commands.add_parser("info", help="print a mesh's size, ranges and band-frequency limit")
    _mesh_arguments(info)
    info.add_argument("--json", action="store_true", help="print the numbers as JSON")
    info.set_defaults(run=cmd_info)

    histogram = commands.add_parser("histogram", help="draw the 2D (s, g) histogram with widget footprints")
    _mesh_arguments(histogram)
    histogram.add_argument("--tf", help="transfer function whose widgets to draw over the histogram")
    histogram.add_argument("--bins", default="256", help="bins along s, 2 to 8192 (half as many along g)")
    histogram.add_argument("--g-max", help="end of the g axis (default: 99.5th percentile of g)")
    histogram.add_argument("--g-min", help="start of the g axis (default: the smallest g)")
    histogram.add_argument("--s-range", help="LO,HI: the s window to show (default: the data's s range)")
    histogram.add_argument("--scale", choices=("log", "linear"), default="log",
                           help="colour of a bin: log(1 + count) or the count itself")
    histogram.add_argument("--out", required=True, help="PNG file to write")
    histogram.set_defaults(run=cmd_histogram)

    render = commands.add_parser("render", help="render a mesh, a transfer function and a camera to an image")
    _mesh_arguments(render)
    render.add_argument("--tf", help="bivar-tf/1 JSON file (default: a starter transfer function from the "
                                      "mesh's histogram, written beside --out as OUT_tf.json)")
    render.add_argument("--camera", help="bivar-camera/1 JSON file (default: a camera that frames the whole "
                                          "mesh, 1024x768, written beside --out as OUT_camera.json)")
    render.add_argument("--out", required=True, help="output image by suffix: .png (sRGB, 8 or 16 bits), .exr "
                                                     "(32-bit float premultiplied linear RGBA) or .npy (float32)")
    render.add_argument("--bit-depth", choices=[str(b) for b in PNG_BIT_DEPTHS], default="8",
                        help="bits per channel of a .png")
    render.add_argument("--backend", choices=BACKENDS, default="gl",
                        help="gl: the GPU pass (OpenGL 3.3 on EGL, headless); cpu: the exact reference renderer")
    render.add_argument("--mode", choices=MODES, default="analytic",
                        help="analytic: exact pre-integration; approx: N linear parts per segment; 1d: the "
                             "transfer function's 1D part")
    render.add_argument("--method", choices=METHODS, default="auto",
                        help="gl backend: auto (by the cost model `bivar doctor --calibrate` keeps, else the "
                             "cells-per-pixel rule), projected tetrahedra (the paper's figures) or ray casting "
                             "through the cells (OpenGL 4.3); the stats say which ran and why")
    render.add_argument("--segments", default="10", metavar="N",
                        help=f"parts per segment in approx mode (1 to {MAX_SEGMENTS:,}; the gl backend takes "
                             "up to 1024)")
    render.add_argument("--approx-error", metavar="E",
                        help="approx mode: instead of --segments, each segment takes the parts that keep every "
                             "pixel within E (0 < E <= 1) of the exact image, by an a-priori bound")
    render.add_argument("--width", metavar="W", help="override the camera's width")
    render.add_argument("--height", metavar="H", help="override the camera's height")
    render.add_argument("--background", help="PNG only: composite over this linear RGB colour, e.g. 1,1,1 "
                                             "(default: keep the alpha channel)")
    render.add_argument("--reference", help="a reference .npy to report the RMSE and max error against "
                                            "(one frame only)")
    render.add_argument("--frames", default="1", metavar="N",
                        help="render N frames of a turntable (of a time series: spread over its "
                             "time, or --frames steps for one frame a step); --out then needs a run of # "
                             "for the frame number, counted from 1: frame_####.png")
    render.add_argument("--orbit", default="0", metavar="DEGREES",
                        help="turn the camera about its target, around its up vector, by DEGREES over all "
                             "frames: frame number k+1 (k = 0..N-1) is the view at k*DEGREES/N, so 360 loops "
                             "without repeating the first view")
    render.add_argument("--stats-json", metavar="FILE",
                        help="write each frame's record to FILE as JSON (bivar.Image.stats): total_ms and the GL "
                             "stages cull/sort/upload/draw/readback_ms (cpu: sort, upload, readback are 0 and draw "
                             "is trace + integrate + composite)")
    from .parallel import add_frame_arguments
    add_frame_arguments(render)
    render.set_defaults(run=cmd_render)

    from .doctor import add_parser as add_doctor_parser
    add_doctor_parser(commands)

    from .io.convert import add_convert_parser
    add_convert_parser(commands)

    from .gallery import add_gallery_parser
    add_gallery_parser(commands)
    for name, parser_of_command in commands.choices.items():
        parser_of_command.epilog = EXAMPLES.get(name)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    # Warnings are held until the command ends: after an error the one line says what went wrong, so the
    # numpy warnings on the way there are dropped; after a success they are shown.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        status = _run(args)
    if status == 0:
        for warning in caught:
            warnings.showwarning(warning.message, warning.category, warning.filename, warning.lineno)
    return status


def _run(args) -> int:
    try:
        return args.run(args)
    except BivarError as error:
        print(f"bivar: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"bivar: error: {error}", file=sys.stderr)
        return 2
    except MemoryError:
        # The cost checks (bivar.core.limits) should have refused this input up front.
        print("bivar: error: out of memory: this input needs more than the machine has (the estimate before "
              "the work missed it; please report the input)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
