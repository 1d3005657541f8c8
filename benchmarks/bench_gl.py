"""Speed against error of both GL paths, with VTK's projected tetrahedra as the peer, camera turning every frame.

    .venv/bin/python benchmarks/bench_gl.py [--sizes 512x512] [--frames 3]
                                            [--samples bluntfin lox616 standin4m] [--modes ...]
                                            [--methods pt rays auto] [--no-vtk] [--no-error]
                                            [--out out/bench_gl] [--md docs/speed_vs_error.md]

For each sample and image size, every mode renders ``--frames`` frames with
each method (``pt``: projected tetrahedra, ``rays``: ray casting through the
cells; ``auto``: one frame, the first turned view, naming what the planner's
cost model picks there, its error that of the method it picked) while
the camera turns 1 degree per frame about its target (so every frame gets a
new visibility order, as VTK re-sorts every frame), after one untimed frame
that compiles the program; the frame time is the median, with its split
(cull, sort, pack + upload, draw, readback). VTK's
``vtkProjectedTetrahedraMapper`` (through pyvista, off screen, in a child
process) renders the same turning frames with the equivalent 1D transfer
function; its first frame (building its structures) is reported apart, as is
our per-mesh preparation. Errors are RMSE / max abs over RGBA of each
method's first frame against the exact CPU reference of it (``analytic`` for
the 2D modes, ``1d`` for 1d and VTK), cached in ``--out`` (the 4M stand-in's
in ``out/table1``, shared with benchmarks/table1.py); at 512x512 only (``-``
elsewhere).

Samples: ``bluntfin`` and ``lox`` (samples/), ``lox616`` (the whole LOx Post
grid, 616,050 tets: benchmarks/bench_oneshot.py says where its files come
from and writes its .vtu; a starter transfer function and a camera fitted
to the frame), ``standin4m`` (3,853,524 tets: the Delta Wing-sized stand-in
of benchmarks/standins.py with its transfer function and camera) and
``synthetic1m`` (a Freudenthal-split 56^3 grid, 1,053,696 tets, smooth
analytic field); the stand-ins are not real data. Prints a markdown table,
writes ``results.json``, ``speed_vs_error.png`` and ``frame_time_vs_cells.png``;
with ``--md PAGE`` also the page that shows them (both plots beside it):

    .venv/bin/python benchmarks/bench_gl.py --md docs/speed_vs_error.md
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
sys.path.insert(0, str(ROOT / "benchmarks"))
from vtk_property import vtk_volume_property  # noqa: E402
# VTK picks an X window unless told otherwise; headless here means EGL.
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
SAMPLES = {
    "bluntfin": (ROOT / "samples/bluntfin/bluntfin_tets.vtu", ROOT / "samples/bluntfin_tf.json",
                 ROOT / "samples/bluntfin_camera.json"),
    "lox": (ROOT / "samples/lox_post/post_tets.vtu", ROOT / "samples/lox_tf.json", ROOT / "samples/lox_camera.json"),
}
OUT = ROOT / "out" / "bench_gl"
#: The stages of a frame's time (GLStats.seconds: PT's cull, sort, pack, upload, draw; the rays' entry, walk).
SPLIT = ("cull", "sort", "pack", "upload", "draw", "entry", "walk", "readback")
MODES = {"1d": ("1d", 1), "analytic": ("analytic", 1), "approx1": ("approx", 1), "approx4": ("approx", 4),
         "approx10": ("approx", 10), "approx20": ("approx", 20)}
SYNTHETIC_CELLS = 56


def synthetic_sample(cells: int = SYNTHETIC_CELLS):
    """A smooth field on a sheared, Freudenthal-split grid, with a TF and camera made for it."""
    from bivar.core.camera import Camera
    from bivar.core.mesh import build_mesh
    from bivar.core.tetrahedralize import freudenthal_structured
    from bivar.core.transfer import parse_transfer_function

    n = cells + 1
    axis = np.linspace(0.0, 1.0, n)
    zz, yy, xx = np.meshgrid(axis, axis, axis, indexing="ij")
    pts = np.stack([xx.ravel() + 0.1 * yy.ravel(), yy.ravel(), zz.ravel()], axis=1)
    s = np.sin(3 * pts[:, 0]) * np.cos(2 * pts[:, 1]) + pts[:, 2] ** 2
    mesh = build_mesh(pts, freudenthal_structured((n, n, n), pts), s, scalar_name="synthetic")
    g_hi = float(np.percentile(mesh.gmag, 99))
    tf = parse_transfer_function({"format": "bivar-tf/1", "unit_distance": 0.05, "widgets": [
        {"type": "box", "s": [0.6, 1.1], "g": [0.3 * g_hi, g_hi], "color": [1.0, 0.55, 0.15], "opacity": 1.5},
        {"type": "gaussian", "center": [-0.3, 0.5 * g_hi], "sigma": [0.15, 0.3 * g_hi], "support": 3.0,
         "color": [0.2, 0.6, 1.0], "opacity": 2.0},
        {"type": "sine_bands", "s": [-1.0, 2.0], "g": [0.0, 0.3 * g_hi], "period": 0.4, "half_width": 0.06,
         "color": [0.95, 0.95, 0.9], "opacity": 3.0}],
        "transfer1d": {"s": [-1.0, -0.3, 0.8, 2.0], "rgba": [[0, 0, 0, 0], [0.2, 0.6, 1.0, 1.0],
                                                             [1.0, 0.55, 0.15, 0.6], [1, 1, 1, 0]]},
        "shading": {"ambient": 0.6, "diffuse": 0.4}})
    camera = Camera([2.3, -1.6, 1.7], [0.55, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=512, height=512)
    return mesh, tf, camera


SAMPLE_NAMES = (*SAMPLES, "lox616", "standin4m", "synthetic1m")
#: The stand-in sized like the paper's Delta Wing (3,853,524 tets), benchmarks/standins.py.
STANDIN_4M = "deltawing_size"


def reference_cache(name: str, size, out: Path = OUT) -> tuple:
    """(folder, key) of the sample's cached CPU references at `size` (`out` for all but the 4M stand-in)."""
    if name == "standin4m":   # the same mesh, transfer function and cameras as table1.py: its references
        return ROOT / "out" / "table1", f"table1_{STANDIN_4M}" + ("" if tuple(size) == (512, 512)
                                                                   else f"_{size[0]}x{size[1]}")
    return Path(out), f"{name}_{size[0]}x{size[1]}"


