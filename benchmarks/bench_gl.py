"""Speed against error of the GL pass, and VTK's projected tetrahedra as the peer.

    .venv/bin/python benchmarks/bench_gl.py [--size 512] [--views 3] [--repeat 3]
                                            [--samples bluntfin lox] [--out out/bench_gl]

For each sample and view (the sample camera, then orbits of it around its
target): the GL pass in modes 1d, analytic and approx N = 1, 2, 4, 10, 20, and
VTK's ``vtkProjectedTetrahedraMapper`` (through pyvista, off screen) with the
equivalent 1D transfer function, all at the same size and camera. A frame is
timed as the median of ``--repeat`` renders of an unchanged view (so the GL
pass does not re-sort; the sort of the first frame is reported apart). Errors
are RMSE / max abs over RGBA against the exact CPU reference (``analytic`` for
the 2D modes, ``1d`` for the 1d mode and for VTK), computed once and cached in
``--out`` (they take minutes). Prints a table, writes ``results.json`` and
``speed_vs_error.png`` (error against ms per frame).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# VTK picks an X window unless told otherwise; headless here means EGL.
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
SAMPLES = {
    "bluntfin": (ROOT / "samples/bluntfin/bluntfin_tets.vtu", ROOT / "samples/bluntfin_tf.json",
                 ROOT / "samples/bluntfin_camera.json"),
    "lox": (ROOT / "samples/lox_post/post_tets.vtu", ROOT / "samples/lox_tf.json", ROOT / "samples/lox_camera.json"),
}
MODES = [("1d", 1), ("analytic", 1), ("approx", 1), ("approx", 2), ("approx", 4), ("approx", 10), ("approx", 20)]


def reference(cache: Path, key: str, mesh, tf, camera, mode: str):
    from bivar.core.render import render_cpu

    path = cache / f"ref_{key}_{mode}.npy"
    meta = cache / f"ref_{key}_{mode}.json"
    want = {"camera": camera.to_dict(), "tf": tf.to_dict(), "mode": mode, "n_tets": mesh.n_tets}
    if path.exists() and meta.exists() and json.loads(meta.read_text()) == want:
        return np.load(path)
    clock = time.perf_counter()
    image = render_cpu(mesh, tf, camera, mode=mode)
    print(f"  cpu reference {key} {mode}: {time.perf_counter() - clock:.1f} s", flush=True)
    np.save(path, image)
    meta.write_text(json.dumps(want))
    return image


# ---------------------------------------------------------------------------
# The peer: VTK's projected tetrahedra

class VTKPeer:
    """vtkProjectedTetrahedraMapper with the transfer function's 1D part."""

    def __init__(self, mesh, tf, size):
        import pyvista as pv
        import vtk

        cells = np.hstack([np.full((mesh.n_tets, 1), 4), mesh.tets]).ravel()
        grid = pv.UnstructuredGrid(cells, np.full(mesh.n_tets, pv.CellType.TETRA, np.uint8), mesh.points)
        grid.point_data["s"] = mesh.scalar
        grid.set_active_scalars("s")
        t1d = tf.transfer1d
        color = vtk.vtkColorTransferFunction()
        opacity = vtk.vtkPiecewiseFunction()
        # VTK's PT: alpha = 1 - exp(-attenuation * thickness / unit_distance) with the
        # attenuation (the scalar opacity) stored in 8 bits, so at most 1: scale our
        # extinction a/u into [0, 1] and the unit distance with it (same product).
        scale = max(1.0, float(t1d.rgba[:, 3].max()))
        for s, (r, g, b, a) in zip(t1d.s, t1d.rgba):
            color.AddRGBPoint(float(s), float(r), float(g), float(b))
            opacity.AddPoint(float(s), float(a) / scale)
        prop = vtk.vtkVolumeProperty()
        prop.SetColor(color)
        prop.SetScalarOpacity(opacity)
        prop.SetScalarOpacityUnitDistance(tf.unit_distance / scale)
        prop.SetInterpolationTypeToLinear()
        prop.ShadeOff()
        mapper = vtk.vtkProjectedTetrahedraMapper()
        mapper.SetInputData(grid)
        mapper.SetScalarModeToUsePointData()
        self.volume = vtk.vtkVolume()
        self.volume.SetMapper(mapper)
        self.volume.SetProperty(prop)
        self.plotter = pv.Plotter(off_screen=True, window_size=list(size))
        self.plotter.set_background("black")
        self.plotter.ren_win.SetAlphaBitPlanes(1)
        self.plotter.renderer.AddVolume(self.volume)
        self.size = size

    def render(self, camera):
        cam = self.plotter.camera
        cam.position = tuple(camera.position)
        cam.focal_point = tuple(camera.target)
        cam.up = tuple(camera.up)
        cam.view_angle = camera.fov_y
        self.plotter.renderer.ResetCameraClippingRange()
        window = self.plotter.ren_win
        clock = time.perf_counter()
        window.Render()
        self._finish(window)
        seconds = time.perf_counter() - clock
        return seconds

    @staticmethod
    def _finish(window):
        # Render() may return before llvmpipe has drawn: reading one pixel waits for it.
        import vtk

        probe = vtk.vtkFloatArray()
        window.GetRGBAPixelData(0, 0, 0, 0, 0, probe)

    def image(self):
        import vtk

        width, height = self.size
        data = vtk.vtkFloatArray()
        self.plotter.ren_win.GetRGBAPixelData(0, 0, width - 1, height - 1, 0, data)
        from vtk.util.numpy_support import vtk_to_numpy

        return vtk_to_numpy(data).reshape(height, width, 4)[::-1].astype(np.float32)

    def close(self):
        self.plotter.close()


