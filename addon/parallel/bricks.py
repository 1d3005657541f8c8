"""Brick-parallel (sort-last) rendering of one frame on Dask, on the CPU reference or the GL ray path.

The client cuts the mesh into k-d bricks (`bivar.core.bricks`) and sends each brick's
sub-mesh to a worker, which renders the segments its box owns: `render_cpu(brick=...)`,
or the GL ray caster's walk with the same midpoint rule (``BRICK_BOX``,
`GLRenderer.render(method="rays", brick=...)`). `bivar.parallel.pieces` builds the
bricks from a partitioned file on the workers instead.

The brick images are composited by direct send: the image is cut into ``k`` bands of
rows, each band composited by one task from that band of every brick image, front to
back in the k-d order from the camera. Every worker so sends ``(k - 1) / k`` of its
image (16 bytes a pixel, float32 RGBA) and receives as much: ``pixels x 16 B x (k - 1)``
moved per frame in all. The result equals the one-process image (of the same backend)
within `bivar.core.bricks.BRICK_TOLERANCE`.

Projected tetrahedra have no brick path: a cell crossing a brick face would have to
be clipped there, which the per-segment shading does not allow (`bivar.core.bricks`).
"""
from __future__ import annotations

import operator
import time
import tracemalloc
from dataclasses import dataclass, replace

import numpy as np

from ..core.bricks import brick_mesh, composite_bricks, kd_partition
from . import require_dask

BACKENDS = ("cpu", "gl")


@dataclass
class BrickReport:
    """What a brick-parallel frame did: per brick its cells, segments (CPU) or cell visits (GL),
    seconds, ``peak_bytes`` (CPU backend: the memory numpy and Python allocated while it rendered,
    tracemalloc, plus its sub-mesh; 0 on the GL path) and ``peak_rss`` (the worker process's resident peak
    during the task, GL buffers included; 0 where the system does not say), and direct
    send's traffic with one brick per worker, pixels x 16 B x (k - 1) (fewer bytes move
    where a worker holds several bricks)."""

    bricks: list
    seconds: float
    bytes_moved: int

    @property
    def peak_bytes(self) -> int:
        return max(b["peak_bytes"] for b in self.bricks)

    @property
    def peak_rss(self) -> int:
        return max(b["peak_rss"] for b in self.bricks)


def _reset_peak_rss() -> bool:
    """Restart the process's resident peak (Linux: ``clear_refs`` 5); False where that is not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as handle:
            handle.write("5")
        return True
    except OSError:
        return False


def _status_bytes(field: str) -> int:
    try:
        with open("/proc/self/status") as handle:
            for line in handle:
                if line.startswith(field + ":"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def peak_rss() -> int:
    """The process's resident peak in bytes since the last reset (VmHWM), 0 where unknown."""
    return _status_bytes("VmHWM")


def resident_bytes() -> int:
    """The process's resident memory now (VmRSS), 0 where unknown."""
    return _status_bytes("VmRSS")


def render_brick(mesh, brick, tf, camera, mode: str, n_parts: int, backend: str):
    """One brick's premultiplied RGBA (float32), the count of its work (segments or cell visits)
    and the seconds of the frame itself (GL: the planner's and ray caster's stages, without
    building the mesh's tables and programs, a one-off cost per worker)."""
    clock = time.perf_counter()
    if backend == "cpu":
        from ..core.render import RenderStats, render_cpu
        stats = RenderStats()
        image = render_cpu(mesh, tf, camera, mode=mode, n_parts=n_parts, stats=stats, brick=brick)
        return image.astype(np.float32), stats.segments, time.perf_counter() - clock
    if backend == "gl":
        from ..gl import GLRenderer
        from ..plan import FrameStats
        renderer = GLRenderer(mesh)
        try:
            stats = FrameStats()
            image = renderer.render(tf, camera, mode=mode, n_parts=n_parts, stats=stats, method="rays", brick=brick)
        finally:
            renderer.release()
        return image, stats.cells_visited, stats.frame
    raise ValueError(f"backend {backend!r}: bricks render on {' or '.join(BACKENDS)}")