def load_sample(name):
    """(mesh, tf, camera) of a sample (`SAMPLE_NAMES`)."""
    from bivar.io.documents import load_camera, load_transfer_function
    from bivar.io.readers import read_mesh

    if name == "synthetic1m":
        return synthetic_sample()
    if name == "standin4m":
        from standins import standin_camera, standin_mesh, standin_tf

        return standin_mesh(STANDIN_4M), standin_tf(), standin_camera()
    if name == "lox616":
        import bench_oneshot
        from bivar.core.camera import Camera

        bench_oneshot.prepare((512, 512))
        mesh = read_mesh(bench_oneshot.VTU)
        return mesh, load_transfer_function(bench_oneshot.TF), Camera.fit(mesh, 512, 512)
    mesh_path, tf_path, cam_path = SAMPLES[name]
    return read_mesh(mesh_path), load_transfer_function(tf_path), load_camera(cam_path)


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
        prop = vtk_volume_property(tf)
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


def turning(camera, size, frames):
    """`frames` + 1 cameras (the first untimed), turned 1 degree apart, at `size` = (width, height)."""
    from bivar.core.camera import orbit_camera

    base = dataclasses.replace(camera, width=size[0], height=size[1])
    return [orbit_camera(base, float(k)) for k in range(frames + 1)]


