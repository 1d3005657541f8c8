"""`bivar.core.series.TimeSeries` across threads: a step is read once however many ask at once, a prepared step
keeps what the renderer built from it, and the preparation is handed the step prepared before (for reuse)."""
from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest

from bivar.core.errors import MeshError
from bivar.core.series import TimeSeries
from bivar.io.grid import grid_to_mesh

import series_samples as ss


def slow_series(reads, release, **options):
    def load(k):
        reads.append(k)
        assert release.wait(30)
        return grid_to_mesh(ss.tet_grid(float(k)))
    return TimeSeries([0.0, 1.0, 2.0], load, cache_size=2, **options)


def test_a_step_asked_for_by_many_threads_is_read_once():
    reads, release = [], threading.Event()
    series = slow_series(reads, release)
    got = []
    threads = [threading.Thread(target=lambda: got.append(series.mesh(1))) for _ in range(4)]
    for thread in threads:
        thread.start()
    threading.Timer(0.2, release.set).start()
    for thread in threads:
        thread.join(30)
    assert reads == [1] and series.loads == 1 and len(got) == 4
    assert all(mesh is got[0] for mesh in got)


def test_prepared_steps_hand_the_last_one_to_the_preparation():
    calls = []

    def prepare(mesh, last):
        calls.append(None if last is None else last[0])
        return {"cells": mesh.n_tets, "scalar_max": float(mesh.scalar.max())}

    release = threading.Event()
    release.set()
    series = slow_series([], release, prepare=prepare)
    mesh0, table0 = series.prepared(0)
    mesh1, table1 = series.prepared(1)
    assert calls == [None, mesh0]                        # step 1 was given step 0's (mesh, table)
    assert series.prepared(1) == (mesh1, table1) and len(calls) == 2   # kept: not prepared again
    assert table1["scalar_max"] == pytest.approx(ss.s_range(1.0)[1])
    # Per-step ranges are another mesh (s mapped onto the global ranges): prepared apart.
    mapped, _ = series.prepared(1, ranges="per-step")
    assert mapped is not mesh1 and len(calls) == 3
    np.testing.assert_allclose([mapped.scalar.min(), mapped.scalar.max()], series.ranges.s, rtol=1e-12)


def test_prefetch_prepares_in_the_background_once():
    reads, release = [], threading.Event()
    prepared = []
    series = slow_series(reads, release, prepare=lambda mesh, last: prepared.append(mesh) or len(prepared))
    assert series.prefetch(2, prepared=True) and not series.prefetch(2, prepared=True)
    assert not series.is_prepared(2)
    release.set()
    series.wait()
    assert series.is_prepared(2) and series.is_cached(2) and reads == [2] and len(prepared) == 1
    assert series.prepared(2)[1] == 1


def test_preparation_is_refused_without_a_prepare_function():
    series = TimeSeries([0.0], lambda k: grid_to_mesh(ss.tet_grid(0.0)), source="one.vtu")
    with pytest.raises(MeshError, match="one.vtu: this series was opened without a preparation"):
        series.prepared(0)
    with pytest.raises(MeshError, match="without a preparation"):
        series.prefetch(0, prepared=True)


def test_a_failed_background_read_leaves_the_step_to_the_caller():
    def load(k):
        raise MeshError(f"step {k}: broken file")
    series = TimeSeries([0.0, 1.0], load, prepare=lambda mesh, last: None)
    assert series.prefetch(1, prepared=True)
    series.wait()
    assert not series.is_prepared(1) and not series.is_cached(1)
    with pytest.raises(MeshError, match="step 1: broken file"):
        series.prepared(1)


def test_preparation_for_rendering_reuses_the_last_steps_geometry_exactly():
    """A step with the last step's points and cells gets the cell table `prepare_cells` would build for it."""
    from bivar.io.series import prepare_for_rendering, same_geometry
    from bivar.plan.cells import prepare_cells

    first, second = (grid_to_mesh(ss.tet_grid(t)) for t in (0.0, 1.25))
    assert same_geometry(first, second) and not np.array_equal(first.scalar, second.scalar)
    table = prepare_for_rendering(second, (first, prepare_for_rendering(first)))
    fresh = prepare_cells(second)
    np.testing.assert_array_equal(table.records, fresh.records)
    np.testing.assert_array_equal(table.drawable, fresh.drawable)
    for mine, theirs in zip(table.boxes, fresh.boxes):
        np.testing.assert_array_equal(mine, theirs)
    signed = second.points.copy()
    signed[signed == 0.0] = -0.0                              # == the points, but not their bits: afresh
    moved = dataclasses.replace(second, points=signed)
    assert not same_geometry(first, moved)
    np.testing.assert_array_equal(prepare_for_rendering(moved, (first, table)).records, prepare_cells(moved).records)
    other = grid_to_mesh(ss.tet_grid(0.5, dims=(4, 4, 3)))   # other cells: prepared afresh
    assert not same_geometry(first, other)
    assert prepare_for_rendering(other, (first, table)).n_cells == other.n_tets
