"""Frame-parallel rendering on Dask: one frame a task, one renderer kept per worker.

Each worker process keeps, between the frames it is given, the `bivar.api.Renderer`
of each mesh it has read (its own headless GL context, the uploaded mesh and the
planner's tables), so a mesh is read once per worker, not once per frame. A frame
task renders with exactly the code and inputs of the single-process loop (the same
`Renderer.render`, the camera computed once here and sent as its float64 bits), so
the images are the same bit for bit; the worker writes its frame itself, through
`bivar.io.output`, and sends back only the frame's record.

A task that raises is submitted again, up to ``retries`` times; a worker that dies
has its tasks moved to another by the scheduler. The summary names every frame that
needed another try, and every frame that failed each time.
"""
from __future__ import annotations

import os
import time
import uuid
from collections import OrderedDict
from dataclasses import dataclass, field

from ..core.camera import Camera
from ..core.errors import BivarError
from . import close_client, dashboard_link, open_client, require_dask

try:    # the plugin's base class; without Dask the module still imports (require_dask names the extra)
    from distributed import WorkerPlugin as _PluginBase
except ImportError:     # pragma: no cover - the dask extra missing
    _PluginBase = object

#: Renderers one worker keeps (one per mesh, the least recently used released first):
#: a turntable needs one, a time series moves from step to step.
MESHES_PER_WORKER = 2

#: Tries per frame: the first and this many more after a task raised.
DEFAULT_RETRIES = 2


@dataclass(frozen=True)
class MeshSource:
    """Where a worker reads a mesh, with the reader's options (the CLI's mesh arguments).

    The paths are read by each worker: on a cluster they must name the same files on every
    machine (a shared file system). ``step`` picks a step of a time series (.pvd, Exodus, a
    numbered sequence) with ``ranges`` as ``--ranges`` takes it; the worker opens the series
    once and keeps it. A source is also the key of the worker's renderer cache.
    """

    mesh: str | None = None
    xyz: str | None = None
    q: str | None = None
    scalar: str | None = None
    gmag: str | None = None
    drop_nonfinite: bool = False
    blocks: tuple | None = None
    step: int | None = None
    ranges: str = "global"

    @classmethod
    def from_args(cls, args, step: int | None = None) -> MeshSource:
        """The source of the CLI's mesh arguments (a series' ``step``), paths made absolute: the
        workers may run in another folder. A sequence pattern ('flow_*.vtu') keeps its pattern."""
        from ..series_cli import blocks_option

        absolute = {name: None if getattr(args, name, None) is None else os.path.abspath(getattr(args, name))
                    for name in ("mesh", "xyz", "q")}
        blocks = blocks_option(args) if hasattr(args, "blocks") else None
        return cls(**absolute, scalar=args.scalar, gmag=args.gmag, drop_nonfinite=args.drop_nonfinite,
                   blocks=None if blocks is None else tuple(blocks), step=step,
                   ranges=getattr(args, "ranges", "global") or "global")

    def read(self, series_cache: dict | None = None):
        """The mesh; a series step through ``series_cache`` ({series key: TimeSeries}, the worker's)."""
        from ..io.readers import read_mesh, read_plot3d
        if self.xyz is not None:
            return read_plot3d(self.xyz, self.q, scalar=self.scalar or "Density", gmag=self.gmag,
                               drop_nonfinite=self.drop_nonfinite)
        blocks = None if self.blocks is None else list(self.blocks)
        if self.step is None:
            return read_mesh(self.mesh, scalar=self.scalar, gmag=self.gmag, drop_nonfinite=self.drop_nonfinite,
                             blocks=blocks)
        from ..io.readers import read_series
        key = (self.mesh, self.scalar, self.gmag, self.drop_nonfinite, self.blocks)
        cache = series_cache if series_cache is not None else {}
        if key not in cache:
            cache[key] = read_series(self.mesh, scalar=self.scalar, gmag=self.gmag,
                                     drop_nonfinite=self.drop_nonfinite, blocks=blocks)
        return cache[key].mesh(self.step, ranges=self.ranges)


@dataclass(frozen=True)
class FrameJob:
    """One frame: its number, the file the worker writes, its camera and its mesh.

    ``source`` is a `MeshSource`, or the name of a mesh given in memory (`render_frames`'s
    ``meshes``); ``record`` is copied into the frame's record (the orbit angle, a time step).
    """

    frame: int
    path: str
    camera: Camera
    source: object
    record: dict = field(default_factory=dict)