def vtk_worker(args) -> int:
    name, out, size = args.vtk_worker, Path(args.out), parse_size(args.sizes[0])
    mesh, tf, camera = load_sample(name)
    peer = VTKPeer(mesh, tf, size)
    cameras = turning(camera, size, args.frames)
    first = peer.render(cameras[0])  # the first render builds VTK's structures
    np.save(out / f"vtk_{name}_{size[0]}x{size[1]}.npy", peer.image())
    times = [peer.render(c) for c in cameras[1:]]
    peer.close()
    (out / f"vtk_{name}_{size[0]}x{size[1]}.json").write_text(json.dumps({"first": first, "frames": times}))
    return 0


def parse_size(text: str) -> tuple:
    w, h = text.lower().split("x")
    return int(w), int(h)


# ---------------------------------------------------------------------------

def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", nargs="+", default=["512x512"])
    parser.add_argument("--frames", type=int, default=3, help="timed turning frames per mode")
    parser.add_argument("--samples", nargs="+", default=["bluntfin", "lox616", "standin4m"], choices=SAMPLE_NAMES)
    parser.add_argument("--modes", nargs="+", default=["1d", "analytic", "approx4", "approx10"], choices=list(MODES))
    parser.add_argument("--methods", nargs="+", default=["pt", "rays", "auto"], choices=["pt", "rays", "auto"])
    parser.add_argument("--no-vtk", action="store_true")
    parser.add_argument("--no-error", action="store_true", help="skip the CPU references")
    parser.add_argument("--out", default=str(OUT))
    parser.add_argument("--md", help="also write this markdown page, with the plots beside it")
    parser.add_argument("--vtk-worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.vtk_worker:
        return vtk_worker(args)

    from bivar.core.render import image_error
    from bivar.gl import GLRenderer, GLStats

    loads = [os.getloadavg()[0]]
    print(f"load average before: {loads[0]:.2f}", flush=True)
    rows = []
    for name in args.samples:
        clock = time.perf_counter()
        mesh, tf, camera = load_sample(name)
        load_s = time.perf_counter() - clock
        renderer = GLRenderer(mesh)
        print(f"{name}: {mesh.n_tets:,} tets, load {load_s:.2f} s, per-mesh preparation "
              f"{renderer.setup_seconds:.2f} s ({renderer.setup_seconds / mesh.n_tets * 1e6:.2f} s per million cells)",
              flush=True)
        for size_text in args.sizes:
            size = parse_size(size_text)
            cameras = turning(camera, size, args.frames)
            exact = not args.no_error and size == (512, 512)
            key = f"{name}_{size[0]}x{size[1]}"
            cache, ref_name = reference_cache(name, size, out)
            cache.mkdir(parents=True, exist_ok=True)
            refs = {m: reference(cache, ref_name, mesh, tf, cameras[0], m) for m in ("analytic", "1d")} if exact \
                else {}
            for label in args.modes:
                mode, n_parts = MODES[label]
                for method in args.methods:
                    if method == "auto":     # one frame: what auto picks there, and its time (compiled already)
                        pick = GLStats()
                        renderer.render(tf, cameras[1], mode=mode, n_parts=n_parts, method="auto", stats=pick)
                        same = next((r for r in rows if (r["sample"], r["size"], r["mode"], r["method"])
                                     == (name, size_text, label, pick.method)), None)
                        rows.append({"sample": name, "n_tets": mesh.n_tets, "size": size_text, "mode": label,
                                     "method": "auto", "ran": pick.method, "ms": 1e3 * pick.frame,
                                     "rmse": same["rmse"] if same else None,
                                     "max_abs": same["max_abs"] if same else None,
                                     "cells": f"{pick.cells_drawn:,}/{mesh.n_tets:,}",
                                     "split_ms": {k: 1e3 * pick.seconds.get(k, 0.0) for k in SPLIT},
                                     "setup_s": renderer.setup_seconds, "reason": pick.method_reason})
                        print(f"  {size_text} {label:9s} auto ({pick.method:4s}) {1e3 * pick.frame:8.0f} ms  "
                              f"{pick.method_reason}", flush=True)
                        continue
                    first = renderer.render(tf, cameras[0], mode=mode, n_parts=n_parts, method=method)
                    frames = []
                    for c in cameras[1:]:
                        stats = GLStats()
                        renderer.render(tf, c, mode=mode, n_parts=n_parts, stats=stats, method=method)
                        frames.append(stats)
                    err = image_error(first, refs["1d" if mode == "1d" else "analytic"]) if refs else None
                    median = statistics.median(f.frame for f in frames)
                    split = {k: 1e3 * statistics.median(f.seconds.get(k, 0.0) for f in frames) for k in SPLIT}
                    ran = sorted({f.method for f in frames})
                    rows.append({"sample": name, "n_tets": mesh.n_tets, "size": size_text, "mode": label,
                                 "method": method, "ran": "/".join(ran), "ms": 1e3 * median,
                                 "rmse": err["rmse"] if err else None, "max_abs": err["max_abs"] if err else None,
                                 "cells": f"{frames[-1].cells_drawn:,}/{mesh.n_tets:,}", "split_ms": split,
                                 "setup_s": renderer.setup_seconds})
                    print(f"  {size_text} {label:9s} {method:4s} ({rows[-1]['ran']:4s}) {1e3 * median:8.0f} ms  "
                          + (f"RMSE {err['rmse']:.1e} max {err['max_abs']:.1e}" if err else ""), flush=True)
            if not args.no_vtk:
                # VTK in its own process: its EGL window initializes (and may
                # terminate) the process's EGL display, which kills other contexts.
                import subprocess

                subprocess.run([sys.executable, __file__, "--vtk-worker", name, "--sizes", size_text,
                                "--frames", str(args.frames), "--out", str(out)], check=True)
                vtk = json.loads((out / f"vtk_{key}.json").read_text())
                err = image_error(np.load(out / f"vtk_{key}.npy"), refs["1d"]) if refs else None
                rows.append({"sample": name, "n_tets": mesh.n_tets, "size": size_text, "mode": "VTK PT 1d",
                             "method": "-", "ran": "-", "ms": 1e3 * statistics.median(vtk["frames"]),
                             "vtk_first_ms": 1e3 * vtk["first"],
                             "rmse": err["rmse"] if err else None, "max_abs": err["max_abs"] if err else None,
                             "cells": f"{mesh.n_tets:,}/{mesh.n_tets:,}", "split_ms": {}, "setup_s": None})
                print(f"  {size_text} {'VTK PT 1d':9s} {rows[-1]['ms']:8.0f} ms (first frame "
                      f"{1e3 * vtk['first']:.0f} ms)", flush=True)
        renderer.release()
        del mesh, renderer
    loads.append(os.getloadavg()[0])
    print(f"load average after: {loads[1]:.2f}", flush=True)
    (out / "results.json").write_text(json.dumps({"load_average": loads, "frames": args.frames, "rows": rows},
                                                 indent=1))
    table, front, targets = table_lines(rows), front_lines(rows), target_lines(rows)
    print("\n" + "\n".join(table) + "\n\n" + "\n".join(targets) + "\n\n" + "\n".join(front))
    plot(rows, out / "speed_vs_error.png")
    plot_cells(rows, out / "frame_time_vs_cells.png")
    if args.md:
        page = Path(args.md)
        plot(rows, page.with_suffix(".png"))
        cells_png = page.with_name("frame_time_vs_cells.png")
        plot_cells(rows, cells_png)
        page.write_text(markdown(rows, table, front, targets, page.with_suffix(".png").name, cells_png.name,
                                 args.frames, loads), encoding="utf-8")
        print(f"wrote {page}")
    return 0


def _label(r) -> str:
    if r["method"] == "-":
        return r["mode"]
    return f"{r['mode']} {r['method']}" + (f" ({r['ran']})" if r["method"] == "auto" else "")


def markdown(rows, table, front, targets, picture: str, cells_picture: str, frames: int, loads) -> str:
    samples = sorted({(r["sample"], r["n_tets"]) for r in rows}, key=lambda x: x[1])
    described = {"bluntfin": "the Blunt Fin (`samples/bluntfin`)", "lox": "the LOx Post piece (`samples/lox_post`)",
                 "lox616": "the whole LOx Post grid (616,050 tets; benchmarks/bench_oneshot.py says where its "
                           "files come from), a starter transfer function and a fitted camera",
                 "standin4m": "a stand-in sized like the paper's Delta Wing (benchmarks/standins.py: a sheared, "
                              "bent, Freudenthal-split grid with an analytic field, not real data) with "
                              "Table 1's transfer function and camera",
                 "synthetic1m": "a sheared Freudenthal-split 56^3 grid with a smooth analytic field (not real data)"}
    return "\n".join([
        "# Speed against error", "",
        "Written by `benchmarks/bench_gl.py --md` (the numbers of one run; rerun it to replace them). Each mode "
        f"renders {frames} timed frame(s) with each method while the camera turns 1 degree per frame about its target "
        "(a new visibility order every frame, as VTK re-sorts every frame), after an untimed first frame; the "
        "frame time is the median, split into cull, sort, pack + upload, draw (rays: entry faces + walk) and "
        "readback. Methods: `pt` "
        "(projected tetrahedra, the paper's pass), `rays` (ray casting through the cell adjacency), `auto` "
        "(the planner's cost model, one frame at the first turned view; what it ran in brackets, its error "
        "that method's). Errors are RMSE / max abs over premultiplied "
        "RGBA of each method's first frame against the exact CPU reference (`analytic` for the 2D modes, "
        "`1d` for `1d` and VTK), at 512x512. `/ VTK` is the ratio to VTK's "
        "`vtkProjectedTetrahedraMapper` on the same mesh and cameras with the equivalent 1D transfer "
        "function (its colour model and 8-bit opacity explain its error). Samples: "
        + "; ".join(f"`{name}` ({n:,} tets), {described.get(name, name)}" for name, n in samples) + ". "
        "Mesa llvmpipe on a shared 2-core machine, load average (1 minute) "
        f"{loads[0]:.1f} before the run and {loads[-1]:.1f} after: where other work ran beside it the "
        "milliseconds are inflated, the ratios less so; the Table 1 sizes are in [table1.md](table1.md).", "",
        *table, "",
        "The issue's targets (ratios to VTK PT's 1D frame, 512x512, turning camera): the fastest method of "
        "each mode here.", "",
        *targets, "",
        f"![ms per frame against cells]({cells_picture})", "",
        "For each error budget (max abs against the exact picture), the fastest mode and method that draws "
        "the 2D transfer function's picture within it (`1d` and VTK draw another picture and are not "
        "candidates):", "",
        *front, "", f"![speed against error]({picture})", ""])


BUDGETS = (1e-1, 3e-2, 1e-2, 1e-3, 3e-4, 1e-4)


def front_lines(rows) -> list:
    """For each max-abs error budget, the fastest 2D mode and method that meets it.

    `1d` and VTK draw the 1D transfer function, another picture: they are
    not candidates for the 2D one.
    """
    lines = ["| sample | size | " + " | ".join(f"max abs <= {b:g}" for b in BUDGETS) + " |",
             "| --- | --- | " + " | ".join("---" for _ in BUDGETS) + " |"]
    for sample, size in sorted({(r["sample"], r["size"]) for r in rows if r["rmse"] is not None}):
        ours = [r for r in rows if (r["sample"], r["size"]) == (sample, size) and r["rmse"] is not None
                and r["mode"] != "1d" and r["method"] != "-"]
        cells = []
        for budget in BUDGETS:
            meets = sorted((r for r in ours if r["max_abs"] <= budget), key=lambda r: r["ms"])
            cells.append(f"{_label(meets[0])} ({meets[0]['ms']:.0f} ms)" if meets else "none")
        lines.append(f"| {sample} | {size} | " + " | ".join(cells) + " |")
    return lines


def _vtk_ms(rows) -> dict:
    return {(r["sample"], r["size"]): r["ms"] for r in rows if r["mode"] == "VTK PT 1d"}


def target_lines(rows) -> list:
    """Per sample: the fastest method's time in analytic and in 1d over VTK's, against the goal of 0.5."""
    vtk = _vtk_ms(rows)
    lines = ["| sample | tets | size | analytic / VTK | 1d / VTK | goal |", "| --- | --- | --- | --- | --- | --- |"]
    for (sample, size), ms in vtk.items():
        cells = []
        for mode in ("analytic", "1d"):
            mine = [r for r in rows if (r["sample"], r["size"], r["mode"]) == (sample, size, mode)]
            if not mine:
                cells.append("-")
                continue
            best = min(mine, key=lambda r: r["ms"])
            auto = next((r for r in mine if r["method"] == "auto"), None)
            cells.append(f"{best['ms'] / ms:.2f} ({best['method']})"
                         + (f", auto {auto['ms'] / ms:.2f}" if auto is not None and auto is not best else ""))
        n = next(r["n_tets"] for r in rows if r["sample"] == sample)
        lines.append(f"| {sample} | {n:,} | {size} | {cells[0]} | {cells[1]} | <= 0.5, <= 0.5 |")
    return lines


def table_lines(rows) -> list:
    lines = ["| sample | size | mode | method | ms/frame | / VTK | RMSE | max abs | cells drawn | "
             "cull / sort / pack+upload / draw / readback ms |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    vtk = _vtk_ms(rows)
    for r in rows:
        s = r["split_ms"]
        draw = s.get("draw", 0.0) + s.get("entry", 0.0) + s.get("walk", 0.0)
        split = (f"{s['cull']:.0f} / {s['sort']:.0f} / {s['pack'] + s['upload']:.0f} / {draw:.0f} / "
                 f"{s['readback']:.0f}") if s else f"first frame {r.get('vtk_first_ms', 0):.0f}"
        ratio = r["ms"] / vtk[(r["sample"], r["size"])] if (r["sample"], r["size"]) in vtk else None
        err = f"{r['rmse']:.1e} | {r['max_abs']:.1e}" if r["rmse"] is not None else "- | -"
        method = "-" if r["method"] == "-" else (r["method"] + (f" ({r['ran']})" if r["method"] == "auto" else ""))
        lines.append(f"| {r['sample']} | {r['size']} | {r['mode']} | {method} | {r['ms']:.0f} | "
                     f"{'' if ratio is None else f'{ratio:.2f}'} | {err} | {r['cells']} | {split} |")
    return lines


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r["rmse"] is not None and r["method"] != "auto"]
    samples = sorted({r["sample"] for r in rows})
    if not samples:
        return
    fig, axes = plt.subplots(1, len(samples), figsize=(5.5 * len(samples), 4.5), squeeze=False)
    for ax, sample in zip(axes[0], samples):
        for r in (r for r in rows if r["sample"] == sample):
            marker = "s" if r["method"] == "-" else ("o" if r["method"] == "rays" else "D")
            ax.loglog(r["ms"], max(r["rmse"], 1e-9), marker, ms=7)
            ax.annotate(_label(r), (r["ms"], max(r["rmse"], 1e-9)), textcoords="offset points", xytext=(5, 4),
                        fontsize=7)
        ax.set_xlabel("ms per turning frame (median, llvmpipe)")
        ax.set_ylabel("RMSE vs exact CPU reference (RGBA)")
        ax.set_title(f"{sample} 512x512: speed against error")
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    print(f"wrote {path}")


def plot_cells(rows, path):
    """ms/frame against the cell count: bivar PT and rays in analytic and 1d, VTK PT (1d)."""
    from bivar.plots import frame_time_figure

    series = {}
    for mode in ("analytic", "1d"):
        for method, name in (("pt", "projected tetrahedra"), ("rays", "rays")):
            series[f"bivar {name}, {mode}"] = [(r["n_tets"], r["ms"]) for r in rows
                                               if (r["mode"], r["method"]) == (mode, method)]
    series["VTK projected tetrahedra, 1d"] = [(r["n_tets"], r["ms"]) for r in rows if r["mode"] == "VTK PT 1d"]
    sizes = sorted({r["size"] for r in rows})
    frame_time_figure(series, path, title=f"ms per frame against cells, {', '.join(sizes)}, llvmpipe on 2 cores",
                      note="camera turning 1 degree a frame; median of the timed frames; one run")
    print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
