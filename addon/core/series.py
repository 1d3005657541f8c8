"""A time series of meshes: the steps' times, each step loaded when asked, and ranges over all steps.

numpy only; the readers (`bivar.io.series.open_series`) give a `TimeSeries`
a loader, one call per step, and nothing is read before a step is asked
for. The last few steps asked for stay in memory (`cache_size`), so going
back and forth between neighbouring steps, or rendering several views of
one, reads each file once; `prefetch` reads a step on a background
thread while the caller draws the one it has (and hands the mesh to a
callback there, for what the caller prepares from it), and a step is
never read twice at once: a second caller waits for the read under way.

A transfer function is written in the units of s and g, so the same one
means the same thing at every step: `ranges` gives the ranges of s and g
over all steps (read once, one step at a time, then kept), which is what a
histogram axis or a starter transfer function for the whole series is made
from. ``mesh(k, ranges="per-step")`` instead maps step k's own ranges of
s and g onto the global ones, so a transfer function follows a field whose
level changes over time (a decaying wave stays visible); the mapping is
affine, exact to float64 rounding.
"""
from __future__ import annotations

import bisect
import threading
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from .errors import MeshError
from .mesh import TetMesh

__all__ = ["TimeSeries", "SeriesRanges", "RANGE_MODES", "mesh_ranges"]

#: How ``mesh(k, ranges=...)`` relates step k's values to the transfer function's.
RANGE_MODES = ("global", "per-step")
#: Steps kept in memory by default.
CACHE_SIZE = 3


def mesh_ranges(mesh: TetMesh) -> tuple:
    """``((s_min, s_max), (g_min, g_max))`` over the points of the rendered (non-degenerate) cells."""
    used = np.zeros(mesh.n_points, dtype=bool)
    used[mesh.tets[~mesh.degenerate].ravel()] = True
    if not used.any():
        used[:] = True
    s, g = mesh.scalar[used], mesh.gmag[used]
    return (float(s.min()), float(s.max())), (float(g.min()), float(g.max()))


@dataclass(frozen=True)
class SeriesRanges:
    """The ranges of s and g: over all steps (``s``, ``g``) and each step's own (``steps``)."""

    s: tuple
    g: tuple
    steps: tuple   # ((s_min, s_max), (g_min, g_max)) per step

    def to_dict(self) -> dict:
        return {"s_range": list(self.s), "g_range": list(self.g),
                "steps": [{"s_range": list(s), "g_range": list(g)} for s, g in self.steps]}

    @classmethod
    def from_dict(cls, data: dict, n_steps: int) -> "SeriesRanges":
        """Ranges stored by `to_dict` (a saved .blend's); a `MeshError` if they do not fit `n_steps`."""
        try:
            steps = tuple((tuple(map(float, d["s_range"])), tuple(map(float, d["g_range"])))
                          for d in data["steps"])
            out = cls(tuple(map(float, data["s_range"])), tuple(map(float, data["g_range"])), steps)
        except (KeyError, TypeError, ValueError):
            raise MeshError("stored series ranges are malformed") from None
        if len(steps) != n_steps:
            raise MeshError(f"stored series ranges cover {len(steps)} steps, the series has {n_steps}")
        return out


def _affine(values: np.ndarray, source: tuple, target: tuple) -> tuple:
    """``values`` mapped from `source` onto `target` (a constant range onto the target's middle), and the factor."""
    span = source[1] - source[0]
    if span <= 0:
        return np.full_like(values, 0.5 * (target[0] + target[1])), 0.0
    factor = (target[1] - target[0]) / span
    return target[0] + (values - source[0]) * factor, factor


