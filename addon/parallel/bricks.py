"""Brick-parallel (sort-last) rendering of one frame on Dask, with the CPU reference.

The client cuts the mesh into k-d bricks (`bivar.core.bricks`) and sends each brick's
sub-mesh to a worker, which renders the segments its box owns (`render_cpu(brick=...)`).
The brick images are composited by direct send: the image is cut into ``k`` bands of
rows, each band composited by one task from that band of every brick image, front to
back in the k-d order from the camera. Every worker so sends ``(k - 1) / k`` of its
image (16 bytes a pixel, float32 RGBA) and receives as much: ``pixels x 16 B x (k - 1)``
moved per frame in all. The result equals the one-process image within
`bivar.core.bricks.BRICK_TOLERANCE`.

The GL backend has no brick path yet: its ray walk would need the same midpoint test in
its shader (the planner's view_range planes clip segments, which shading does not allow;
`bivar.core.bricks` says why).
"""
from __future__ import annotations

import operator
import time
import tracemalloc
from dataclasses import dataclass

import numpy as np

from ..core.bricks import brick_mesh, composite_bricks, kd_partition
from . import require_dask


@dataclass
class BrickReport:
    """What a brick-parallel frame did: per brick its cells, segments, seconds and the peak
    of the memory numpy and Python allocated while it rendered (tracemalloc, plus its
    sub-mesh), and direct send's traffic with one brick per worker, pixels x 16 B x (k - 1)
    (fewer bytes move where a worker holds several bricks)."""

    bricks: list
    seconds: float
    bytes_moved: int

    @property
    def peak_bytes(self) -> int:
        return max(b["peak_bytes"] for b in self.bricks)


def render_brick_task(mesh, brick, tf, camera, mode: str, n_parts: int):
    """Render one brick; returns (image, record)."""
    from ..core.render import RenderStats, render_cpu

    stats = RenderStats()
    tracemalloc.start()
    clock = time.perf_counter()
    try:
        image = render_cpu(mesh, tf, camera, mode=mode, n_parts=n_parts, stats=stats, brick=brick)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    mesh_bytes = sum(np.asarray(a).nbytes for a in (mesh.points, mesh.tets, mesh.scalar, mesh.gradient,
                                                    mesh.gmag, mesh.degenerate))
    return image, {"brick": brick.index, "cells": mesh.n_tets, "segments": stats.segments,
                   "seconds": time.perf_counter() - clock, "peak_bytes": int(peak + mesh_bytes)}


def _band(result, rows: slice) -> np.ndarray:
    return result[0][rows]


def _composite_band(*bands) -> np.ndarray:
    return composite_bricks(list(bands))


def render_bricks(client, mesh, tf, camera, *, bricks: int, mode: str = "analytic", n_parts: int = 10,
                  timeout: float | None = None):
    """The frame of ``camera`` rendered as ``bricks`` k-d bricks on the workers of ``client``.

    Returns ``(image, BrickReport)``: image (height, width, 4) float32 premultiplied RGBA.
    """
    distributed = require_dask()
    clock = time.perf_counter()
    partition = kd_partition(mesh, bricks)
    workers = list(client.scheduler_info().get("workers", {}))
    results = []
    for n, brick in enumerate(partition.bricks):
        # Brick n to worker n mod W: its sub-mesh is sent there and rendered there.
        where = [workers[n % len(workers)]] if workers else None
        part = client.scatter(brick_mesh(mesh, brick.cells), workers=where, hash=False)
        results.append(client.submit(render_brick_task, part, brick, tf, camera, mode, n_parts, pure=False,
                                     workers=where))
    order = partition.order(camera)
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
    seconds = time.perf_counter() - clock
    k = len(results)
    moved = camera.width * camera.height * 16 * (k - 1)       # direct send: each band of each brick but one
    return image, BrickReport(records, seconds, moved)