@dataclass(frozen=True)
class FrameSettings:
    """What every frame shares: the transfer function and the `Renderer.render` options."""

    tf: object
    backend: str = "gl"
    mode: str = "analytic"
    method: str = "auto"
    segments: int = 10
    background: tuple | None = None
    bit_depth: int = 8


@dataclass
class FrameSummary:
    """What a frame-parallel run did.

    records : the written frames' records, in frame order (`Image.stats` plus ``frame``,
        ``file``, ``worker``, ``mesh_read``: whether this frame's task read the mesh)
    retried : {frame: [the error of each failed try]} of the frames written after a retry
    failed : {frame: the last error} of the frames not written
    workers : the number of workers at the start
    seconds : wall time from the first submission to the last frame
    """

    records: list
    retried: dict
    failed: dict
    workers: int
    seconds: float

    @property
    def frames_per_second(self) -> float:
        return len(self.records) / self.seconds if self.seconds > 0 else float("inf")

    def mesh_reads(self) -> dict:
        """{worker address: meshes read}: one per mesh per worker when the cache works."""
        reads: dict = {}
        for record in self.records:
            reads[record["worker"]] = reads.get(record["worker"], 0) + int(record["mesh_read"])
        return reads


class WorkerRenderers(_PluginBase):
    """Worker plugin: the worker's renderers, kept between tasks and released with the worker."""

    name = "bivar-renderers"

    def setup(self, worker):
        worker.bivar_renderers = OrderedDict()
        worker.bivar_series = {}

    def teardown(self, worker):
        for renderer in getattr(worker, "bivar_renderers", {}).values():
            renderer.release()
        worker.bivar_renderers = OrderedDict()
        worker.bivar_series = {}


def _worker_renderer(key, load, backend: str):
    """This worker's renderer of the mesh ``key`` (``load()`` reads it the first time) and
    whether it was read now."""
    from distributed import get_worker

    from ..api import Renderer
    worker = get_worker()
    cache = getattr(worker, "bivar_renderers", None)
    if cache is None:       # the plugin is registered first; this only guards a worker that joined late
        cache = worker.bivar_renderers = OrderedDict()
    key = (key, backend)
    if key in cache:
        cache.move_to_end(key)
        return cache[key], False
    while len(cache) >= MESHES_PER_WORKER:
        _, old = cache.popitem(last=False)
        old.release()
    renderer = cache[key] = Renderer(load(), backend=backend)
    return renderer, True


def render_frame_task(job: FrameJob, settings: FrameSettings, mesh=None) -> dict:
    """The task: render ``job`` on this worker, write its file, return its record."""
    from distributed import get_worker

    if isinstance(job.source, MeshSource):
        worker = get_worker()
        series = getattr(worker, "bivar_series", None)
        if series is None:
            series = worker.bivar_series = {}
        renderer, read_now = _worker_renderer(job.source, lambda: job.source.read(series), settings.backend)
    else:   # a mesh sent from memory, resolved by Dask to the TetMesh
        renderer, read_now = _worker_renderer(job.source, lambda: mesh, settings.backend)
    image = renderer.render(settings.tf, job.camera, mode=settings.mode, method=settings.method,
                            segments=settings.segments, warn_bands=False)
    image.save(job.path, background=settings.background, bit_depth=settings.bit_depth)
    record = {"frame": job.frame, "file": job.path, **job.record, **image.stats,
              "worker": get_worker().address, "mesh_read": read_now}
    if read_now:
        record["setup_ms"] = 1e3 * renderer.setup_seconds
    return record


def _one_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return f"{type(error).__name__}: {text[0] if text else ''}"[:300]


