"""PLOT3D whole-grid binary files (one 3D block) read with numpy alone.

The layout is guessed from the header and the file sizes (byte order,
float32 or float64, Fortran record markers or none, a leading block count
of 1, an IBLANK array); every guess is checked against the file's size
before anything is read, so a header cannot make the reader allocate more
than the file holds. The grid becomes a structured `RawGrid` and goes the
way of every reader (`bivar.io.grid.grid_to_mesh`: 6 tets per cell).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.errors import MeshError
from ..core.mesh import TetMesh
from .grid import RawGrid, grid_to_mesh
from .inputs import read_mesh_bytes

#: Names `read_plot3d` offers; "Momentum" also takes ":k" or ":magnitude".
PLOT3D_SCALARS = ("Density", "Momentum", "MomentumMagnitude", "StagnationEnergy", "Pressure",
                  "VelocityMagnitude")


def _ints(buf: bytes, dtype, offset: int, count: int):
    if offset < 0 or offset + 4 * count > len(buf):
        return None
    return np.frombuffer(buf, dtype=dtype, count=count, offset=offset)


def _plot3d_headers(buf: bytes):
    """Every plausible reading of a PLOT3D header.

    Yields (endian, markers, dims, offset of the first data byte).
    `markers` means Fortran unformatted records (a 4-byte length before and
    after each record); `multi` files start with a block count, which must
    be 1 here.
    """
    for endian in "><":
        i4 = np.dtype(endian + "i4")
        for markers in (False, True):
            for multi in (False, True):
                pos = 0
                ok = True
                if multi:
                    if markers:
                        head = _ints(buf, i4, pos, 3)
                        ok = head is not None and head[0] == 4 and head[2] == 4 and head[1] == 1
                        pos += 12
                    else:
                        head = _ints(buf, i4, pos, 1)
                        ok = head is not None and head[0] == 1
                        pos += 4
                if not ok:
                    continue
                if markers:
                    rec = _ints(buf, i4, pos, 5)
                    if rec is None or rec[0] != 12 or rec[4] != 12:
                        continue
                    dims, pos = tuple(int(x) for x in rec[1:4]), pos + 20
                else:
                    rec = _ints(buf, i4, pos, 3)
                    if rec is None:
                        continue
                    dims, pos = tuple(int(x) for x in rec), pos + 12
                if min(dims) < 1 or np.prod(dims, dtype=np.float64) * 12 > len(buf):
                    continue
                yield endian, markers, dims, pos


def _record_ok(buf: bytes, endian: str, pos: int, length: int) -> bool:
    """Fortran record markers `length` at `pos` and after the payload."""
    i4 = np.dtype(endian + "i4")
    a = _ints(buf, i4, pos, 1)
    b = _ints(buf, i4, pos + 4 + length, 1)
    return a is not None and b is not None and a[0] == length and b[0] == length


def _read_bytes(path: Path, what: str) -> bytes:
    buf = read_mesh_bytes(path, f"PLOT3D {what} file")
    if len(buf) < 12:
        raise MeshError(f"{path}: PLOT3D {what} file is too short ({len(buf)} bytes) to hold a header")
    return buf


_TRIED = ("big/little endian, with/without Fortran record markers, with/without a block count, "
          "float32/float64")


def _parse_plot3d_grid(path: Path):
    buf = _read_bytes(path, "grid")
    best = None
    for endian, markers, dims, pos in _plot3d_headers(buf):
        npts = int(np.prod(dims))
        for fsize in (4, 8):
            for iblank in (False, True):
                need = 3 * npts * fsize + (4 * npts if iblank else 0)
                start = pos + 4 if markers else pos
                end = start + need + (4 if markers else 0)
                if end > len(buf) or (markers and not _record_ok(buf, endian, pos, need)):
                    continue
                trailing = len(buf) - end
                if trailing >= 4 * npts:
                    continue  # a whole array left over: not this layout (a q file, say)
                key = (trailing, fsize != 4, iblank)
                if best is None or key < best[0]:
                    best = (key, endian, markers, dims, start, fsize, iblank, trailing)
    if best is None:
        raise MeshError(f"{path}: not a whole-grid binary PLOT3D grid of one 3D block "
                        f"({len(buf)} bytes; tried {_TRIED})")
    _, endian, markers, dims, start, fsize, iblank, trailing = best
    npts = int(np.prod(dims))
    xyz = np.frombuffer(buf, dtype=np.dtype(f"{endian}f{fsize}"), count=3 * npts, offset=start)
    points = xyz.reshape(3, npts).T.astype(np.float64)  # x, y, z blocks, each i fastest
    layout = dict(endian="big" if endian == ">" else "little", markers=markers, dims=dims,
                  precision=f"float{8 * fsize}", iblank=iblank, trailing=trailing)
    return points, layout


def _parse_plot3d_q(path: Path, dims, grid_layout):
    buf = _read_bytes(path, "solution (q)")
    best = None
    npts = int(np.prod(dims))
    want_endian = ">" if grid_layout["endian"] == "big" else "<"
    want_fsize = 8 if grid_layout["precision"] == "float64" else 4
    found_dims = set()
    for endian, markers, qdims, pos in _plot3d_headers(buf):
        found_dims.add(qdims)
        if qdims != tuple(dims):
            continue
        for fsize in (4, 8):
            head_len, body_len = 4 * fsize, 5 * npts * fsize
            if markers:
                if not (_record_ok(buf, endian, pos, head_len)
                        and _record_ok(buf, endian, pos + head_len + 8, body_len)):
                    continue
                head_at, body_at = pos + 4, pos + head_len + 12
                end = body_at + body_len + 4
            else:
                head_at, body_at = pos, pos + head_len
                end = body_at + body_len
            if end > len(buf):
                continue
            trailing = len(buf) - end
            if trailing >= 4 * npts:
                continue  # a whole array left over: not this layout
            key = (trailing, endian != want_endian, fsize != want_fsize)
            if best is None or key < best[0]:
                best = (key, endian, fsize, head_at, body_at, trailing)
    if best is None:
        if found_dims and tuple(dims) not in found_dims:
            raise MeshError(f"{path}: PLOT3D solution dims {sorted(found_dims)[0]} do not match "
                            f"the grid's {tuple(dims)}")
        raise MeshError(f"{path}: not a whole-grid binary PLOT3D solution (q) file for a "
                        f"{dims} grid with 5 variables ({len(buf)} bytes; tried {_TRIED})")
    _, endian, fsize, head_at, body_at, trailing = best
    ftype = np.dtype(f"{endian}f{fsize}")
    head = np.frombuffer(buf, dtype=ftype, count=4, offset=head_at).astype(np.float64)
    q = np.frombuffer(buf, dtype=ftype, count=5 * npts, offset=body_at).reshape(5, npts)
    return q.astype(np.float64), head, trailing


def _plot3d_arrays(q: np.ndarray, gamma: float) -> dict:
    """The named point arrays derived from the 5 Q variables (n each)."""
    rho, mom, energy = q[0], q[1:4].T, q[4]
    with np.errstate(divide="ignore", invalid="ignore"):
        mom2 = np.einsum("ij,ij->i", mom, mom)
        return {
            "Density": rho,
            "Momentum": mom,
            "MomentumMagnitude": np.sqrt(mom2),
            "StagnationEnergy": energy,
            # Ideal gas: p = (gamma - 1) (E - |m|^2 / (2 rho)) (VTK's function 110).
            "Pressure": (gamma - 1.0) * (energy - 0.5 * mom2 / rho),
            "VelocityMagnitude": np.sqrt(mom2) / np.abs(rho),
        }


def read_plot3d(xyz, q, *, scalar: str = "Density", gmag: str | None = None,
                drop_nonfinite: bool = False, gamma: float = 1.4) -> TetMesh:
    """Read a PLOT3D structured grid and its Q solution as a tetrahedral mesh.

    Whole-grid binary files of one 3D block are supported. The layout is
    detected from the file sizes and header: byte order, float32 or float64,
    Fortran record markers or none, an optional leading block count of 1, an
    optional IBLANK array in the grid (read past, not applied). Trailing
    bytes after the data are ignored and noted, as long as they are fewer
    than one float32 array (``4 nx ny nz`` bytes); more than that means the
    layout is not the one guessed (a solution file given as the grid, say). Each hexahedral cell is
    split into 6 tetrahedra by `freudenthal_structured`.

    Parameters
    ----------
    xyz : str or path-like
        Grid file: dims ``(nx, ny, nz)`` then x, y, z, each i fastest.
    q : str or path-like
        Solution file: the same dims, 4 reals (free-stream Mach, angle of
        attack, Reynolds number, time), then 5 variables: density, 3
        momentum components, stagnation energy per unit volume.
    scalar : str
        One of Density, MomentumMagnitude, StagnationEnergy, Pressure,
        VelocityMagnitude, or "Momentum:k" (k = 0, 1, 2).
    gmag : str, optional
        One of the same names, used as ``g`` instead of ``|grad_v|``.
    drop_nonfinite : bool
        Drop cells touching NaN/inf values instead of failing.
    gamma : float
        Ratio of specific heats for Pressure.

    Returns
    -------
    TetMesh
        ``6 (nx-1)(ny-1)(nz-1)`` tets; points numbered ``i + nx (j + ny k)``.
    """
    xyz, q = Path(xyz), Path(q)
    points, layout = _parse_plot3d_grid(xyz)
    dims = layout["dims"]
    if min(dims) < 2:
        raise MeshError(f"{xyz}: PLOT3D grid dims {dims} have no 3D cell (each must be >= 2)")
    qvals, head, trailing = _parse_plot3d_q(q, dims, layout)
    notes = [f"read PLOT3D {xyz.name} + {q.name}: {dims[0]} x {dims[1]} x {dims[2]} points, "
             f"{layout['endian']}-endian {layout['precision']}, "
             f"{'with' if layout['markers'] else 'no'} record markers",
             f"free stream: Mach {head[0]:g}, alpha {head[1]:g}, Re {head[2]:g}, time {head[3]:g}"]
    if layout["iblank"]:
        notes.append(f"{xyz.name}: IBLANK array present and ignored")
    if layout["trailing"]:
        notes.append(f"{xyz.name}: {layout['trailing']} trailing bytes ignored")
    if trailing:
        notes.append(f"{q.name}: {trailing} trailing bytes ignored")
    grid = RawGrid(points, point_arrays=_plot3d_arrays(qvals, gamma), notes=notes, dims=dims)
    return grid_to_mesh(grid, scalar=scalar, gmag=gmag, drop_nonfinite=drop_nonfinite,
                        source=f"{xyz} + {q.name}")
