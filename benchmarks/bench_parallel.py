"""Parallel rendering on Dask (issue 20): frames/s against workers for a turntable, and brick-parallel
time and memory against bricks, each with its exactness check beside it.

Usage::

    python benchmarks/bench_parallel.py [--grid N] [--frames F] [--size W] [--bricks 1,2,4]
                                        [--brick-grid N] [--brick-size W] [--skip-frames] [--skip-bricks]

Frames: a turntable of F frames of the stand-in grid of N^3 hexahedra (6 N^3 tets; ``--grid 47``
is the ~616k-tet mesh of issue 20) at W x W on the GL backend (llvmpipe here), three ways:

- one process, llvmpipe on every core (the plain ``bivar render --frames`` loop);
- one Dask worker process with ``LP_NUM_THREADS=1`` (one rasterizer thread);
- two such workers.

Frames/s counts from the first submission to the last frame written, so it includes each
worker's one-off mesh transfer, GL context and upload. "cores" is the CPU time all the processes
spent over the wall time. Every frame of the Dask runs is compared with the one-process frame bit
for bit.

Bricks: one frame of the grid of ``--brick-grid`` (CPU reference, exact) rendered whole and as
k = 1, 2, 4, ... k-d bricks on a LocalCluster of min(k, 2) workers, with the wall time, the peak
memory one brick's render allocates (tracemalloc, with its sub-mesh) against the whole render's,
the bytes direct send moves, and the max abs difference from the one-process image (bound
`BRICK_TOLERANCE`).

The machine has 2 cores shared with other work: numbers move between runs by 10-20%; compare ratios
within one run.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))


def grid_standin(n: int):
    from bivar.core.mesh import build_mesh
    from bivar.core.tetrahedralize import freudenthal_structured
    from standins import standin_field, standin_points

    points = standin_points((n, n, n))
    tets = freudenthal_structured((n + 1, n + 1, n + 1), points)
    return build_mesh(points, tets, standin_field(points), scalar_name="stand-in (analytic)")


def cpu_seconds_here() -> float:
    times = os.times()
    return times.user + times.system + times.children_user + times.children_system


def worker_cpu_seconds(client) -> float:
    import psutil

    def spent():
        cpu = psutil.Process().cpu_times()
        return cpu.user + cpu.system
    return sum(client.run(spent).values())


def frames_table(args, mesh, tf, cameras) -> None:
    from bivar.api import Renderer
    from bivar.io.images import save_image
    from bivar.parallel import close_client, open_client
    from bivar.parallel.frames import FrameJob, FrameSettings, render_frames

    rows = []
    with tempfile.TemporaryDirectory(prefix="bivar-parallel-") as folder:
        folder = Path(folder)
        clock, cpu = time.perf_counter(), cpu_seconds_here()
        with Renderer(mesh, backend="gl") as renderer:
            for k, camera in enumerate(cameras):
                save_image(folder / f"one_{k + 1}.npy", renderer.render(tf, camera, warn_bands=False).pixels)
        wall = time.perf_counter() - clock
        rows.append(("1 process, all cores", wall, (cpu_seconds_here() - cpu) / wall, "reference"))
        for workers in (1, 2):
            client = open_client(workers=workers, env={"LP_NUM_THREADS": "1"})
            try:
                jobs = [FrameJob(k + 1, str(folder / f"w{workers}_{k + 1}.npy"), camera, "standin")
                        for k, camera in enumerate(cameras)]
                cpu = worker_cpu_seconds(client) + cpu_seconds_here()
                summary = render_frames(client, jobs, FrameSettings(tf, backend="gl"), meshes={"standin": mesh},
                                        timeout=3600)
                used = (worker_cpu_seconds(client) + cpu_seconds_here() - cpu) / summary.seconds
            finally:
                close_client(client)
            same = all(np.load(folder / f"w{workers}_{k}.npy").tobytes() == np.load(folder / f"one_{k}.npy").tobytes()
                       for k in range(1, len(cameras) + 1))
            failed = f", {len(summary.failed)} failed" if summary.failed else ""
            rows.append((f"{workers} worker{'s' if workers > 1 else ''}, LP_NUM_THREADS=1", summary.seconds, used,
                         ("bit-identical" if same else "DIFFERENT") + failed))
    print(f"\nTurntable: {len(cameras)} frames, {mesh.n_tets:,} tets, {args.size}x{args.size}, GL backend (PT), "
          f"{os.cpu_count()} cores here")
    print(f"{'configuration':<32} {'seconds':>8} {'frames/s':>9} {'cores':>6}  frames against one process")
    for name, seconds, cores, check in rows:
        print(f"{name:<32} {seconds:8.2f} {len(cameras) / seconds:9.2f} {cores:6.2f}  {check}")
    one_worker, two_workers, single = (len(cameras) / rows[k][1] for k in (1, 2, 0))
    print(f"2 workers / 1 worker: {two_workers / one_worker:.2f}x (target >= 1.7); "
          f"2 workers / 1 process: {two_workers / single:.2f}x (target >= 0.95)")


def bricks_table(args) -> None:
    from dataclasses import replace

    from bivar.core.bricks import BRICK_TOLERANCE, kd_partition
    from bivar.parallel import close_client, open_client
    from bivar.parallel.bricks import render_brick_task, render_bricks
    from standins import standin_camera, standin_tf

    mesh = grid_standin(args.brick_grid)
    tf = standin_tf()
    camera = replace(standin_camera(args.brick_size, args.brick_size))
    clock = time.perf_counter()
    whole, record = render_brick_task(mesh, kd_partition(mesh, 1).bricks[0], tf, camera, "analytic", 10)
    one_seconds, one_peak = time.perf_counter() - clock, record["peak_bytes"]
    print(f"\nBricks: one frame, {mesh.n_tets:,} tets, {args.brick_size}x{args.brick_size}, CPU reference; "
          f"one process {one_seconds:.2f} s, peak {one_peak / 2**20:.1f} MiB (tracemalloc, with the mesh)")
    print(f"{'bricks':>6} {'workers':>7} {'seconds':>8} {'peak/brick MiB':>15} {'vs one':>7} {'cells/brick':>12} "
          f"{'moved KiB':>10} {'max abs':>9}  (bound {BRICK_TOLERANCE:g})")
    for k in args.bricks:
        workers = min(k, 2)
        client = open_client(workers=workers)
        try:
            image, report = render_bricks(client, mesh, tf, camera, bricks=k, timeout=3600)
        finally:
            close_client(client)
        error = float(np.abs(image.astype(np.float64) - whole).max())
        cells = max(b["cells"] for b in report.bricks)
        print(f"{k:6d} {workers:7d} {report.seconds:8.2f} {report.peak_bytes / 2**20:15.1f} "
              f"{report.peak_bytes / one_peak:7.2f} {cells:12,} {report.bytes_moved / 1024:10.0f} {error:9.1e}"
              f"  {'ok' if error <= BRICK_TOLERANCE else 'OVER THE BOUND'}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=24, help="hexahedra per axis of the turntable's mesh (47: ~616k tets)")
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--brick-grid", type=int, default=16)
    ap.add_argument("--brick-size", type=int, default=96)
    ap.add_argument("--bricks", default="1,2,4", help="brick counts, comma-separated")
    ap.add_argument("--skip-frames", action="store_true")
    ap.add_argument("--skip-bricks", action="store_true")
    args = ap.parse_args(argv)
    args.bricks = [int(k) for k in args.bricks.split(",")]

    from bivar.core.camera import orbit_camera
    from standins import standin_camera, standin_tf

    if not args.skip_frames:
        mesh = grid_standin(args.grid)
        base = standin_camera(args.size, args.size)
        cameras = [orbit_camera(base, k * 360.0 / args.frames) for k in range(args.frames)]
        frames_table(args, mesh, standin_tf(), cameras)
    if not args.skip_bricks:
        bricks_table(args)


if __name__ == "__main__":     # worker processes import this file: start nothing then
    main()