class TimeSeries:
    """The steps of a time series, loaded lazily (an LRU cache of `cache_size` meshes).

    Parameters
    ----------
    times : sequence of float, strictly increasing
    load : callable(k) -> TetMesh, reads step k (0-based)
    labels : the file (or entry) of each step, for messages and listings
    source : what the series was opened from
    ranges : SeriesRanges, optional, when already known (kept, not recomputed)
    prepare : callable(mesh, last) -> table, optional, a renderer's per-mesh preparation (`prepared`)
    """

    def __init__(self, times, load: Callable[[int], TetMesh], *, labels=None, source: str = "",
                 cache_size: int = CACHE_SIZE, ranges: SeriesRanges | None = None, prepare: Callable | None = None):
        times = [float(t) for t in times]
        if not times:
            raise MeshError(f"{source}: a time series needs at least one step")
        if not all(np.isfinite(times)):
            raise MeshError(f"{source}: a step's time is NaN or infinite")
        if any(b <= a for a, b in zip(times, times[1:])):
            k = next(k for k, (a, b) in enumerate(zip(times, times[1:])) if b <= a)
            raise MeshError(f"{source}: step times must increase; step {k + 1} has t = {times[k + 1]:g} after "
                            f"t = {times[k]:g}")
        if ranges is not None and len(ranges.steps) != len(times):
            raise MeshError(f"{source}: stored ranges cover {len(ranges.steps)} steps, the series has {len(times)} "
                            "now: its files changed")
        self.times = times
        self.labels = list(labels) if labels is not None else [f"step {k}" for k in range(len(times))]
        self.source = source
        self.cache_size = max(1, int(cache_size))
        self._load = load
        self._cache: OrderedDict = OrderedDict()
        self._ranges = ranges
        self.loads = 0   # how many times a step was read (the cache's misses)
        self.prepare = prepare
        self._prepared: OrderedDict = OrderedDict()   # (step, ranges) -> (mesh, prepared table)
        self._last_prepared = None
        self._lock = threading.Lock()       # the caches, between the caller and background threads
        self._loading: dict = {}            # key -> Event set when its computation (on any thread) ends

    def __len__(self) -> int:
        return len(self.times)

    @property
    def n_steps(self) -> int:
        return len(self.times)

    def check_step(self, step: int) -> int:
        """`step` if it is a step of this series, else a `MeshError` with the range."""
        if not isinstance(step, (int, np.integer)) or not 0 <= step < len(self.times):
            raise MeshError(f"{self.source}: step {step} is not a step of this series (0 to {len(self.times) - 1})")
        return int(step)

    def step_at(self, time: float) -> int:
        """The step nearest to `time` (the earlier one of two equally near); times outside hold the end step."""
        time = float(time)
        if not np.isfinite(time):
            raise MeshError(f"{self.source}: time {time} is not a finite number")
        k = bisect.bisect_left(self.times, time)
        if k == 0:
            return 0
        if k == len(self.times):
            return k - 1
        return k - 1 if time - self.times[k - 1] <= self.times[k] - time else k

    def _once(self, key, cache: OrderedDict, compute: Callable, claimed: threading.Event | None = None):
        """``cache[key]``, else ``compute()`` kept there (LRU of `cache_size`); a computation of `key` under way
        on another thread is waited for, never run twice at once (a failed one leaves nothing: this one runs).
        `claimed`: the caller has registered `key` as under way already (`prefetch`)."""
        done = claimed
        while done is None:
            with self._lock:
                if key in cache:
                    cache.move_to_end(key)
                    return cache[key]
                pending = self._loading.get(key)
                if pending is None:
                    done = self._loading[key] = threading.Event()
                    break
            pending.wait()
        try:
            value = compute()
            with self._lock:
                cache[key] = value
                cache.move_to_end(key)
                while len(cache) > self.cache_size:
                    cache.popitem(last=False)
            return value
        finally:
            with self._lock:
                del self._loading[key]
            done.set()

    def _read(self, step: int) -> TetMesh:
        mesh = self._load(step)
        with self._lock:
            self.loads += 1
        return mesh

    def _step_mesh(self, step: int, claimed=None) -> TetMesh:
        step = self.check_step(step)
        return self._once(step, self._cache, lambda: self._read(step), claimed)

    def prepared(self, step: int, ranges: str = "global", _claimed=None) -> tuple:
        """``(mesh, table)``: step `step`'s mesh (as `mesh` gives it) and what `prepare` makes of it, both kept.

        ``prepare(mesh, last)`` is the renderer's per-mesh preparation, given
        by whoever renders (core knows no renderer); `last` is ``(mesh,
        table)`` of the step prepared before, or None, so that what the
        steps share (their points and cells, in most series) is reused
        rather than built again.
        """
        if self.prepare is None:
            raise MeshError(f"{self.source}: this series was opened without a preparation (prepare=)")
        step = self.check_step(step)

        def build():
            mesh = self.mesh(step, ranges=ranges)
            with self._lock:
                last = self._last_prepared
            table = self.prepare(mesh, last)
            with self._lock:
                self._last_prepared = (mesh, table)
            return mesh, table
        return self._once((step, ranges), self._prepared, build, _claimed)

    def prefetch(self, step: int, ranges: str = "global", *, prepared: bool = False) -> bool:
        """Read `step` (with `prepared`, also prepare it: `prepared`) on a background thread; False if it is held
        or under way already.

        numpy work only: no bpy, no GL. A caller asking for the step
        meanwhile waits for that work instead of doing it again; work that
        fails leaves nothing, and the caller's own call then raises the error.
        """
        step = self.check_step(step)
        if ranges not in RANGE_MODES:
            raise MeshError(f"ranges {ranges!r}: one of {', '.join(RANGE_MODES)}")
        if prepared and self.prepare is None:
            raise MeshError(f"{self.source}: this series was opened without a preparation (prepare=)")
        key, cache = ((step, ranges), self._prepared) if prepared else (step, self._cache)
        with self._lock:
            if key in cache or key in self._loading:
                return False
            # Claimed here, so a second prefetch of the key is refused before the thread has started.
            claimed = self._loading[key] = threading.Event()

        def work():
            try:
                if prepared:
                    self.prepared(step, ranges, _claimed=claimed)
                else:
                    self._step_mesh(step, claimed)
            except Exception:   # noqa: BLE001 - raised by the caller's own call of the step
                pass
        threading.Thread(target=work, name=f"bivar step {step}", daemon=True).start()
        return True

    def wait(self) -> None:
        """Until every background read has ended."""
        while True:
            with self._lock:
                pending = list(self._loading.values())
            if not pending:
                return
            for event in pending:
                event.wait()

    def is_cached(self, step: int) -> bool:
        with self._lock:
            return step in self._cache

    def is_prepared(self, step: int, ranges: str = "global") -> bool:
        with self._lock:
            return (step, ranges) in self._prepared

    def mesh(self, step: int, ranges: str = "global") -> TetMesh:
        """The mesh of `step`; with ``ranges="per-step"`` its s and g mapped onto the global ranges."""
        if ranges not in RANGE_MODES:
            raise MeshError(f"ranges {ranges!r}: one of {', '.join(RANGE_MODES)}")
        mesh = self._step_mesh(step)
        if ranges == "global":
            return mesh
        whole = self.ranges
        s_step, g_step = whole.steps[step]
        scalar, factor = _affine(mesh.scalar, s_step, whole.s)
        gmag, _ = _affine(mesh.gmag, g_step, whole.g)
        note = (f"per-step ranges: s [{s_step[0]:.6g}, {s_step[1]:.6g}] -> [{whole.s[0]:.6g}, {whole.s[1]:.6g}], "
                f"g [{g_step[0]:.6g}, {g_step[1]:.6g}] -> [{whole.g[0]:.6g}, {whole.g[1]:.6g}]")
        return replace(mesh, scalar=scalar, gmag=gmag, gradient=mesh.gradient * factor,
                       notes=list(mesh.notes) + [note])

    @property
    def ranges(self) -> SeriesRanges:
        """s and g ranges over all steps, read once (each step loaded in turn, the cache kept small), then kept."""
        if self._ranges is None:
            per_step = []
            for k in range(len(self.times)):
                with self._lock:
                    cached = self._cache.get(k)
                mesh = cached if cached is not None else self._load(k)
                if cached is None:
                    with self._lock:
                        self.loads += 1   # read for its ranges only, not kept
                per_step.append(mesh_ranges(mesh))
                del mesh
            s = (min(r[0][0] for r in per_step), max(r[0][1] for r in per_step))
            g = (min(r[1][0] for r in per_step), max(r[1][1] for r in per_step))
            self._ranges = SeriesRanges(s, g, tuple(per_step))
        return self._ranges

    @property
    def ranges_known(self) -> bool:
        return self._ranges is not None
