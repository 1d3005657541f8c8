"""bivar's own mesh reader: numpy and the standard library alone, for every entry point.

The command line, the Python API (`bivar.io.readers.read_mesh`) and the
Blender importer all read these formats with this module:

- VTK XML ``.vtu`` (UnstructuredGrid), ``.vts`` (StructuredGrid),
  ``.vtr`` (RectilinearGrid), ``.vti`` (ImageData): ascii, base64 binary and
  appended data, raw, zlib or lzma compressed (`bivar.io.xml_vtk`);
- legacy ``.vtk`` UNSTRUCTURED_GRID, STRUCTURED_GRID, RECTILINEAR_GRID and
  STRUCTURED_POINTS, ASCII or BINARY, versions 2.0 to 5.1
  (`bivar.io.legacy_vtk`);
- PLOT3D grid + solution pairs (`bivar.io.plot3d`).

Structured grids are split 6 tets per cell like PLOT3D, unstructured cells
as `bivar.io.grid.grid_to_mesh` says. Files are untrusted: whatever their
bytes, reading them ends in a `TetMesh` or a `MeshError` naming the file
and the problem (the fuzz campaign in ``tests/io`` holds it to that).

A file of another format (Exodus, Gmsh, PolyData, multi-block, LZ4
compression, ...) raises `NotNative`, a `MeshError` whose message names
the ``bivar convert`` command that turns it into a .vtu; `read_mesh`
instead reads it through VTK in a child process (`bivar.io.foreign`).
"""
from __future__ import annotations

from pathlib import Path

from ..core.errors import MeshError
from ..core.mesh import TetMesh
from .collection import NATIVE_COLLECTIONS, read_collection
from .grid import NotNative, RawGrid, array_choices, grid_to_mesh, progress_stub
from .inputs import check_input_file, read_input_bytes, read_mesh_bytes
from .legacy_vtk import parse_legacy
from .plot3d import PLOT3D_SCALARS, read_plot3d
from .xml_vtk import parse_xml

__all__ = ["read_native", "parse_grid", "read_plot3d", "scan_arrays", "RawGrid", "grid_to_mesh",
           "NotNative", "PLOT3D_SUFFIXES", "NATIVE_SUFFIXES", "guess_plot3d_solution"]

#: File name endings taken as a PLOT3D grid by `read_native`.
PLOT3D_SUFFIXES = (".bin", ".xyz", ".x", ".g", ".grd", ".p3d")
#: File name endings of the VTK formats this module reads.
NATIVE_SUFFIXES = (".vtu", ".vts", ".vtr", ".vti", ".vtk")
# What to call the files of other formats in a message.
_FOREIGN_NAMES = {".e": "an Exodus II", ".exo": "an Exodus II", ".ex2": "an Exodus II",
                  ".msh": "a Gmsh", ".pvtr": "a parallel VTK", ".pvti": "a parallel VTK",
                  ".vtp": "a VTK PolyData", ".stl": "an STL surface", ".obj": "an OBJ surface",
                  ".ply": "a PLY surface", ".cgns": "a CGNS", ".case": "an EnSight"}


def _kind(start: bytes) -> str | None:
    """'xml', 'legacy' or None from the first bytes of a file."""
    if start.startswith(b"\xef\xbb\xbf"):
        start = start[3:]
    if start.lstrip().startswith(b"<"):
        return "xml"
    if start.startswith(b"# vtk"):
        return "legacy"
    return None


def parse_grid(path, progress=progress_stub, *, blocks=None) -> RawGrid:
    """The `RawGrid` of a VTK XML or legacy file (found from its first bytes, not its name).

    A collection (.pvtu, .pvts, .vtm, a single-step .pvd) is read entry by
    entry with this reader and merged (`bivar.io.collection`); `blocks`
    picks the blocks of a multi-block.

    Raises
    ------
    NotNative
        Another format, or a feature this reader does not take.
    MeshError
        A file of a format read here that is malformed, truncated or lies about its sizes.
    """
    path = Path(path)
    if path.suffix.lower() in NATIVE_COLLECTIONS:
        return read_collection(path, parse_file, blocks=blocks)
    if blocks:
        raise MeshError(f"{path}: blocks are chosen in a multi-block (.vtm), not a {path.suffix or 'file'}")
    return parse_file(path, progress)


