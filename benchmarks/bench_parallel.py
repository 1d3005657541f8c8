"""Parallel rendering on Dask (issue 20): frames/s against workers for a turntable, and brick-parallel
time and memory against bricks, each with its exactness check beside it.

Usage::

    python benchmarks/bench_parallel.py [--grid N] [--frames F] [--size W] [--bricks 1,2,4]
                                        [--brick-grid N] [--brick-size W] [--brick-backend gl|cpu]
                                        [--skip-frames] [--skip-bricks]

Frames: a turntable of F frames of the stand-in grid of N^3 hexahedra (6 N^3 tets; ``--grid 47``
is the ~616k-tet mesh of issue 20) at W x W on the GL backend (llvmpipe here), three ways:

- one process, llvmpipe on every core (the plain ``bivar render --frames`` loop);
- one Dask worker process with ``LP_NUM_THREADS=1`` (one rasterizer thread);
- two such workers.

Frames/s counts from the first submission to the last frame written, so it includes each
worker's one-off mesh transfer, GL context and upload. "cores" is the CPU time all the processes
spent over the wall time. Every frame of the Dask runs is compared with the one-process frame bit
for bit.

Bricks: one frame of the grid of ``--brick-grid`` rendered whole in this process (the reference
image, and its resident peak over the mesh already read), then as k = 1, 2, 4, ... k-d bricks on a
LocalCluster of k workers (one brick each, ``LP_NUM_THREADS=1``), on the GL ray path (default) or the
CPU reference (``--brick-backend cpu``). Per k: the wall time (sending the sub-meshes included), the
slowest brick's time, the slowest brick's frame alone (without building its tables), the largest resident peak of a worker during its brick (VmHWM, GL buffers
included) and that peak over the idle worker's memory ("working": the sub-mesh, the planner's and
ray caster's tables, the frame), the cells of the largest brick, what the client sent (points and
cells of the sub-meshes with their fields), the bytes direct send moves, and the max abs difference from the
one-process image (bound `BRICK_TOLERANCE`). The load average is printed on every row. Before the
rows, what a process holds whatever its cells: the peaks of a fresh process and of a fresh worker
rendering the same frame of the 48-tet grid, and the fresh process's peak per cell beyond that.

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
        rows.append(("1 process, all cores", wall, (cpu_seconds_here() - cpu) / wall, "reference", load()))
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
                         ("bit-identical" if same else "DIFFERENT") + failed, load()))
    print(f"\nTurntable: {len(cameras)} frames, {mesh.n_tets:,} tets, {args.size}x{args.size}, GL backend (PT), "
          f"{os.cpu_count()} cores here")
    print(f"{'configuration':<32} {'seconds':>8} {'frames/s':>9} {'cores':>6}  {'frames against one process':<27}"
          "load after")
    for name, seconds, cores, check, after in rows:
        print(f"{name:<32} {seconds:8.2f} {len(cameras) / seconds:9.2f} {cores:6.2f}  {check:<27}{after}")
    one_worker, two_workers, single = (len(cameras) / rows[k][1] for k in (1, 2, 0))
    print(f"2 workers / 1 worker: {two_workers / one_worker:.2f}x (target >= 1.7); "
          f"2 workers / 1 process: {two_workers / single:.2f}x (target >= 0.95)")


def one_process_peak(args, grid: int | None = None) -> int:
    """The resident peak (VmHWM) of a fresh process that makes the mesh (the grid of ``--brick-grid``, or
    ``grid``) and renders the frame whole: what one machine needs for it, against which each brick
    worker's peak is compared."""
    import subprocess

    code = (f"import sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r})\n"
            "from bench_parallel import grid_standin\n"
            "from bivar.parallel.bricks import peak_rss, render_brick\n"
            "from bivar.core.bricks import kd_partition\n"
            "from standins import standin_camera, standin_tf\n"
            f"mesh = grid_standin({grid or args.brick_grid})\n"
            f"render_brick(mesh, kd_partition(mesh, 1).bricks[0], standin_tf(), "
            f"standin_camera({args.brick_size}, {args.brick_size}), 'analytic', 10, {args.brick_backend!r})\n"
            "print(peak_rss())\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(out.stdout.split()[-1])


def worker_fixed_peak(args, tf, camera) -> tuple:
    """``(idle, peak)`` resident bytes of a fresh worker (``LP_NUM_THREADS=1``) before and while it renders
    the 48-tet grid as one brick, at the same size and transfer function: what a worker holds whatever
    its brick (Python, numpy and Dask; the GL context; the compiled ray programs and the frame's targets)."""
    from bivar.parallel import close_client, open_client
    from bivar.parallel.bricks import render_bricks, resident_bytes

    client = open_client(workers=1, env={"LP_NUM_THREADS": "1"})
    try:
        idle = max(client.run(resident_bytes).values())
        _, report = render_bricks(client, grid_standin(2), tf, camera, bricks=1, backend=args.brick_backend,
                                  timeout=600)
    finally:
        close_client(client)
    return idle, report.peak_rss


def load() -> str:
    """The load average now (`uptime`'s three numbers): every timing is printed with it."""
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def bricks_table(args) -> None:
    from bivar.core.bricks import BRICK_TOLERANCE, brick_mesh, kd_partition
    from bivar.parallel import close_client, open_client
    from bivar.parallel.bricks import _reset_peak_rss, mesh_bytes, peak_rss, render_bricks, resident_bytes
    from standins import standin_camera, standin_tf

    mesh = grid_standin(args.brick_grid)
    tf, camera = standin_tf(), standin_camera(args.brick_size, args.brick_size)
    # The one-process image and its memory: this process, the whole mesh, the same renderer.
    before = resident_bytes()
    _reset_peak_rss()
    clock = time.perf_counter()
    if args.brick_backend == "gl":
        from bivar.gl import GLRenderer
        renderer = GLRenderer(mesh)
        whole = renderer.render(tf, camera, method="rays")
        renderer.release()
        del renderer
    else:
        from bivar.core.render import render_cpu
        whole = render_cpu(mesh, tf, camera)
    one_seconds, one_peak = time.perf_counter() - clock, peak_rss() - before
    alone = one_process_peak(args)
    print(f"\nBricks: one frame, {mesh.n_tets:,} tets, {args.brick_size}x{args.brick_size}, "
          f"{'GL ray path' if args.brick_backend == 'gl' else 'CPU reference'}; one process {one_seconds:.1f} s, "
          f"its resident peak {one_peak / 2**20:.0f} MiB over the mesh already made; a fresh process that makes "
          f"the mesh and renders it peaks at {alone / 2**20:.0f} MiB (load {load()})")
    # What every process pays whatever its cells: the same frame of a 48-tet grid.
    fixed_alone = one_process_peak(args, grid=2)
    fixed_idle, fixed_worker = worker_fixed_peak(args, tf, camera)
    print(f"Fixed cost, the same frame of the 48-tet grid: a fresh process peaks at {fixed_alone / 2**20:.0f} MiB, "
          f"a worker at {fixed_worker / 2**20:.0f} MiB ({fixed_idle / 2**20:.0f} MiB idle); the rest of the fresh "
          f"process's peak is {(alone - fixed_alone) / mesh.n_tets:,.0f} B a cell")
    print(f"{'bricks':>6} {'workers':>7} {'seconds':>8} {'brick s':>8} {'frame s':>8} {'peak MiB':>9} {'vs alone':>8} "
          f"{'working MiB':>11} {'vs k=1':>7} {'cells/brick':>12} {'sent MiB':>9} {'composite KiB':>13} {'max abs':>9}  load "
          f"(bound {BRICK_TOLERANCE:g})")
    first = None
    for k in args.bricks:
        # One worker per brick, one rasterizer thread each: what k machines would do, k at a time
        # on this machine's cores.
        client = open_client(workers=k, env={"LP_NUM_THREADS": "1"})
        try:
            idle = max(client.run(resident_bytes).values())
            image, report = render_bricks(client, mesh, tf, camera, bricks=k, backend=args.brick_backend,
                                          timeout=3600)
        finally:
            close_client(client)
        sent = sum(mesh_bytes(brick_mesh(mesh, b.cells)) for b in kd_partition(mesh, k).bricks)
        error = float(np.abs(image.astype(np.float64) - whole).max())
        working = report.peak_rss - idle          # the sub-mesh, the tables, the GL buffers, the frame
        first = first or working
        cells = max(b["cells"] for b in report.bricks)
        print(f"{k:6d} {k:7d} {report.seconds:8.1f} {max(b['seconds'] for b in report.bricks):8.1f} "
              f"{max(b['frame_seconds'] for b in report.bricks):8.2f} "
              f"{report.peak_rss / 2**20:9.0f} {report.peak_rss / alone:8.2f} {working / 2**20:11.0f} {working / first:7.2f} {cells:12,} "
              f"{sent / 2**20:9.1f} {report.bytes_moved / 1024:13.0f} {error:9.1e}  {load()}"
              f"  {'ok' if error <= BRICK_TOLERANCE else 'OVER THE BOUND'}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", type=int, default=24, help="hexahedra per axis of the turntable's mesh (47: ~616k tets)")
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--brick-grid", type=int, default=16)
    ap.add_argument("--brick-size", type=int, default=96)
    ap.add_argument("--bricks", default="1,2,4", help="brick counts, comma-separated")
    ap.add_argument("--brick-backend", choices=("gl", "cpu"), default="gl",
                    help="the bricks' renderer: the GL ray path (default) or the CPU reference")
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
