"""Collections and time series (issue 17): .pvtu / .pvts pieces, .vtm blocks, .pvd steps, numbered sequences,
Exodus time steps; bad collections (missing, escaping, recursive entries) end in one MeshError."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import series_samples as ss
from bivar.core.errors import MeshError
from bivar.io.native import read_native
from bivar.io.readers import read_mesh, read_series
from bivar.io.write_vtu import write_vtu


def _canonical(mesh):
    """Points sorted by position, tets as sorted rows of sorted point positions: comparable across numberings."""
    order = np.lexsort(mesh.points.T[::-1])
    rank = np.empty(len(order), np.int64)
    rank[order] = np.arange(len(order))
    tets = np.sort(rank[mesh.tets], axis=1)
    return (mesh.points[order], mesh.scalar[order], mesh.gmag[order],
            tets[np.lexsort(tets.T[::-1])])


def _same_mesh(a, b, atol=0.0):
    for x, y in zip(_canonical(a), _canonical(b)):
        assert x.shape == y.shape
        np.testing.assert_allclose(x, y, rtol=0, atol=atol)


@pytest.mark.parametrize("ghost", [False, True])
def test_pvtu_pieces_give_the_single_file(tmp_path, ghost):
    single = tmp_path / "one.vtu"
    write_vtu(ss.tet_grid(0.5), single)
    parts = ss.write_pvtu(tmp_path, 0.5, n_pieces=3, ghost=ghost)
    a, b = read_mesh(single), read_mesh(parts)
    assert (b.n_points, b.n_tets) == (a.n_points, a.n_tets)
    # Same cells on the same points; gradients are sums over the same cells in another order: rounding only.
    _same_mesh(a, b, atol=1e-12)
    notes = " | ".join(b.notes)
    assert "merged 3 pieces" in notes and "joined" in notes
    assert ("ghost cells" in notes) == ghost
    # Blender's reader (numpy only) reads the same pieces the same way.
    _same_mesh(read_native(parts), b)


def test_pvtu_weld_keeps_points_whose_values_differ(tmp_path):
    pieces = ss.piece_grids(ss.tet_grid(0.0), 2)
    pieces[1].point_arrays["s"] = pieces[1].point_arrays["s"] + 1.0   # a field discontinuous at the cut
    for k, piece in enumerate(pieces):
        write_vtu(piece, tmp_path / f"p{k}.vtu")
    (tmp_path / "jump.pvtu").write_text(ss.pvtu_text(["p0.vtu", "p1.vtu"]))
    mesh = read_mesh(tmp_path / "jump.pvtu", scalar="s")
    assert mesh.n_points == sum(len(p.points) for p in pieces)   # nothing welded: no value was changed


def test_pvts_pieces_give_the_single_file_exactly(tmp_path):
    single, parts = ss.write_pvts(tmp_path, 0.25)
    a, b = read_mesh(single), read_mesh(parts)
    for name in ("points", "tets", "scalar", "gradient", "gmag"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert any("merged 2 pieces into the whole extent" in n for n in b.notes)


def test_pvts_piece_of_the_wrong_size_is_named(tmp_path):
    _, parts = ss.write_pvts(tmp_path, 0.0)
    text = parts.read_text().replace('Extent="2 4 0 3 0 2"', 'Extent="2 4 0 3 0 1"')
    parts.write_text(text)
    with pytest.raises(MeshError, match=r"piece 2 of 2 \('box_1.vts'\): holds \(3, 4, 3\), not the \(3, 4, 2\)"):
        read_mesh(parts)


def test_vtm_blocks_by_name(tmp_path):
    pieces = ss.piece_grids(ss.tet_grid(0.0), 2)
    for k, piece in enumerate(pieces):
        write_vtu(piece, tmp_path / f"b{k}.vtu")
    (tmp_path / "m.vtm").write_text(ss.vtm_text([("fluid", [("left", "b0.vtu")]),
                                                 ("solid", [("right", "b1.vtu")])]))
    whole = read_mesh(tmp_path / "m.vtm")
    write_vtu(ss.tet_grid(0.0), tmp_path / "one.vtu")
    _same_mesh(whole, read_mesh(tmp_path / "one.vtu"), atol=1e-12)
    for request in (["fluid"], ["fluid/left"], ["left"], ["fl*"]):
        left = read_mesh(tmp_path / "m.vtm", blocks=request)
        assert left.n_tets == len(pieces[0].types), request
    assert read_mesh(tmp_path / "m.vtm", blocks=["fluid", "solid"]).n_tets == whole.n_tets
    with pytest.raises(MeshError, match=r"no block named 'gas'; the blocks are fluid/left, solid/right"):
        read_mesh(tmp_path / "m.vtm", blocks=["gas"])
    with pytest.raises(MeshError, match="blocks are chosen in a multi-block"):
        read_mesh(tmp_path / "one.vtu", blocks=["fluid"])


def test_pvd_series_steps_times_and_values(tmp_path):
    pvd = ss.write_pvd(tmp_path)
    with pytest.raises(MeshError, match=r"a time series of 3 steps \(t = 0 \.\. 1\.25\): pick one with --step"):
        read_mesh(pvd)
    series = read_series(pvd)
    assert series.times == list(ss.TIMES) and series.loads == 0    # opening reads no step
    for k, t in enumerate(ss.TIMES):
        mesh = series.mesh(k)
        np.testing.assert_allclose(mesh.scalar, ss.field(mesh.points, t), rtol=0, atol=1e-12)
        np.testing.assert_allclose(mesh.gmag, ss.g_value(t), rtol=1e-12)
    assert series.step_at(0.6) == 1 and series.step_at(0.875) == 1 and series.step_at(0.9) == 2
    assert series.step_at(-5) == 0 and series.step_at(99) == 2


def test_pvd_parts_of_one_step_are_merged(tmp_path):
    for k, piece in enumerate(ss.piece_grids(ss.tet_grid(1.0), 2)):
        write_vtu(piece, tmp_path / f"part{k}.vtu")
    (tmp_path / "parts.pvd").write_text(ss.pvd_text([(1.0, 0, "part0.vtu"), (1.0, 1, "part1.vtu")]))
    write_vtu(ss.tet_grid(1.0), tmp_path / "one.vtu")
    _same_mesh(read_mesh(tmp_path / "parts.pvd"), read_mesh(tmp_path / "one.vtu"), atol=1e-12)


def test_sequences_by_glob_and_printf(tmp_path):
    ss.write_steps(tmp_path, times=(0.0, 1.0, 2.0, 3.0), name="flow_{:04d}.vtu")
    (tmp_path / "flow_0010.vtu").write_bytes((tmp_path / "flow_0001.vtu").read_bytes())
    for pattern in ("flow_*.vtu", "flow_%04d.vtu", "flow_%d.vtu"):
        series = read_series(tmp_path / pattern)
        assert series.times == [0.0, 1.0, 2.0, 3.0, 10.0], pattern
        assert series.labels[-1].endswith("flow_0010.vtu")
    np.testing.assert_allclose(read_series(tmp_path / "flow_*.vtu").mesh(4).scalar.max(), ss.s_range(1.0)[1])
    with pytest.raises(MeshError, match="no file matches the pattern"):
        read_series(tmp_path / "wave_*.vtu")
    (tmp_path / "flow_1.vtu").write_bytes((tmp_path / "flow_0001.vtu").read_bytes())
    with pytest.raises(MeshError, match="flow_0001.vtu and flow_1.vtu have the same step number 1"):
        read_series(tmp_path / "flow_*.vtu")
    with pytest.raises(MeshError, match="one %d in the name"):
        read_series(tmp_path / "flow_%d_%d.vtu")


def test_global_and_per_step_ranges(tmp_path):
    series = read_series(ss.write_pvd(tmp_path))
    ranges = series.ranges
    assert series.loads == 3
    np.testing.assert_allclose(ranges.s, (ss.s_range(0.0)[0], ss.s_range(1.25)[1]), rtol=1e-12)
    np.testing.assert_allclose(ranges.g, (ss.g_value(0.0), ss.g_value(1.25)), rtol=1e-12)
    for k, t in enumerate(ss.TIMES):
        np.testing.assert_allclose(ranges.steps[k][0], ss.s_range(t), rtol=1e-12)
    assert series.ranges is ranges and series.loads == 3            # computed once, then kept
    # Per-step: step 0's own s range is stretched onto the global one.
    mapped = series.mesh(0, ranges="per-step")
    np.testing.assert_allclose((mapped.scalar.min(), mapped.scalar.max()), ranges.s, rtol=1e-12)
    assert series.mesh(0).scalar.max() == pytest.approx(ss.s_range(0.0)[1])   # the global mesh is untouched
    assert any("per-step ranges" in n for n in mapped.notes)


def test_cache_keeps_the_last_steps(tmp_path):
    series = read_series(ss.write_pvd(tmp_path, times=(0, 1, 2, 3)), cache_size=2)
    for k in (0, 1, 0, 1, 2, 3, 2):
        series.mesh(k)
    assert series.loads == 4                  # 0, 1 once; then 2 and 3; 2 still cached at the end
    assert series.is_cached(2) and series.is_cached(3) and not series.is_cached(0)
    with pytest.raises(MeshError, match=r"step 4 is not a step of this series \(0 to 3\)"):
        series.mesh(4)


# --------------------------------------------------------------------------- bad collections

def _one_piece(tmp_path, source):
    write_vtu(ss.tet_grid(0.0), tmp_path / "ok.vtu")
    path = tmp_path / "c.pvtu"
    path.write_text(ss.pvtu_text(["ok.vtu", source]))
    return path


@pytest.mark.parametrize("source, message", [
    ("../outside.vtu", r"piece 2 of 2 \('../outside.vtu'\) goes up with '\.\.'"),
    ("sub/../../outside.vtu", r"goes up with '\.\.'"),
    ("/etc/passwd", r"piece 2 of 2 \('/etc/passwd'\) is an absolute path"),
    ("C:\\data\\x.vtu", r"is an absolute path"),
    ("missing_piece.vtu", r"piece 2 of 2 \('missing_piece.vtu'\): .*missing_piece.vtu: mesh file not found"),
])
def test_bad_pieces_are_named(tmp_path, source, message):
    (tmp_path.parent / "outside.vtu").write_bytes(b"")
    path = _one_piece(tmp_path, source)
    for read in (read_mesh, read_native):
        with pytest.raises(MeshError, match=message):
            read(path)


def test_self_and_mutual_references_end_in_one_error(tmp_path):
    (tmp_path / "self.pvd").write_text(ss.pvd_text([(0, "self.pvd")]))
    (tmp_path / "a.vtm").write_text(ss.vtm_text([("x", [("y", "b.pvtu")])]))
    (tmp_path / "b.pvtu").write_text(ss.pvtu_text(["a.vtm"]))
    for name in ("self.pvd", "a.vtm", "b.pvtu"):
        with pytest.raises(MeshError, match="leads back to a collection that contains it"):
            read_mesh(tmp_path / name)
    with pytest.raises(MeshError, match="leads back to a collection that contains it"):
        read_series(tmp_path / "self.pvd")


def test_a_bad_step_fails_when_read_and_names_its_file(tmp_path):
    pvd = ss.write_pvd(tmp_path)
    (tmp_path / "flow_0001.vtu").write_text("<VTKFile type='UnstructuredGrid'>")
    series = read_series(pvd)
    series.mesh(0)
    with pytest.raises(MeshError, match="flow_0001.vtu"):
        series.mesh(1)
    with pytest.raises(MeshError, match="flow_0001.vtu"):
        _ = series.ranges


def test_exodus_time_steps_through_the_child(tmp_path):
    path = ss.write_exodus(tmp_path / "steps.e")
    series = read_series(path)
    assert series.times == list(ss.TIMES)
    for k, t in enumerate(ss.TIMES):
        mesh = series.mesh(k)
        np.testing.assert_allclose(mesh.scalar, ss.field(mesh.points, t), rtol=0, atol=1e-12)
    assert any(f"time step 2 of 3 (t = {ss.TIMES[2]:g})" in n for n in series.mesh(2).notes)


def test_prefetch_reads_a_step_once_in_the_background():
    import threading
    import time

    from bivar.core.series import TimeSeries
    started, release = threading.Event(), threading.Event()
    reads = []

    def load(k):
        reads.append((k, threading.current_thread().name))
        if k == 1:
            started.set()
            assert release.wait(30)
        if k == 2:
            raise MeshError("step 2: broken file")
        return ss_mesh(k)

    series = TimeSeries([0.0, 1.0, 2.0], load, cache_size=2)
    assert series.prefetch(1) and not series.prefetch(1)      # one read under way, not two
    assert started.wait(30)
    clock = time.perf_counter()
    threading.Timer(0.2, release.set).start()
    mesh = series.mesh(1)                                      # waits for the background read
    assert time.perf_counter() - clock >= 0.15
    assert reads == [(1, "bivar step 1")] and series.loads == 1 and series.is_cached(1)
    np.testing.assert_array_equal(mesh.scalar, ss_mesh(1).scalar)
    assert series.prefetch(2)
    series.wait()
    assert not series.is_cached(2)
    with pytest.raises(MeshError, match="step 2: broken file"):   # the caller's own read says why
        series.mesh(2)


def ss_mesh(k):
    from bivar.io.grid import grid_to_mesh
    return grid_to_mesh(ss.tet_grid(float(k)))


def test_mutated_collections_end_in_project_errors(tmp_path):
    """Mutants of a .pvtu, a .pvts, a .vtm and a .pvd (the reader fuzz campaign's mutations, fixed seed) are read
    or refused with a BivarError, by the command line's reader, Blender's and the series reader."""
    import random

    import reader_fuzz as fuzz
    from bivar.core.errors import BivarError
    from bivar.io.readers import read_series

    pvtu = ss.write_pvtu(tmp_path, 0.5, n_pieces=2, ghost=True)
    _, pvts = ss.write_pvts(tmp_path, 0.5)
    pieces = [p.name for p in sorted((tmp_path / "parts").iterdir())]
    (tmp_path / "m.vtm").write_text(ss.vtm_text([("a", [("x", f"parts/{pieces[0]}")]),
                                                 ("b", [("y", f"parts/{pieces[1]}")])]))
    pvd = ss.write_pvd(tmp_path)
    seeds = [(p.name, p.read_bytes()) for p in (pvtu, pvts, tmp_path / "m.vtm", pvd)]
    outcomes = {"accepted": 0, "refused": 0}
    for index in range(240):
        name, data = seeds[index % len(seeds)]
        mutated, what = fuzz.mutate(name, data, random.Random(f"collections:{index}"))
        path = tmp_path / f"mutant{index}{Path(name).suffix}"
        path.write_bytes(mutated)
        for read in (read_mesh, read_native, lambda p: read_series(p).mesh(0)):
            try:
                read(path)
                outcomes["accepted"] += 1
            except BivarError:
                outcomes["refused"] += 1
            except Exception as exc:   # noqa: BLE001 - the failure this test looks for
                pytest.fail(f"mutant {index} of {name} ({what}): {type(exc).__name__}: {exc}")
        path.unlink()
    print(f"\ncollection mutants: 240 x 3 readers, {outcomes}")
    assert outcomes["accepted"] > 0 and outcomes["refused"] > 0, outcomes


def test_exodus_series_converts_for_blender(tmp_path, capsys):
    from bivar.cli import main
    from bivar.io.grid import NotNative

    path = ss.write_exodus(tmp_path / "steps.e")
    with pytest.raises(NotNative, match=r"its time steps: bivar convert .*steps\.e .*steps_####\.vtu'? writes each, "
                                        r"and steps\.pvd over them"):
        read_native(path)
    (tmp_path / "out").mkdir()
    assert main(["convert", str(path), str(tmp_path / "out" / "steps_####.vtu")]) == 0
    series = read_series(tmp_path / "out" / "steps.pvd", native=True)   # what Blender reads
    assert series.times == list(ss.TIMES)
    np.testing.assert_allclose(series.mesh(2).scalar, ss.field(series.mesh(2).points, ss.TIMES[2]), atol=1e-12)
