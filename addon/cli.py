"""The `bivar` command line: inspect meshes, draw their histogram, render images.

    bivar info MESH
    bivar histogram MESH [--tf TF.json] --out hist.png
    bivar render MESH --tf TF.json --camera CAM.json --out OUT.npy|OUT.png
                 [--backend gl|cpu] [--mode analytic|approx|1d] [--segments N]

MESH is any file pyvista reads, or PLOT3D given as ``--xyz F --q F``. Bad input
ends with one line naming the problem and exit status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from .core.errors import BivarError

BACKENDS = ("gl", "cpu")


def _mesh_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mesh", nargs="?", help="mesh file (.vtu, .vtk, .msh, .exo, ...)")
    parser.add_argument("--xyz", help="PLOT3D grid file (instead of MESH)")
    parser.add_argument("--q", help="PLOT3D solution file (with --xyz)")
    parser.add_argument("--scalar", help="point array to render (default: the active scalars)")
    parser.add_argument("--gmag", help="point array to use as gradient magnitude (default: |grad s|)")
    parser.add_argument("--drop-nonfinite", action="store_true",
                        help="drop cells touching NaN/inf values instead of failing")


def _load_mesh(args):
    from .io.readers import read_mesh, read_plot3d

    if args.xyz or args.q:
        if not (args.xyz and args.q) or args.mesh:
            raise BivarError("PLOT3D input needs both --xyz and --q, and no MESH argument")
        return read_plot3d(args.xyz, args.q, scalar=args.scalar or "Density", gmag=args.gmag,
                           drop_nonfinite=args.drop_nonfinite)
    if not args.mesh:
        raise BivarError("no mesh given: pass a mesh file, or --xyz and --q for PLOT3D")
    return read_mesh(args.mesh, scalar=args.scalar, gmag=args.gmag, drop_nonfinite=args.drop_nonfinite)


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
    if args.json:
        print(json.dumps({"summary": summary, "bands": bands, "import_seconds": seconds}, indent=2, default=float))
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
    ]
    width = max(len(k) for k, _ in lines)
    for key, value in lines:
        print(f"{key:<{width}}  {value}")
    return 0


def cmd_histogram(args) -> int:
    from .core.analysis import histogram2d
    from .core.transfer import load_transfer_function
    from .plots import histogram_figure

    tf = load_transfer_function(args.tf) if args.tf else None
    mesh, _ = _timed_load(args)
    # Gradient magnitudes have long tails (the Blunt Fin's 99th percentile is
    # 26, its maximum 168): by default the g axis ends at the 99.5th percentile.
    g_max = args.g_max if args.g_max else float(np.percentile(mesh.gmag, 99.5))
    counts, s_edges, g_edges = histogram2d(mesh, bins=(args.bins, args.bins // 2),
                                           g_range=(float(mesh.gmag.min()), g_max))
    footprints = [] if tf is None else [w.footprint(k, float(s_edges[0]), float(s_edges[-1]))
                                        for k, w in enumerate(tf.widgets)]
    histogram_figure(counts, s_edges, g_edges, footprints, args.out,
                     title=f"{Path(args.mesh or args.q).name}: {mesh.scalar_name} x |grad|")
    print(f"wrote {args.out}")
    return 0


def _progress_printer():
    """Progress on stderr, one line per stage, rewritten in place on a terminal."""
    tty = sys.stderr.isatty()

    def show(stage: str, fraction: float) -> None:
        if tty:
            print(f"\r{stage:>10} {100 * fraction:5.1f}%", end="\n" if fraction >= 1 else "", file=sys.stderr)
        elif fraction == 0:
            print(f"{stage}...", file=sys.stderr)
    return show


def cmd_render(args) -> int:
    from .core.camera import load_camera
    from .core.image import save_image
    from .core.render import RenderStats, image_error, render_cpu
    from .core.transfer import load_transfer_function

    tf = load_transfer_function(args.tf)
    camera = load_camera(args.camera)
    if args.width or args.height:
        camera = dataclasses.replace(camera, width=args.width or camera.width, height=args.height or camera.height)
    out = Path(args.out)
    if out.suffix.lower() not in (".npy", ".png"):
        raise BivarError(f"--out {out}: use a .npy (float32 RGBA) or .png file name")
    background = None
    if args.background:
        try:
            background = [float(v) for v in args.background.split(",")]
            assert len(background) == 3
        except (ValueError, AssertionError):
            raise BivarError(f"--background {args.background!r}: give three numbers, e.g. 1,1,1") from None
    if args.backend == "gl":
        # Fail early (before the import) when there is no EGL / GL 3.3.
        from .gl.context import shared_context
        shared_context()
    mesh, load_seconds = _timed_load(args)
    clock = time.perf_counter()
    if args.backend == "gl":
        from .gl import GLStats, render_gl
        stats = GLStats()
        image = render_gl(mesh, tf, camera, mode=args.mode, n_parts=args.segments, stats=stats)
        extra = f"order {stats.order}"
    else:
        stats = RenderStats()
        image = render_cpu(mesh, tf, camera, mode=args.mode, n_parts=args.segments, stats=stats,
                           progress=_progress_printer())
        extra = f"{stats.segments:,} segments"
    seconds = time.perf_counter() - clock
    save_image(out, image, background)
    steps = ", ".join(f"{k} {v:.2f} s" for k, v in stats.seconds.items())
    print(f"{out}: {camera.width}x{camera.height}, mode {args.mode}, backend {args.backend}; "
          f"{stats.cells_drawn:,} of {stats.cells_total:,} cells drawn ({stats.cells_culled:,} culled), "
          f"{extra}; render {seconds:.2f} s ({steps}); import {load_seconds:.2f} s")
    if args.reference:
        reference = np.load(args.reference)
        error = image_error(image, reference)
        print(f"error against {args.reference}: RMSE {error['rmse']:.3e}, max abs {error['max_abs']:.3e}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="bivar", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)

    info = commands.add_parser("info", help="print a mesh's size, ranges and band-frequency limit")
    _mesh_arguments(info)
    info.add_argument("--json", action="store_true", help="print the numbers as JSON")
    info.set_defaults(run=cmd_info)

    histogram = commands.add_parser("histogram", help="draw the 2D (s, g) histogram with widget footprints")
    _mesh_arguments(histogram)
    histogram.add_argument("--tf", help="transfer function whose widgets to draw over the histogram")
    histogram.add_argument("--bins", type=int, default=256, help="bins along s (half as many along g)")
    histogram.add_argument("--g-max", type=float, help="end of the g axis (default: 99.5th percentile of g)")
    histogram.add_argument("--out", required=True, help="PNG file to write")
    histogram.set_defaults(run=cmd_histogram)

    render = commands.add_parser("render", help="render a mesh, a transfer function and a camera to an image")
    _mesh_arguments(render)
    render.add_argument("--tf", required=True, help="bivar-tf/1 JSON file")
    render.add_argument("--camera", required=True, help="bivar-camera/1 JSON file")
    render.add_argument("--out", required=True, help="output image: .npy (float32 RGBA) or .png (8-bit sRGB)")
    render.add_argument("--backend", choices=BACKENDS, default="gl",
                        help="gl: the GPU projected-tetrahedra pass (OpenGL 3.3 on EGL, headless; default); "
                             "cpu: the exact reference renderer")
    render.add_argument("--mode", choices=("analytic", "approx", "1d"), default="analytic")
    render.add_argument("--segments", type=int, default=10, help="parts per segment in approx mode")
    render.add_argument("--width", type=int, help="override the camera's width")
    render.add_argument("--height", type=int, help="override the camera's height")
    render.add_argument("--background", help="PNG only: composite over this linear RGB colour, e.g. 1,1,1")
    render.add_argument("--reference", help="a reference .npy to report the RMSE and max error against")
    render.set_defaults(run=cmd_render)
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except BivarError as error:
        print(f"bivar: error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        print(f"bivar: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