def parse_file(path, progress=progress_stub) -> RawGrid:
    """The `RawGrid` of one VTK XML or legacy file, no collection (`parse_grid`'s leaf reader)."""
    path = Path(path)
    raw = read_mesh_bytes(path)
    kind = _kind(raw[:256])
    try:
        if kind == "xml":
            return parse_xml(path, raw, progress)
        if kind == "legacy":
            return parse_legacy(path, raw, progress)
    except MemoryError:
        raise MeshError(f"{path}: not enough memory to read this file") from None
    suffix = path.suffix.lower()
    if suffix in NATIVE_SUFFIXES:
        raise MeshError(f"{path}: neither an XML VTK file nor a legacy VTK file "
                        f"(starts with {raw[:24]!r})")
    raise NotNative(path, _FOREIGN_NAMES.get(suffix, f"a {suffix or 'suffix-less'}") + " file")


def guess_plot3d_solution(xyz) -> Path | None:
    """The solution file that usually goes with a PLOT3D grid file, if it exists.

    ``bluntfinxyz.bin`` -> ``bluntfinq.bin``, ``case.xyz`` / ``case.x`` / ``case.g`` -> ``case.q``.
    """
    xyz = Path(xyz)
    candidates = []
    stem, suffix = xyz.stem, xyz.suffix
    if "xyz" in stem:
        candidates.append(xyz.with_name(stem.replace("xyz", "q") + suffix))
    if suffix.lower() in (".xyz", ".x", ".g", ".grd"):
        candidates.append(xyz.with_suffix(".q"))
    for c in candidates:
        if c.exists() and c != xyz:
            return c
    return None


def _is_plot3d(path: Path, q) -> bool:
    if q is not None:
        return True
    if path.suffix.lower() not in PLOT3D_SUFFIXES:
        return False
    try:
        return _kind(read_input_bytes(path, MeshError, "mesh file", count=256)) is None
    except MeshError:
        return False


def read_native(path, *, scalar: str | None = None, gmag: str | None = None, q=None,
                drop_nonfinite: bool = False, hex_tets: int = 6, progress=None) -> TetMesh:
    """Read a mesh file into a `TetMesh` with numpy only.

    Parameters
    ----------
    path : str or path-like
        A VTK XML (.vtu, .vts, .vtr, .vti) or legacy .vtk file, or a PLOT3D
        grid file (then `q` names the solution file).
    scalar, gmag : str, optional
        ``"Name"``, ``"Name:k"`` or ``"Name:magnitude"`` of a point (or cell)
        array; see `bivar.io.grid.grid_to_mesh`. For PLOT3D the default
        scalar is Density.
    q : str or path-like, optional
        PLOT3D solution file. Default: `guess_plot3d_solution`.
    drop_nonfinite : bool
    hex_tets : {6, 5}
    progress : callable(float), optional
        Called with fractions 0..1 as the work goes on.

    Returns
    -------
    TetMesh

    Raises
    ------
    NotNative
        A format this reader does not take; the message names the
        ``bivar convert`` command line that makes a .vtu of it.
    MeshError
        Unreadable, truncated or unsupported files, with the file name and the reason.

    Examples
    --------
    >>> mesh = read_native("samples/lox_post/post.vtk")
    >>> mesh.n_tets
    8750
    """
    path = Path(path)
    progress = progress or progress_stub
    try:
        if _is_plot3d(path, q):
            check_input_file(path, MeshError, "PLOT3D grid file")
            q_path = Path(q) if q is not None else guess_plot3d_solution(path)
            if q_path is None:
                raise MeshError(f"{path}: looks like a PLOT3D grid, but no solution (q) file was given "
                                "and none was found beside it")
            mesh = read_plot3d(path, q_path, scalar=scalar or "Density", gmag=gmag,
                               drop_nonfinite=drop_nonfinite)
            progress(1.0)
            return mesh
        grid = parse_grid(path, lambda f: progress(0.7 * f))
        return grid_to_mesh(grid, scalar=scalar, gmag=gmag, drop_nonfinite=drop_nonfinite,
                            hex_tets=hex_tets, source=str(path),
                            progress=lambda f: progress(0.7 + 0.3 * f))
    except MemoryError:
        raise MeshError(f"{path}: not enough memory to read this mesh") from None


def scan_arrays(path, q=None) -> list:
    """Names of the arrays a file offers as scalar / gradient magnitude, for a file dialog.

    Multi-component arrays are listed as ``Name:0`` .. ``Name:k`` and
    ``Name:magnitude``. The active scalars come first.

    Returns
    -------
    list of (name, description) tuples
    """
    path = Path(path)
    if _is_plot3d(path, q):
        out = []
        for name in PLOT3D_SCALARS:
            if name == "Momentum":
                out += [(f"Momentum:{k}", "PLOT3D momentum component") for k in range(3)]
            else:
                out.append((name, "PLOT3D"))
        return out
    return array_choices(parse_grid(path))
