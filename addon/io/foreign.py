"""Formats bivar does not parse itself (Exodus, Gmsh, multi-block, PolyData, LZ4 .vtu, ...), read by VTK in a child process.

VTK crashes (SIGSEGV, SIGABRT on ``std::bad_alloc``, SIGFPE) or hangs on
some malformed files, and a crash in C++ cannot be caught in Python. So
`read_foreign` runs ``python -m bivar.io.foreign`` in a child process that
first caps its own address space (``resource.setrlimit(RLIMIT_AS)``), then
reads the file with pyvista (meshio for Gmsh .msh) and writes its cells and
arrays to an .npz file; the parent waits at most `timeout` seconds. A crash,
a hang or running out of the memory limit ends in one `MeshError` naming the
file and what happened, and the user's process goes on. The parent loads
the arrays without pickles and checks them like any other untrusted grid
(`bivar.io.grid.grid_to_mesh`).

pyvista and VTK are imported only in the child (and in `vtk_grid`, which
tests may call in-process on files they trust).
"""
from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

from ..core.errors import MeshError
from ..extras import install_hint
from .grid import RawGrid
from .collection import check_collection
from .inputs import MESH_LIMIT_REASON, check_input_file, mesh_file_limit
from .objects import pyvista_grid

#: Seconds the child may take before it is killed (plus 1 s per 10 MB of file).
TIMEOUT_S = 120.0
#: Address space the child may map: at least this many bytes ...
MEMORY_FLOOR = 3 * 2 ** 30
#: ... or this many times the file's size, whichever is more, capped at half the machine's memory.
MEMORY_PER_FILE_BYTE = 40
_EXIT_ERROR, _EXIT_MEMORY = 3, 4


def _machine_memory() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