def render_frames(client, jobs: list, settings: FrameSettings, *, meshes: dict | None = None,
                  retries: int = DEFAULT_RETRIES, on_frame=None, timeout: float | None = None) -> FrameSummary:
    """Render ``jobs`` on the workers of ``client`` (see the module note).

    Parameters
    ----------
    client : distributed.Client
    jobs : list of FrameJob
    settings : FrameSettings
    meshes : {name: TetMesh}, optional
        Meshes given in memory, named by the jobs' ``source``: each is sent to a worker once.
    retries : int
        Further tries of a frame whose task raised (a lost worker is retried by Dask itself).
    on_frame : callable, optional
        ``on_frame(record, done, total)`` in the client as each frame is written.
    timeout : float, optional
        Seconds to wait for all frames; then the rest are cancelled and named as failed.
    """
    distributed = require_dask()
    frames = [job.frame for job in jobs]
    if len(set(frames)) != len(frames):
        raise BivarError("two jobs have the same frame number")
    client.register_plugin(WorkerRenderers())
    workers = len(client.scheduler_info().get("workers", {}))
    # One copy of each in-memory mesh per worker that needs it, moved by Dask, not one per task.
    sent = {name: client.scatter(mesh, broadcast=False, hash=False) for name, mesh in (meshes or {}).items()}

    run = uuid.uuid4().hex[:12]    # keys of this run only: a key the scheduler still holds is its old result

    def submit(job: FrameJob, attempt: int):
        return client.submit(render_frame_task, job, settings, sent.get(job.source) if not isinstance(
            job.source, MeshSource) else None, pure=False, key=f"bivar-frame-{job.frame}-try-{attempt}-{run}")

    clock = time.perf_counter()
    attempts = {job.frame: 0 for job in jobs}
    errors: dict = {job.frame: [] for job in jobs}
    by_future = {submit(job, 0): job for job in jobs}
    records, failed = {}, {}
    pending = distributed.as_completed(list(by_future), timeout=timeout)
    try:
        for future in pending:
            job = by_future.pop(future)
            try:
                records[job.frame] = future.result()
            except Exception as error:  # noqa: BLE001 - any failure of a frame is retried or named
                errors[job.frame].append(_one_line(error))
                if attempts[job.frame] < retries:
                    attempts[job.frame] += 1
                    retry = submit(job, attempts[job.frame])
                    by_future[retry] = job
                    pending.add(retry)
                else:
                    failed[job.frame] = errors[job.frame][-1]
                continue
            if on_frame is not None:
                on_frame(records[job.frame], len(records), len(jobs))
    except TimeoutError:       # distributed.TimeoutError is the builtin
        for future, job in by_future.items():
            future.cancel()
            failed[job.frame] = f"not done after {timeout:g} s"
    seconds = time.perf_counter() - clock
    retried = {frame: errors[frame] for frame in records if errors[frame]}
    return FrameSummary([records[f] for f in sorted(records)], retried, dict(sorted(failed.items())),
                        workers, seconds)


def run_frames(jobs: list, settings: FrameSettings, *, workers: int | None = None, scheduler: str | None = None,
               meshes: dict | None = None, retries: int = DEFAULT_RETRIES, on_frame=None,
               timeout: float | None = None, env: dict | None = None, on_start=None) -> FrameSummary:
    """`render_frames` on a new LocalCluster of ``workers`` processes or the cluster at ``scheduler``.

    ``on_start(client)`` is called once the client is up (to print its dashboard link, say).
    The local cluster is closed at the end, on success or not.
    """
    client = open_client(workers=workers, scheduler=scheduler, env=env)
    try:
        if on_start is not None:
            on_start(client)
        return render_frames(client, jobs, settings, meshes=meshes, retries=retries, on_frame=on_frame,
                             timeout=timeout)
    finally:
        close_client(client)


def render_batch(mesh, tf, cameras: list, paths: list, *, workers: int | None = None,
                 scheduler: str | None = None, backend: str = "gl", mode: str = "analytic", method: str = "auto",
                 segments: int = 10, background=None, bit_depth: int = 8, retries: int = DEFAULT_RETRIES,
                 timeout: float | None = None) -> FrameSummary:
    """The API's batch call: ``cameras[k]`` rendered as frame ``k + 1`` to ``paths[k]``, on Dask.

    ``mesh`` is a path (each worker reads it once) or a `TetMesh` (sent to each worker once);
    ``tf`` a `TransferFunction` or a `bivar-tf/1` path or dict. Every output is checked before
    any frame starts; the images equal `bivar.Renderer.render`'s bit for bit.
    """
    from ..core.mesh import TetMesh
    from ..core.transfer import TransferFunction
    from ..io.documents import load_transfer_function
    from ..io.images import IMAGE_SUFFIXES, check_image_format
    from ..io.output import check_output

    if len(cameras) != len(paths):
        raise BivarError(f"{len(cameras)} cameras and {len(paths)} output paths: give one path per camera")
    for path in paths:
        check_image_format(path, bit_depth)
        check_output(path, suffixes=IMAGE_SUFFIXES)
    if not isinstance(tf, TransferFunction):
        tf = load_transfer_function(tf)
    if isinstance(mesh, TetMesh):
        source, meshes = "mesh", {"mesh": mesh}
    else:
        source, meshes = MeshSource(mesh=os.path.abspath(mesh)), None
    jobs = [FrameJob(k + 1, str(path), camera, source) for k, (path, camera) in enumerate(zip(paths, cameras))]
    settings = FrameSettings(tf, backend, mode, method, segments,
                             None if background is None else tuple(background), bit_depth)
    return run_frames(jobs, settings, workers=workers, scheduler=scheduler, meshes=meshes, retries=retries,
                      timeout=timeout)


