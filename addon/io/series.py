"""Time series from files: a `bivar.core.series.TimeSeries` of a .pvd, a numbered sequence or an Exodus file.

`open_series(source)` takes

- a ``.pvd`` collection: one step per distinct ``timestep``, its ``part``
  entries merged (`bivar.io.collection`);
- a numbered sequence, as a shell pattern (``flow_*.vtu``) or a printf
  pattern (``flow_%04d.vtu``) in the file name: the files that match, in
  the order of their numbers, each number its step's time;
- an Exodus II file (.e, .exo): its time steps, each read by VTK in a child
  process (`bivar.io.foreign`);
- any other mesh file: a series of one step at time 0.

Only the list of steps is read when the series is opened; a step's files
are read when the step is asked for. With ``native=True`` (the Blender
add-on, which has no VTK) each file is read by bivar's own reader alone.
"""
from __future__ import annotations

import glob
import re
from pathlib import Path

from ..core.errors import MeshError
from ..core.mesh import GeometryCache, same_bits
from ..core.series import CACHE_SIZE, TimeSeries
from .collection import pvd_steps, read_pvd_step
from .grid import grid_to_mesh
from .inputs import check_input_file

__all__ = ["open_series", "series_grids", "sequence_files", "is_pattern", "EXODUS_SUFFIXES", "MAX_STEPS",
           "same_geometry", "prepare_for_rendering"]

#: Exodus II files, whose time steps VTK reads.
EXODUS_SUFFIXES = (".e", ".exo", ".ex2", ".exii")
#: No series has more steps than this (a pattern that matches more is a mistake).
MAX_STEPS = 100_000
_PRINTF = re.compile(r"%(0?)(\d*)d")
_GLOB = re.compile(r"[*?\[]")


def is_pattern(source) -> bool:
    """Whether `source`'s file name is a shell or printf pattern of a numbered sequence."""
    name = Path(source).name
    return bool(_GLOB.search(name) or _PRINTF.search(name))


def _number(text: str):
    runs = re.findall(r"\d+", text)
    return int(runs[-1]) if runs else None


def sequence_files(pattern) -> list:
    """``[(number, path)]`` of the files a sequence pattern matches, by increasing number.

    A printf pattern (``%d``, ``%04d``: one per name) matches names with a
    number there; a shell pattern (``*``, ``?``, ``[...]``) matches names
    whose last run of digits is taken as the number. The pattern is in the
    file name only; its folder is a plain path.
    """
    pattern = Path(pattern)
    folder, name = pattern.parent, pattern.name
    if _GLOB.search(str(folder)) or _PRINTF.search(str(folder)):
        raise MeshError(f"{pattern}: the pattern may only be in the file name, not in its folder")
    if not folder.is_dir():
        raise MeshError(f"{pattern}: folder {folder} not found")
    conversions = _PRINTF.findall(name)
    if len(conversions) > 1:
        raise MeshError(f"{pattern}: one %d in the name numbers the steps, found {len(conversions)}")
    found = []
    if conversions:
        head, tail = _PRINTF.split(name, maxsplit=1)[0], _PRINTF.split(name, maxsplit=1)[-1]
        zero, width = conversions[0]
        digits = rf"\d{{{width},}}" if zero and width else r"\d+"
        regex = re.compile(re.escape(head) + f"({digits})" + re.escape(tail) + r"\Z")
        for entry in sorted(folder.iterdir()):
            match = regex.match(entry.name)
            if match:
                found.append((int(match.group(1)), entry))
    else:
        for entry in sorted(glob.glob(glob.escape(str(folder)) + "/" + name)):
            entry = Path(entry)
            number = _number(entry.name[:len(entry.name) - len("".join(entry.suffixes))] or entry.name)
            found.append((number, entry))
    if not found:
        raise MeshError(f"{pattern}: no file matches the pattern")
    if len(found) > MAX_STEPS:
        raise MeshError(f"{pattern}: {len(found):,} files match, more than the {MAX_STEPS:,} steps of a series")
    if any(number is None for number, _ in found):
        bare = next(path for number, path in found if number is None)
        raise MeshError(f"{pattern}: {bare.name} has no number in its name to order the steps by")
    found.sort(key=lambda item: (item[0], item[1].name))
    for (a, pa), (b, pb) in zip(found, found[1:]):
        if a == b:
            raise MeshError(f"{pattern}: {pa.name} and {pb.name} have the same step number {a}")
    for _, path in found:
        check_input_file(path, MeshError, "mesh file")
    return found


