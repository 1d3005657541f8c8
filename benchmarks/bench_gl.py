"""Speed against error of the GL pass, with VTK's projected tetrahedra as the peer, camera turning every frame.

    .venv/bin/python benchmarks/bench_gl.py [--sizes 512x512 1280x720] [--frames 3]
                                            [--samples bluntfin lox synthetic1m] [--modes ...]
                                            [--no-vtk] [--no-error] [--out out/bench_gl]

For each sample and image size, every mode renders ``--frames`` frames while
the camera turns 1 degree per frame about its target (so every frame gets a
new visibility order, as VTK re-sorts every frame), after one untimed frame
that compiles the program; the frame time is the median, with its split
(cull, sort, pack + upload, draw, readback). VTK's
``vtkProjectedTetrahedraMapper`` (through pyvista, off screen, in a child
process) renders the same turning frames with the equivalent 1D transfer
function; its first frame (building its structures) is reported apart, as is
our per-mesh preparation. Errors are RMSE / max abs over RGBA against the
exact CPU reference of the first frame (``analytic`` for the 2D modes, ``1d``
for 1d and VTK), cached in ``--out``; they are computed at 512x512 on the
real samples only (``-`` elsewhere: a CPU reference of 1280x720 or of a
million cells takes too long for a benchmark run). ``synthetic1m`` is a
Freudenthal-split 56^3 grid (1,053,696 tets) with a smooth analytic field, a
stand-in for a large mesh, not a real data set. Prints a markdown table,
writes ``results.json`` and ``speed_vs_error.png``; with ``--md PAGE`` also
the page that shows them (``docs/speed_vs_error.md``, the plot beside it):

    .venv/bin/python benchmarks/bench_gl.py --sizes 512x512 --md docs/speed_vs_error.md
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


def load_sample(name):
    from bivar.io.documents import load_camera, load_transfer_function
    from bivar.io.readers import read_mesh

    if name == "synthetic1m":
        return synthetic_sample()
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
    parser.add_argument("--sizes", nargs="+", default=["512x512", "1280x720"])
    parser.add_argument("--frames", type=int, default=3, help="timed turning frames per mode")
    parser.add_argument("--samples", nargs="+", default=["bluntfin", "lox", "synthetic1m"],
                        choices=[*SAMPLES, "synthetic1m"])
    parser.add_argument("--modes", nargs="+", default=["1d", "analytic", "approx4", "approx10"], choices=list(MODES))
    parser.add_argument("--no-vtk", action="store_true")
    parser.add_argument("--no-error", action="store_true", help="skip the CPU references")
    parser.add_argument("--out", default=str(ROOT / "out" / "bench_gl"))
    parser.add_argument("--md", help="also write this markdown page, with the plot beside it")
    parser.add_argument("--vtk-worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.vtk_worker:
        return vtk_worker(args)

    from bivar.core.render import image_error
    from bivar.gl import GLRenderer, GLStats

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
            exact = not args.no_error and name in SAMPLES and size == (512, 512)
            key = f"{name}_{size[0]}x{size[1]}"
            refs = {m: reference(out, key, mesh, tf, cameras[0], m) for m in ("analytic", "1d")} if exact else {}
            for label in args.modes:
                mode, n_parts = MODES[label]
                first = renderer.render(tf, cameras[0], mode=mode, n_parts=n_parts)
                frames = []
                for c in cameras[1:]:
                    stats = GLStats()
                    renderer.render(tf, c, mode=mode, n_parts=n_parts, stats=stats)
                    frames.append(stats)
                err = image_error(first, refs["1d" if mode == "1d" else "analytic"]) if refs else None
                median = statistics.median(f.frame for f in frames)
                split = {k: 1e3 * statistics.median(f.seconds.get(k, 0.0) for f in frames)
                         for k in ("cull", "sort", "pack", "upload", "draw", "readback")}
                rows.append({"sample": name, "size": size_text, "method": label, "ms": 1e3 * median,
                             "rmse": err["rmse"] if err else None, "max_abs": err["max_abs"] if err else None,
                             "cells": f"{frames[-1].cells_drawn:,}/{mesh.n_tets:,}", "split_ms": split,
                             "setup_s": renderer.setup_seconds})
                print(f"  {size_text} {label:9s} {1e3 * median:8.0f} ms  "
                      + (f"RMSE {err['rmse']:.1e} max {err['max_abs']:.1e}" if err else ""), flush=True)
            if not args.no_vtk:
                # VTK in its own process: its EGL window initializes (and may
                # terminate) the process's EGL display, which kills other contexts.
                import subprocess

                subprocess.run([sys.executable, __file__, "--vtk-worker", name, "--sizes", size_text,
                                "--frames", str(args.frames), "--out", str(out)], check=True)
                vtk = json.loads((out / f"vtk_{key}.json").read_text())
                err = image_error(np.load(out / f"vtk_{key}.npy"), refs["1d"]) if refs else None
                rows.append({"sample": name, "size": size_text, "method": "VTK PT 1d",
                             "ms": 1e3 * statistics.median(vtk["frames"]), "vtk_first_ms": 1e3 * vtk["first"],
                             "rmse": err["rmse"] if err else None, "max_abs": err["max_abs"] if err else None,
                             "cells": f"{mesh.n_tets:,}/{mesh.n_tets:,}", "split_ms": {}, "setup_s": None})
                print(f"  {size_text} {'VTK PT 1d':9s} {rows[-1]['ms']:8.0f} ms (first frame "
                      f"{1e3 * vtk['first']:.0f} ms)", flush=True)
        renderer.release()
    (out / "results.json").write_text(json.dumps(rows, indent=1))
    table, front = table_lines(rows), front_lines(rows)
    print("\n" + "\n".join(table) + "\n\n" + "\n".join(front))
    plot(rows, out / "speed_vs_error.png")
    if args.md:
        page = Path(args.md)
        plot(rows, page.with_suffix(".png"))
        page.write_text(markdown(rows, table, front, page.with_suffix(".png").name, args.frames), encoding="utf-8")
        print(f"wrote {page}")
    return 0


def markdown(rows, table, front, picture: str, frames: int) -> str:
    loads = os.getloadavg()
    return "\n".join([
        "# Speed against error", "",
        "Written by `benchmarks/bench_gl.py --md` (the numbers of one run; rerun it to replace them). Each mode "
        f"renders {frames} frames while the camera turns 1 degree per frame about its target (a new visibility "
        "order every frame, as VTK re-sorts every frame), after an untimed first frame; the frame time is the "
        "median, split into cull, sort, pack + upload, draw and readback. Errors are RMSE / max abs over "
        "premultiplied RGBA against the exact CPU reference of the first frame (`analytic` for the 2D modes, "
        "`1d` for `1d` and VTK), at 512x512 on the real samples (`-` elsewhere). `/ VTK` is the ratio to "
        "VTK's `vtkProjectedTetrahedraMapper` on the same mesh and cameras with the equivalent 1D transfer "
        "function (its colour model and 8-bit opacity explain its error). "
        + ("`synthetic1m` is a stand-in for a large mesh (a sheared, Freudenthal-split 56^3 grid, 1,053,696 "
           "tets, smooth analytic field), not a real data set. " if any(r["sample"] == "synthetic1m" for r in rows)
           else "")
        + "Mesa llvmpipe on a shared 2-core machine (load average, 1 minute, at the end of the run "
        f"{loads[0]:.1f}): where other work ran beside it the milliseconds are inflated, the ratios between "
        "modes less so; the Table 1 sizes are in [table1.md](table1.md).", "",
        *table, "",
        "For each error budget (max abs against the exact picture), the fastest mode that draws the 2D "
        "transfer function's picture within it (`1d` and VTK draw another picture and are not candidates):", "",
        *front, "", f"![speed against error]({picture})", ""])


BUDGETS = (1e-1, 3e-2, 1e-2, 1e-3, 3e-4, 1e-4)


def front_lines(rows) -> list:
    """For each max-abs error budget, the fastest 2D mode that meets it.

    `1d` and VTK draw the 1D transfer function, another picture: they are
    not candidates for the 2D one.
    """
    lines = ["| sample | size | " + " | ".join(f"max abs <= {b:g}" for b in BUDGETS) + " |",
             "| --- | --- | " + " | ".join("---" for _ in BUDGETS) + " |"]
    for sample, size in sorted({(r["sample"], r["size"]) for r in rows if r["rmse"] is not None}):
        ours = [r for r in rows if (r["sample"], r["size"]) == (sample, size) and r["rmse"] is not None
                and r["method"] != "1d" and not r["method"].startswith("VTK")]
        cells = []
        for budget in BUDGETS:
            meets = sorted((r for r in ours if r["max_abs"] <= budget), key=lambda r: r["ms"])
            cells.append(f"{meets[0]['method']} ({meets[0]['ms']:.0f} ms)" if meets else "none")
        lines.append(f"| {sample} | {size} | " + " | ".join(cells) + " |")
    return lines


def table_lines(rows) -> list:
    lines = ["| sample | size | mode | ms/frame | / VTK | RMSE | max abs | cells drawn | "
             "cull / sort / pack+upload / draw / readback ms |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    vtk = {(r["sample"], r["size"]): r["ms"] for r in rows if r["method"] == "VTK PT 1d"}
    for r in rows:
        s = r["split_ms"]
        split = (f"{s['cull']:.0f} / {s['sort']:.0f} / {s['pack'] + s['upload']:.0f} / {s['draw']:.0f} / "
                 f"{s['readback']:.0f}") if s else f"first frame {r.get('vtk_first_ms', 0):.0f}"
        ratio = r["ms"] / vtk[(r["sample"], r["size"])] if (r["sample"], r["size"]) in vtk else None
        err = f"{r['rmse']:.1e} | {r['max_abs']:.1e}" if r["rmse"] is not None else "- | -"
        lines.append(f"| {r['sample']} | {r['size']} | {r['method']} | {r['ms']:.0f} | "
                     f"{'' if ratio is None else f'{ratio:.2f}'} | {err} | {r['cells']} | {split} |")
    return lines


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r["rmse"] is not None]
    samples = sorted({r["sample"] for r in rows})
    if not samples:
        return
    fig, axes = plt.subplots(1, len(samples), figsize=(6 * len(samples), 4.5), squeeze=False)
    for ax, sample in zip(axes[0], samples):
        for r in (r for r in rows if r["sample"] == sample):
            marker = "s" if r["method"].startswith("VTK") else ("o" if r["method"].startswith("approx") else "D")
            ax.loglog(r["ms"], max(r["rmse"], 1e-9), marker, ms=8)
            ax.annotate(r["method"], (r["ms"], max(r["rmse"], 1e-9)), textcoords="offset points", xytext=(5, 4),
                        fontsize=8)
        ax.set_xlabel("ms per turning frame (median, llvmpipe)")
        ax.set_ylabel("RMSE vs exact CPU reference (RGBA)")
        ax.set_title(f"{sample} 512x512: speed against error")
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