# ------------------------------------------------------------------ the command line
def cli_render_frames(args, tf, camera, *, n_frames: int, degrees: float, frame_path, n_parts: int,
                      background, stats_json, load_seconds: float, steps: list | None = None) -> int:
    """`bivar render --frames N [--orbit D] --workers K | --scheduler ADDRESS`: the frames of the
    one-process loop, frame k + 1 at ``k * D / N`` degrees and, for a time series, at step
    ``steps[k]`` (`bivar.series_cli.frame_steps`), on Dask. Exit status 0 when every frame is
    written, else 2 with the frames that failed named."""
    import json
    import sys
    from pathlib import Path

    from ..core.camera import orbit_camera
    from ..io.output import write_output

    if args.reference:
        raise BivarError("--reference compares one image in this process: use it without --workers/--scheduler")
    workers = args.workers          # checked by the parser (bivar.parallel.worker_count)
    out = Path(args.out)
    times = None
    if steps is not None:
        from ..series_cli import input_series
        times = input_series(args).times
    jobs = []
    for k in range(n_frames):
        angle = k * degrees / n_frames     # the one-process loop's angle, to the bit
        step = None if steps is None else steps[k]
        record = {"degrees": angle} if step is None else {"degrees": angle, "step": step, "time": times[step]}
        jobs.append(FrameJob(k + 1, os.path.abspath(frame_path(out, k + 1)), orbit_camera(camera, angle),
                             MeshSource.from_args(args, step), record))
    settings = FrameSettings(tf, args.backend, args.mode, args.method, n_parts,
                             None if background is None else tuple(background), int(getattr(args, "bit_depth", 8)))

    def started(client):
        count = len(client.scheduler_info().get("workers", {}))
        link = dashboard_link(client)
        print(f"{n_frames} frames on {count} Dask workers" + (f"; dashboard {link}" if link else ""),
              file=sys.stderr, flush=True)

    def shown(record, done, total):
        at = f"step {record['step']}, " if "step" in record else ""
        print(f"frame {record['frame']}/{n_frames} {record['file']}: {at}{record['degrees']:.6g} deg, "
              f"render {1e-3 * record['total_ms']:.2f} s on {record['worker']} [{done}/{total} done]", flush=True)

    summary = run_frames(jobs, settings, workers=workers, scheduler=args.scheduler, on_frame=shown, on_start=started)
    for frame, tries in summary.retried.items():
        print(f"frame {frame}: written after {len(tries)} failed {'try' if len(tries) == 1 else 'tries'} "
              f"({tries[-1]})", file=sys.stderr)
    reads = summary.mesh_reads()
    print(f"{len(summary.records)} of {n_frames} frames written on {summary.workers} workers in "
          f"{summary.seconds:.2f} s ({summary.frames_per_second:.2f} frames/s); {sum(reads.values())} mesh "
          f"reads on the workers (each reads a mesh once); import here {load_seconds:.2f} s")
    if stats_json is not None and summary.records:
        from ..api import stats_document
        setup = max((r.get("setup_ms", 0.0) for r in summary.records), default=0.0) / 1e3
        report = stats_document(summary.records, import_seconds=load_seconds, setup_seconds=setup,
                                orbit_degrees=degrees)
        report["workers"] = summary.workers
        report["retried"] = {str(k): v for k, v in summary.retried.items()}
        report["failed"] = {str(k): v for k, v in summary.failed.items()}
        write_output(stats_json, json.dumps(report, indent=1, allow_nan=False) + "\n", option="--stats-json")
        print(f"wrote {stats_json}")
    if summary.failed:
        named = ", ".join(str(f) for f in summary.failed)
        first = next(iter(summary.failed.values()))
        print(f"bivar: error: {len(summary.failed)} of {n_frames} frames not written (frames {named}) after "
              f"{DEFAULT_RETRIES + 1} tries: {first}", file=sys.stderr)
        return 2
    return 0