def series_grids(source, *, blocks=None, native: bool = False, read_grid=None) -> tuple:
    """``(times, labels, load)`` of a series: `load(k)` is step k's `RawGrid`, every array as the files hold it.

    What `open_series` builds its meshes from, and what ``bivar convert``
    writes; nothing but the list of steps is read here.
    """
    # Each entry's reader: bivar's own (Blender has no VTK), or the reader path's `read_grid`, which
    # `bivar.io.readers` passes in (it sits above this module: no import back up).
    if native:
        from .native import parse_grid as leaf
    elif read_grid is None:
        raise TypeError("series_grids: give read_grid (bivar.io.readers.read_grid) or native=True")
    else:
        leaf = read_grid
    text = str(source)
    if is_pattern(text):
        files = sequence_files(text)
        return ([float(n) for n, _ in files], [str(p) for _, p in files],
                lambda k: leaf(files[k][1], blocks=blocks))
    path = Path(source)
    suffix = path.suffix.lower()
    if suffix == ".pvd":
        steps = pvd_steps(path)
        return ([s.time for s in steps], [", ".join(str(f) for f in s.files) for s in steps],
                lambda k: read_pvd_step(path, steps[k], leaf, blocks=blocks))
    if suffix in EXODUS_SUFFIXES and not native:
        from .foreign import read_foreign
        opened = {0: read_foreign(path, time_index=0)}   # the times come with a step: keep it for its first use
        times = opened[0].times or [0.0]
        return (times, [f"{path.name} step {k}" for k in range(len(times))],
                lambda k: opened.pop(k, None) or read_foreign(path, time_index=k))
    check_input_file(path, MeshError, "mesh file")
    return [0.0], [str(path)], lambda k: leaf(path, blocks=blocks)


def open_series(source, *, scalar: str | None = None, gmag: str | None = None, drop_nonfinite: bool = False,
                hex_tets: int = 6, blocks=None, native: bool = False, read_grid=None, cache_size: int = CACHE_SIZE,
                ranges=None, prepare=None) -> TimeSeries:
    """The `TimeSeries` of `source` (a .pvd, a sequence pattern, an Exodus file, or one mesh file).

    `scalar`, `gmag`, `drop_nonfinite`, `hex_tets` and `blocks` apply to
    every step, as in `bivar.io.readers.read_mesh`; `ranges` (a
    `bivar.core.series.SeriesRanges` stored earlier) spares reading every
    step for them again; `prepare` is the renderer's per-step preparation
    (`TimeSeries.prepared`; `prepare_for_rendering` is the frame planner's).

    Raises
    ------
    MeshError
        No such file, a pattern that matches nothing or numbers two files
        alike, a collection entry that is missing, escapes its folder or
        leads back to the collection, and (when its step is read) any error
        of the step's file.
    """
    times, labels, load_grid = series_grids(source, blocks=blocks, native=native, read_grid=read_grid)
    geometry = GeometryCache()   # a step with the last step's points and cells reuses its geometry

    def load(k):
        try:
            return grid_to_mesh(load_grid(k), scalar=scalar, gmag=gmag, drop_nonfinite=drop_nonfinite,
                                hex_tets=hex_tets, source=f"{labels[k]} (step {k}, t = {times[k]:g})",
                                geometry=geometry)
        except MemoryError:
            raise MeshError(f"{labels[k]}: not enough memory to read this step") from None
    return TimeSeries(times, load, labels=labels, source=str(source), cache_size=cache_size, ranges=ranges,
                      prepare=prepare)


def same_geometry(a, b) -> bool:
    """Whether meshes `a` and `b` have the same points and cells (bit for bit), as most steps of a series do."""
    return a is b or ((a.tets is b.tets or same_bits(a.tets, b.tets))   # shared by a `GeometryCache`
                      and same_bits(a.points, b.points))


def prepare_for_rendering(mesh, last=None):
    """The frame planner's per-mesh cell table of a step (`bivar.plan.prepare_cells`), numpy only (any thread).

    `last` is ``(mesh, table)`` of the step prepared before (`TimeSeries.prepared` passes it): when its points
    and cells are this step's, only the fields are computed again and the geometry is the last table's.
    """
    from ..plan.cells import prepare_cells
    if last is not None and same_geometry(last[0], mesh):
        return last[1].with_fields(mesh)
    return prepare_cells(mesh)
