"""What any exact frame of the ray path costs at least: the walk with the cheapest integration, beside VTK.

    .venv/bin/python benchmarks/bench_walk_floor.py [--samples bluntfin lox616] [--size 512x512] [--frames 3]

The ray path's frame is the entry layers, then one step per cell each ray
crosses, each step integrating the cell's segment. Its floor is what is left
with the cheapest integration there is: mode ``1d`` with a two-knot table of
one faint constant colour (one interval, no breakpoints) and no shading, so
no ray terminates early and every cell is drawn. Per sample, at the size and
with the camera turning 1 degree per frame (as bench_gl.py), after an untimed
frame: that floor (entry layers and walk apart), the sample's own transfer
function in ``1d`` and ``analytic`` on the ray path, and VTK's projected
tetrahedra (bench_gl.py's peer, in its own process) with the sample's 1D
table. Prints a markdown table: ms per frame (median), / VTK, the cells each
ray visits on average and the walk's nanoseconds per visit, with the load
average before and after.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def floor_tf(mesh, tf):
    """`tf`'s unit distance; a 1D table of one faint grey over the data's range; no shading."""
    from bivar.core.transfer import parse_transfer_function

    s_lo, s_hi = float(mesh.scalar.min()), float(mesh.scalar.max())
    faint = [0.5, 0.5, 0.5, 1e-6]
    return parse_transfer_function({"format": "bivar-tf/1", "unit_distance": tf.unit_distance, "widgets": [],
                                    "transfer1d": {"s": [s_lo, s_hi + max(1e-9, 1e-6 * (s_hi - s_lo))],
                                                   "rgba": [faint, faint]},
                                    "shading": {"ambient": 1.0, "diffuse": 0.0, "specular": 0.0}})


def vtk_frames(name: str, size, frames: int, out: Path) -> dict:
    """VTK PT's frame times on `name` (bench_gl.py's worker, in its own process)."""
    subprocess.run([sys.executable, str(HERE / "bench_gl.py"), "--vtk-worker", name, "--out", str(out),
                    "--sizes", f"{size[0]}x{size[1]}", "--frames", str(frames)], check=True)
    return json.loads((out / f"vtk_{name}_{size[0]}x{size[1]}.json").read_text())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", nargs="+", default=["bluntfin", "lox616"])
    parser.add_argument("--size", default="512x512")
    parser.add_argument("--frames", type=int, default=3)
    parser.add_argument("--out", default=str(HERE.parent / "out" / "bench_gl"))
    args = parser.parse_args(argv)

    from bench_gl import load_sample, parse_size, turning
    from bivar.gl import GLRenderer
    from bivar.plan import FrameStats

    size = parse_size(args.size)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    loads = [os.getloadavg()]
    print("| sample | what | ms/frame | / VTK | entry / walk ms | cells per ray | walk ns per visit |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name in args.samples:
        mesh, tf, camera = load_sample(name)
        vtk = statistics.median(vtk_frames(name, size, args.frames, out)["frames"]) * 1e3
        renderer = GLRenderer(mesh)
        cameras = turning(camera, size, args.frames)
        cases = [("floor: 1d, one faint interval, no shading", floor_tf(mesh, tf), "1d"),
                 ("the sample's 1d", tf, "1d"), ("the sample's analytic", tf, "analytic")]
        for label, t, mode in cases:
            renderer.render(t, cameras[0], method="rays", mode=mode)
            runs = []
            for view in cameras[1:]:
                stats = FrameStats()
                renderer.render(t, view, method="rays", mode=mode, stats=stats)
                runs.append(stats)
            ms = statistics.median(1e3 * s.frame for s in runs)
            entry = statistics.median(1e3 * s.seconds.get("entry", 0.0) for s in runs)
            walk = statistics.median(1e3 * s.seconds.get("walk", 0.0) for s in runs)
            visits = statistics.median(s.cells_visited for s in runs)
            print(f"| {name} ({mesh.n_tets:,} tets) | {label} | {ms:.0f} | {ms / vtk:.2f} | {entry:.0f} / {walk:.0f} | "
                  f"{visits / (size[0] * size[1]):.1f} | {1e6 * walk / max(visits, 1):.0f} |", flush=True)
        print(f"| | VTK PT 1d | {vtk:.0f} | 1.00 | | | |", flush=True)
        renderer.release()
    loads.append(os.getloadavg())
    print("load average before / after: " + " / ".join(" ".join(f"{v:.1f}" for v in load) for load in loads)
          + f" ({os.cpu_count()} CPUs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