def memory_limit(file_size: int) -> int:
    """The child's address-space limit in bytes for a file of `file_size` bytes."""
    limit = max(MEMORY_FLOOR, MEMORY_PER_FILE_BYTE * file_size)
    total = _machine_memory()
    return min(limit, max(MEMORY_FLOOR, total // 2)) if total else limit


# ==========================================================================
# Parent
# ==========================================================================

def read_foreign(path, *, timeout: float | None = None, memory: int | None = None,
                 time_index: int | None = None) -> RawGrid:
    """Read `path` with VTK / pyvista in a child process; the file's cells and arrays.

    The grid's ``times`` are the file's time values (an Exodus file's steps;
    empty for a file without time), and `time_index` picks the step read
    (default: the reader's first).

    Parameters
    ----------
    timeout : float, optional
        Seconds before the child is killed (default `TIMEOUT_S` + 1 s per 10 MB).
    memory : int, optional
        The child's address-space limit in bytes (default `memory_limit`).

    Raises
    ------
    MeshError
        The file is missing or unreadable, VTK refused it, crashed, hung, or
        needed more than the memory limit.
    """
    path = Path(path)
    # The checks of bivar's own readers (a regular file, its size), before a child process opens it.
    size = check_input_file(path, MeshError, "mesh file", mesh_file_limit(), MESH_LIMIT_REASON).st_size
    check_collection(path)
    timeout = TIMEOUT_S + size / 1e7 if timeout is None else timeout
    memory = memory_limit(size) if memory is None else int(memory)
    with tempfile.TemporaryDirectory(prefix="bivar-vtk-") as out:
        env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
        command = [sys.executable, "-m", "bivar.io.foreign", "--memory", str(memory),
                   str(path.resolve()), out] + ([] if time_index is None else [str(int(time_index))])
        try:
            done = subprocess.run(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                  stderr=subprocess.PIPE, timeout=timeout, env=env)
        except subprocess.TimeoutExpired:
            raise MeshError(f"{path}: VTK did not finish reading this file within {timeout:.0f} s "
                            "(stopped; the file is probably malformed)") from None
        except OSError as exc:
            raise MeshError(f"{path}: could not start the VTK reader process ({exc})") from None
        return _collect(path, Path(out), done, memory)


def _collect(path: Path, out: Path, done, memory: int) -> RawGrid:
    where = f"{path}: "
    err = done.stderr.decode("utf-8", "replace")
    code = done.returncode
    if code == _EXIT_ERROR:
        message = (out / "error.txt").read_text(encoding="utf-8", errors="replace") \
            if (out / "error.txt").exists() else "VTK reported an error"
        raise MeshError(f"{where}cannot read this file as a mesh: {message.strip()[:300]}")
    if code == _EXIT_MEMORY or "bad_alloc" in err or "MemoryError" in err:
        raise MeshError(f"{where}VTK needed more than the {memory / 2 ** 30:.1f} GiB memory limit "
                        "to read this file (stopped; the file is probably malformed or too large)")
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        raise MeshError(f"{where}VTK crashed reading this file ({name}); the file is probably "
                        "malformed (bivar's own reader takes .vtu/.vts/.vtr/.vti, legacy .vtk and PLOT3D)")
    if code != 0 or not (out / "grid.json").exists():
        last = [line for line in err.splitlines() if line.strip()][-1:] or [f"exit status {code}"]
        raise MeshError(f"{where}the VTK reader process failed: {last[0][:200]}")
    try:
        manifest = json.loads((out / "grid.json").read_text(encoding="utf-8"))
        with np.load(out / "grid.npz", allow_pickle=False) as arrays:
            def take(key):
                values = arrays[key]
                if values.dtype.kind not in "fiub":
                    raise MeshError(f"{where}VTK gave a non-numeric array {key!r}")
                return values
            grid = RawGrid(take("points").reshape(-1, 3).astype(np.float64), take("types"),
                           take("offsets"), take("conn"),
                           {name: take(key) for name, key in manifest["point_arrays"]},
                           {name: take(key) for name, key in manifest["cell_arrays"]},
                           manifest["active"], [str(n) for n in manifest["notes"]])
            grid.times = [float(t) for t in manifest.get("times", [])]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise MeshError(f"{where}the VTK reader process gave unreadable output ({exc})") from None
    grid.notes.append("read through VTK in a child process")
    return grid


# ==========================================================================
# Child
# ==========================================================================

class _DropAll(logging.Filter):
    def filter(self, record):  # noqa: D401 - logging API
        return False


@contextlib.contextmanager
def _quiet_vtk():
    """Silence VTK's own output while reading and collect its error messages.

    VTK reports a corrupt file by printing to stderr (and pyvista forwards it
    to `logging` and `warnings`) while handing back an empty dataset; we want
    one error instead, carrying VTK's first complaint.
    """
    import pyvista as pv
    try:
        from pyvista.core.utilities.observers import VtkErrorCatcher
    except ImportError:  # older pyvista
        from pyvista.utilities import VtkErrorCatcher  # type: ignore
    root = logging.getLogger()
    drop = _DropAll()
    root.addFilter(drop)
    verbosity = getattr(pv, "vtk_verbosity", None)
    try:
        with contextlib.ExitStack() as stack:
            stack.enter_context(warnings.catch_warnings())
            warnings.simplefilter("ignore")
            if verbosity is not None:
                stack.enter_context(verbosity("off"))
            catcher = stack.enter_context(VtkErrorCatcher(raise_errors=False, send_to_logging=False))
            yield catcher
    finally:
        root.removeFilter(drop)


def _vtk_errors(catcher) -> list:
    return [str(e.alert).strip() for e in getattr(catcher, "events", []) if e.kind == "ERROR"]


def _flatten_blocks(data):
    """Leaves of a (nested) MultiBlock that hold cells."""
    import pyvista as pv
    out, stack = [], [data]
    while stack:
        item = stack.pop(0)
        if item is None:
            continue
        if isinstance(item, pv.MultiBlock):
            stack[0:0] = [item[i] for i in range(item.n_blocks)]
        elif item.n_cells > 0:
            out.append(item)
    return out


#: Files whose time steps the child reads (through pyvista's reader, which lists them).
TIMED_SUFFIXES = (".e", ".exo", ".ex2", ".exii")


def _read_dataset(path: Path, time_index: int | None):
    """pyvista's data set of `path` (step `time_index` of a file with time steps) and the file's times."""
    import pyvista as pv
    if time_index is None and path.suffix.lower() not in TIMED_SUFFIXES:
        return pv.read(str(path)), []
    reader = pv.get_reader(str(path))
    times = [float(t) for t in (getattr(reader, "time_values", None) or [])]
    if time_index is not None:
        if not 0 <= time_index < max(len(times), 1):
            raise MeshError(f"{path}: time step {time_index} is not in the file (it has {len(times)} steps)")
        if times:
            reader.set_active_time_point(time_index)
    return reader.read(), times


def vtk_grid(path, time_index: int | None = None) -> RawGrid:
    """Read `path` with pyvista in this process (the child's work; call it only on trusted files).

    Raises
    ------
    MeshError
        pyvista / VTK refused the file or gave nothing.
    """
    import importlib.util

    import pyvista as pv
    path = Path(path)
    where = f"{path}: "
    with _quiet_vtk() as catcher:
        try:
            data, times = _read_dataset(path, time_index)
        except MeshError:
            raise
        except Exception as exc:  # pyvista raises OSError/ValueError/RuntimeError/...
            reason = str(exc).strip().splitlines()[0].rstrip(".") if str(exc).strip() else type(exc).__name__
            hint = ""
            if path.suffix.lower() == ".msh" and importlib.util.find_spec("meshio") is None:
                hint = f" (Gmsh .msh files are read through the optional meshio: {install_hint('meshio')})"
            errors = _vtk_errors(catcher)
            detail = f"; VTK said: {errors[0]}" if errors else ""
            raise MeshError(f"{where}{reason}{hint}{detail}") from None
        errors = _vtk_errors(catcher)
        if data is None:
            raise MeshError(f"{where}the reader returned nothing")
        notes = [f"read {path.name}"]
        if isinstance(data, pv.MultiBlock):
            leaves = _flatten_blocks(data)
            if not leaves:
                raise MeshError(f"{where}VTK said: {errors[0]}" if errors else
                                f"{where}empty mesh: no block holds any cell")
            active = leaves[0].point_data.active_scalars_name or leaves[0].cell_data.active_scalars_name
            if len(leaves) == 1:
                data = leaves[0]
            else:
                data = pv.MultiBlock(leaves).combine(merge_points=True)
                notes.append(f"merged {len(leaves)} blocks into one mesh (coincident points joined)")
        else:
            active = data.point_data.active_scalars_name or data.cell_data.active_scalars_name
        if errors and (data.n_points == 0 or data.n_cells == 0):
            raise MeshError(f"{where}VTK said: {errors[0]}")
        grid = data if isinstance(data, pv.UnstructuredGrid) else data.cast_to_unstructured_grid()
    if time_index is not None and times:
        notes.append(f"time step {time_index} of {len(times)} (t = {times[time_index]:g})")
    out = pyvista_grid(grid, active, notes)
    out.times = times
    return out


def _child(argv) -> int:
    """``python -m bivar.io.foreign --memory BYTES PATH OUTDIR [STEP]``: read PATH, write OUTDIR/grid.npz + grid.json."""
    memory, path, out = int(argv[1]), Path(argv[2]), Path(argv[3])
    time_index = int(argv[4]) if len(argv) > 4 else None
    try:
        import resource
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    except (ImportError, ValueError, OSError):
        pass  # not on this platform: the timeout still holds
    try:
        try:
            import pyvista  # noqa: F401 - only to name what is missing
        except ImportError:
            raise MeshError(f"pyvista / VTK is not installed ({install_hint('pyvista')}), and this format "
                            "needs it") from None
        grid = vtk_grid(path, time_index)
        arrays = {"points": grid.points, "types": grid.types, "offsets": grid.offsets, "conn": grid.conn}
        manifest = {"point_arrays": [], "cell_arrays": [], "active": grid.active, "notes": grid.notes,
                    "times": grid.times}
        for kind, store in (("point_arrays", grid.point_arrays), ("cell_arrays", grid.cell_arrays)):
            for k, (name, values) in enumerate(store.items()):
                key = f"{kind}_{k}"
                arrays[key] = values
                manifest[kind].append([name, key])
        np.savez(out / "grid.npz", **arrays)
        (out / "grid.json").write_text(json.dumps(manifest), encoding="utf-8")
        return 0
    except MemoryError:
        return _EXIT_MEMORY
    except Exception as exc:  # any refusal of pyvista / VTK becomes the parent's one line
        message = str(exc) if isinstance(exc, MeshError) else f"{type(exc).__name__}: {exc}"
        prefix = f"{path}: "
        (out / "error.txt").write_text(message[len(prefix):] if message.startswith(prefix) else message,
                                       encoding="utf-8")
        return _EXIT_ERROR


if __name__ == "__main__":
    if len(sys.argv) not in (5, 6) or sys.argv[1] != "--memory":
        print(_child.__doc__, file=sys.stderr)
        sys.exit(2)
    sys.exit(_child(sys.argv[1:]))