def views_of(name, size, n_views):
    from bivar.core.camera import load_camera, orbit_camera

    base = dataclasses.replace(load_camera(SAMPLES[name][2]), width=size, height=size)
    return [orbit_camera(base, 120.0 * k / max(n_views, 1)) for k in range(n_views)]


def vtk_worker(args) -> int:
    from bivar.core.transfer import load_transfer_function
    from bivar.io.readers import read_mesh

    name, out = args.vtk_worker, Path(args.out)
    mesh = read_mesh(SAMPLES[name][0])
    tf = load_transfer_function(SAMPLES[name][1])
    peer = VTKPeer(mesh, tf, (args.size, args.size))
    times = []
    for v, camera in enumerate(views_of(name, args.size, args.views)):
        peer.render(camera)  # the first render builds VTK's structures
        times.append([peer.render(camera) for _ in range(args.repeat)])
        np.save(out / f"vtk_{name}_v{v}_{args.size}.npy", peer.image())
    peer.close()
    (out / f"vtk_{name}_{args.size}.json").write_text(json.dumps(times))
    return 0


# ---------------------------------------------------------------------------

def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--views", type=int, default=3)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--samples", nargs="+", default=["bluntfin", "lox"], choices=list(SAMPLES))
    parser.add_argument("--no-vtk", action="store_true")
    parser.add_argument("--out", default=str(ROOT / "out" / "bench_gl"))
    parser.add_argument("--refs-only", action="store_true", help="only compute and cache the CPU references")
    parser.add_argument("--vtk-worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.vtk_worker:
        return vtk_worker(args)

    from bivar.core.render import image_error
    from bivar.core.transfer import load_transfer_function
    from bivar.gl import GLRenderer, GLStats
    from bivar.io.readers import read_mesh

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in args.samples:
        mesh_path, tf_path, cam_path = SAMPLES[name]
        mesh = read_mesh(mesh_path)
        tf = load_transfer_function(tf_path)
        views = views_of(name, args.size, args.views)
        if args.refs_only:
            for v, camera in enumerate(views):
                for mode in ("analytic", "1d"):
                    reference(out, f"{name}_v{v}_{args.size}", mesh, tf, camera, mode)
            continue
        clock = time.perf_counter()
        renderer = GLRenderer(mesh)
        setup = time.perf_counter() - clock
        print(f"{name}: {mesh.n_tets:,} tets, GL setup {setup:.2f} s", flush=True)
        for v, camera in enumerate(views):
            key = f"{name}_v{v}_{args.size}"
            refs = {mode: reference(out, key, mesh, tf, camera, mode) for mode in ("analytic", "1d")}
            if args.refs_only:
                continue
            for mode, n_parts in MODES:
                first = GLStats()
                renderer.render(tf, camera, mode=mode, n_parts=n_parts, stats=first)
                frames, last, image = [], None, None
                for _ in range(args.repeat):
                    stats = GLStats()
                    clock = time.perf_counter()
                    image = renderer.render(tf, camera, mode=mode, n_parts=n_parts, stats=stats)
                    frames.append(time.perf_counter() - clock)
                    last = stats
                err = image_error(image, refs["1d" if mode == "1d" else "analytic"])
                label = mode if mode != "approx" else f"approx N={n_parts}"
                rows.append({"sample": name, "view": v, "method": label, "ms": 1e3 * statistics.median(frames),
                             "rmse": err["rmse"], "max_abs": err["max_abs"],
                             "cells_drawn": last.cells_drawn, "cells_total": last.cells_total,
                             "split_ms": {k: 1e3 * s for k, s in last.seconds.items()},
                             "first_frame_sort_ms": 1e3 * first.seconds.get("sort", 0.0),
                             "first_frame_upload_ms": 1e3 * first.seconds.get("upload", 0.0)})
                print(f"  view {v} {label:13s} {rows[-1]['ms']:8.1f} ms  RMSE {err['rmse']:.2e}  max {err['max_abs']:.2e}",
                      flush=True)
        renderer.release()
        if not args.no_vtk:
            # VTK in its own process: its EGL window initializes (and may
            # terminate) the process's EGL display, which kills other contexts.
            import subprocess

            subprocess.run([sys.executable, __file__, "--vtk-worker", name, "--size", str(args.size),
                            "--views", str(args.views), "--repeat", str(args.repeat), "--out", str(out)], check=True)
            vtk_rows = json.loads((out / f"vtk_{name}_{args.size}.json").read_text())
            for v, seconds in enumerate(vtk_rows):
                key = f"{name}_v{v}_{args.size}"
                err = image_error(np.load(out / f"vtk_{key}.npy"), np.load(out / f"ref_{key}_1d.npy"))
                rows.append({"sample": name, "view": v, "method": "VTK PT 1d", "ms": 1e3 * statistics.median(seconds),
                             "rmse": err["rmse"], "max_abs": err["max_abs"], "cells_drawn": mesh.n_tets,
                             "cells_total": mesh.n_tets, "split_ms": {}, "first_frame_sort_ms": None})
                print(f"  view {v} {'VTK PT 1d':13s} {rows[-1]['ms']:8.1f} ms  RMSE {err['rmse']:.2e}  max {err['max_abs']:.2e}",
                      flush=True)

    if args.refs_only:
        return 0
    (out / "results.json").write_text(json.dumps(rows, indent=1))
    print_table(rows)
    plot(rows, out / "speed_vs_error.png")
    targets(rows)
    return 0


def summary(rows):
    """Median over views per (sample, method)."""
    table = {}
    for r in rows:
        table.setdefault((r["sample"], r["method"]), []).append(r)
    out = []
    for (sample, method), rs in table.items():
        split = {}
        for k in rs[0]["split_ms"]:
            split[k] = statistics.median(r["split_ms"].get(k, 0.0) for r in rs)
        sorts = [r["first_frame_sort_ms"] for r in rs if r["first_frame_sort_ms"] is not None]
        out.append({"sample": sample, "method": method, "ms": statistics.median(r["ms"] for r in rs),
                    "rmse": statistics.median(r["rmse"] for r in rs), "max_abs": max(r["max_abs"] for r in rs),
                    "cells": f"{rs[0]['cells_drawn']:,}/{rs[0]['cells_total']:,}", "split": split,
                    "sort_ms": statistics.median(sorts) if sorts else None})
    return out


def print_table(rows):
    print()
    head = f"{'sample':9s} {'method':13s} {'ms/frame':>9s} {'RMSE':>9s} {'max abs':>9s} {'cells':>17s}  split (ms: cull/sort/upload/draw/readback; first-frame sort)"
    print(head)
    print("-" * len(head))
    for s in summary(rows):
        split = "/".join(f"{s['split'].get(k, 0):.0f}" for k in ("cull", "sort", "upload", "draw", "readback")) if s["split"] else "-"
        sort = f"; sort {s['sort_ms']:.0f}" if s["sort_ms"] is not None else ""
        print(f"{s['sample']:9s} {s['method']:13s} {s['ms']:9.1f} {s['rmse']:9.2e} {s['max_abs']:9.2e} {s['cells']:>17s}  {split}{sort}")


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows_s = summary(rows)
    samples = sorted({r["sample"] for r in rows_s})
    fig, axes = plt.subplots(1, len(samples), figsize=(6 * len(samples), 4.5), squeeze=False)
    for ax, sample in zip(axes[0], samples):
        for r in (r for r in rows_s if r["sample"] == sample):
            marker = "s" if r["method"].startswith("VTK") else ("o" if r["method"].startswith("approx") else "D")
            ax.loglog(r["ms"], max(r["rmse"], 1e-9), marker, ms=8)
            ax.annotate(r["method"], (r["ms"], max(r["rmse"], 1e-9)), textcoords="offset points", xytext=(5, 4), fontsize=8)
        ax.set_xlabel("ms per frame (median, llvmpipe)")
        ax.set_ylabel("RMSE vs exact CPU reference (RGBA)")
        ax.set_title(f"{sample}: speed against error")
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def targets(rows):
    s = {(r["sample"], r["method"]): r for r in summary(rows)}
    a, one, vtk = s.get(("bluntfin", "analytic")), s.get(("bluntfin", "1d")), s.get(("bluntfin", "VTK PT 1d"))
    if a and vtk:
        print(f"target 1: analytic {a['ms']:.0f} ms <= VTK PT / 2 = {vtk['ms'] / 2:.0f} ms: "
              f"{'met' if a['ms'] <= vtk['ms'] / 2 else 'NOT met'} (ratio {a['ms'] / vtk['ms']:.2f})")
    if a and one:
        print(f"target 2: analytic {a['ms']:.0f} ms <= 1.5 x 1d = {1.5 * one['ms']:.0f} ms: "
              f"{'met' if a['ms'] <= 1.5 * one['ms'] else 'NOT met'} (ratio {a['ms'] / one['ms']:.2f})")


if __name__ == "__main__":
    sys.exit(main())