def render_brick_task(mesh, brick, tf, camera, mode: str, n_parts: int, backend: str = "cpu"):
    """Render one brick; returns (image, record).

    ``peak_bytes`` is traced on the CPU backend only: on the GL path tracemalloc would miss
    the GL buffers and cost the worker memory of its own (5 MiB at the peak of a 163k-cell
    brick), so ``peak_rss`` alone measures it (``peak_bytes`` 0)."""
    resettable = _reset_peak_rss()
    trace = backend == "cpu"
    if trace:
        tracemalloc.start()
    clock = time.perf_counter()
    try:
        image, work, frame = render_brick(mesh, brick, tf, camera, mode, n_parts, backend)
        peak = tracemalloc.get_traced_memory()[1] + mesh_bytes(mesh) if trace else 0
    finally:
        if trace:
            tracemalloc.stop()
    return image, {"brick": brick.index, "cells": mesh.n_tets, "segments": int(work),
                   "seconds": time.perf_counter() - clock, "frame_seconds": frame, "peak_bytes": int(peak),
                   "peak_rss": peak_rss() if resettable else 0}


def mesh_bytes(mesh) -> int:
    """The bytes of a mesh's arrays (what sending it moves, but for pickling's few bytes)."""
    return sum(np.asarray(getattr(mesh, name)).nbytes for name in ("points", "tets", "scalar", "gradient", "gmag",
                                                                   "degenerate"))


def _band(result, rows: slice) -> np.ndarray:
    return result[0][rows]


def _composite_band(*bands) -> np.ndarray:
    return composite_bricks(list(bands))


def composite_direct_send(client, results: list, order: list, camera, workers: list, timeout=None):
    """``(image, records, bytes moved)`` from the brick futures ``results`` (each (image, record)),
    composited front to back in ``order`` by direct send: band n of the rows on worker n mod W."""
    distributed = require_dask()
    edges = np.linspace(0, camera.height, len(results) + 1).round().astype(int)
    composites = []
    for n, (r0, r1) in enumerate(zip(edges[:-1], edges[1:])):
        rows = slice(int(r0), int(r1))
        bands = [client.submit(_band, results[b], rows, pure=False) for b in order]
        where = [workers[n % len(workers)]] if workers else None
        composites.append(client.submit(_composite_band, *bands, pure=False, workers=where))
    distributed.wait(composites + results, timeout=timeout)     # a hang ends here, not in gather
    image = np.concatenate(client.gather(composites), axis=0)
    records = client.gather([client.submit(operator.itemgetter(1), f, pure=False) for f in results])
    moved = camera.width * camera.height * 16 * (len(results) - 1)   # each band of each brick but one
    return image, records, moved


def render_bricks(client, mesh, tf, camera, *, bricks: int, mode: str = "analytic", n_parts: int = 10,
                  backend: str = "cpu", timeout: float | None = None):
    """The frame of ``camera`` rendered as ``bricks`` k-d bricks on the workers of ``client``,
    on the CPU reference or the GL ray path (``backend``).

    Returns ``(image, BrickReport)``: image (height, width, 4) float32 premultiplied RGBA.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend {backend!r}: bricks render on {' or '.join(BACKENDS)}")
    clock = time.perf_counter()
    partition = kd_partition(mesh, bricks)
    workers = list(client.scheduler_info().get("workers", {}))
    results = []
    for n, brick in enumerate(partition.bricks):
        # Brick n to worker n mod W: its sub-mesh is sent there and rendered there.
        where = [workers[n % len(workers)]] if workers else None
        part = client.scatter(brick_mesh(mesh, brick.cells), workers=where, hash=False)
        box = replace(brick, cells=brick.cells[:0])   # the worker needs the box, not the whole mesh's cell ids
        results.append(client.submit(render_brick_task, part, box, tf, camera, mode, n_parts, backend,
                                     pure=False, workers=where))
    image, records, moved = composite_direct_send(client, results, partition.order(camera), camera, workers,
                                                  timeout)
    return image, BrickReport(records, time.perf_counter() - clock, moved)
