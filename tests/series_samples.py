"""Small time series made by the tests (nothing in git; from series_samples import ... in any test folder): an analytic field on a tetrahedral box.

Step t holds ``s = (1 + t) x + y - z / 2`` on the points of a box split into
tetrahedra: a linear field, so every cell's gradient is exactly
``(1 + t, 1, -1/2)`` and ``g = sqrt((1 + t)^2 + 1.25)`` everywhere, and the
ranges of s over the box are known in closed form (`s_range`).

Writers: one .vtu per step (`bivar.io.write_vtu`), a .pvd over them, the
same steps cut into .pvtu pieces (points on the cuts written by both pieces,
optionally a ghost layer marked by vtkGhostType), structured .vts / .pvts
pieces, and a .vtm multi-block.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from bivar.core.tetrahedralize import freudenthal_structured
from bivar.io.grid import RawGrid
from bivar.io.write_vtu import write_vtu

VTK_TETRA = 10
DIMS = (5, 4, 3)
SIZE = (2.0, 1.5, 1.0)
TIMES = (0.0, 0.5, 1.25)


def box_points(dims=DIMS, size=SIZE) -> np.ndarray:
    axes = [np.linspace(0.0, size[a], dims[a]) for a in range(3)]
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    return np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)


def field(points: np.ndarray, t: float) -> np.ndarray:
    return (1.0 + t) * points[:, 0] + points[:, 1] - 0.5 * points[:, 2]


def s_range(t: float, size=SIZE) -> tuple:
    """The exact (min, max) of `field` over the box at time t."""
    return (-0.5 * size[2], (1.0 + t) * size[0] + size[1])


def g_value(t: float) -> float:
    return float(np.sqrt((1.0 + t) ** 2 + 1.25))


def tet_grid(t: float, dims=DIMS) -> RawGrid:
    points = box_points(dims)
    tets = freudenthal_structured(dims)
    return RawGrid(points, np.full(len(tets), VTK_TETRA, np.int64), 4 * np.arange(len(tets) + 1, dtype=np.int64),
                   tets.ravel().astype(np.int64), {"s": field(points, t), "t": np.full(len(points), t)},
                   {"cell_id": np.arange(len(tets), dtype=np.int32)}, "s")


def write_steps(folder: Path, times=TIMES, name="flow_{:04d}.vtu") -> list:
    """One .vtu per step; the paths."""
    paths = []
    for k, t in enumerate(times):
        path = folder / name.format(k)
        write_vtu(tet_grid(t), path)
        paths.append(path)
    return paths


def pvd_text(entries) -> str:
    """A .pvd of ``(time, file)`` or ``(time, part, file)`` entries."""
    rows = []
    for entry in entries:
        if len(entry) == 2:
            rows.append(f'  <DataSet timestep="{entry[0]}" part="0" file="{entry[1]}"/>')
        else:
            rows.append(f'  <DataSet timestep="{entry[0]}" part="{entry[1]}" file="{entry[2]}"/>')
    return ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n<Collection>\n'
            + "\n".join(rows) + "\n</Collection>\n</VTKFile>\n")


def write_pvd(folder: Path, times=TIMES, name="series.pvd") -> Path:
    files = write_steps(folder, times)
    path = folder / name
    path.write_text(pvd_text([(t, f.name) for t, f in zip(times, files)]))
    return path


def piece_grids(grid: RawGrid, n_pieces: int, ghost: bool = False) -> list:
    """`grid` cut into `n_pieces` by the cells' centroid x, each piece with its own points (shared ones twice).

    With `ghost`, each piece also holds the cells of the others that touch it,
    marked DUPLICATECELL in vtkGhostType.
    """
    tets = grid.conn.reshape(-1, 4)
    centre = grid.points[tets].mean(axis=1)[:, 0]
    cuts = np.quantile(centre, np.linspace(0, 1, n_pieces + 1)[1:-1])
    owner = np.searchsorted(cuts, centre)
    out = []
    for k in range(n_pieces):
        own = owner == k
        cells = own.copy()
        if ghost:
            touched = np.zeros(len(grid.points), bool)
            touched[tets[own].ravel()] = True
            cells |= touched[tets].any(axis=1)
        ids = np.flatnonzero(cells)
        used, local = np.unique(tets[ids].ravel(), return_inverse=True)
        arrays = {name: np.asarray(v)[used] for name, v in grid.point_arrays.items()}
        cell_arrays = {name: np.asarray(v)[ids] for name, v in grid.cell_arrays.items()}
        if ghost:
            cell_arrays["vtkGhostType"] = np.where(own[ids], 0, 1).astype(np.uint8)
        out.append(RawGrid(grid.points[used], np.full(len(ids), VTK_TETRA, np.int64),
                           4 * np.arange(len(ids) + 1, dtype=np.int64), local.astype(np.int64), arrays,
                           cell_arrays, grid.active))
    return out


def pvtu_text(sources) -> str:
    pieces = "\n".join(f'  <Piece Source="{s}"/>' for s in sources)
    return ('<?xml version="1.0"?>\n<VTKFile type="PUnstructuredGrid" version="0.1">\n'
            '<PUnstructuredGrid GhostLevel="0">\n<PPointData Scalars="s"><PDataArray type="Float64" Name="s"/>'
            '</PPointData>\n<PPoints><PDataArray type="Float64" NumberOfComponents="3"/></PPoints>\n'
            + pieces + "\n</PUnstructuredGrid>\n</VTKFile>\n")


def write_pvtu(folder: Path, t: float, n_pieces: int = 3, ghost: bool = False, stem: str = "parts") -> Path:
    (folder / stem).mkdir(exist_ok=True)
    sources = []
    for k, piece in enumerate(piece_grids(tet_grid(t), n_pieces, ghost)):
        source = f"{stem}/{stem}_{k}.vtu"
        write_vtu(piece, folder / source)
        sources.append(source)
    path = folder / f"{stem}.pvtu"
    path.write_text(pvtu_text(sources))
    return path


def _ascii(values) -> str:
    return " ".join(repr(float(v)) for v in np.asarray(values).ravel())


def vts_text(points: np.ndarray, extent, s: np.ndarray, whole=None) -> str:
    e = " ".join(str(v) for v in extent)
    w = e if whole is None else " ".join(str(v) for v in whole)
    return (f'<?xml version="1.0"?>\n<VTKFile type="StructuredGrid" version="0.1">\n<StructuredGrid WholeExtent="{w}">\n'
            f'<Piece Extent="{e}">\n<PointData Scalars="s"><DataArray type="Float64" Name="s" format="ascii">'
            f'{_ascii(s)}</DataArray></PointData>\n<Points><DataArray type="Float64" NumberOfComponents="3" '
            f'format="ascii">{_ascii(points)}</DataArray></Points>\n</Piece>\n</StructuredGrid>\n</VTKFile>\n')


def write_pvts(folder: Path, t: float, dims=DIMS, cut: int = 2) -> tuple:
    """The box as one .vts and as a .pvts of two pieces sharing the layer i = `cut`; both paths."""
    points = box_points(dims).reshape(dims[2], dims[1], dims[0], 3)
    whole = (0, dims[0] - 1, 0, dims[1] - 1, 0, dims[2] - 1)
    single = folder / "box.vts"
    single.write_text(vts_text(points.reshape(-1, 3), whole, field(points.reshape(-1, 3), t)))
    rows = []
    for k, (i0, i1) in enumerate(((0, cut), (cut, dims[0] - 1))):
        part = points[:, :, i0:i1 + 1].reshape(-1, 3)
        extent = (i0, i1, 0, dims[1] - 1, 0, dims[2] - 1)
        (folder / f"box_{k}.vts").write_text(vts_text(part, extent, field(part, t)))
        rows.append(f'  <Piece Extent="{" ".join(map(str, extent))}" Source="box_{k}.vts"/>')
    path = folder / "box.pvts"
    path.write_text('<?xml version="1.0"?>\n<VTKFile type="PStructuredGrid" version="0.1">\n'
                    f'<PStructuredGrid WholeExtent="{" ".join(map(str, whole))}" GhostLevel="0">\n'
                    '<PPointData Scalars="s"><PDataArray type="Float64" Name="s"/></PPointData>\n'
                    '<PPoints><PDataArray type="Float64" NumberOfComponents="3"/></PPoints>\n'
                    + "\n".join(rows) + "\n</PStructuredGrid>\n</VTKFile>\n")
    return single, path


def vtm_text(blocks) -> str:
    """A .vtm of ``(block name, [(dataset name, file)])``."""
    body = []
    for k, (name, datasets) in enumerate(blocks):
        body.append(f'  <Block index="{k}" name="{name}">')
        body += [f'    <DataSet index="{j}" name="{dname}" file="{f}"/>' for j, (dname, f) in enumerate(datasets)]
        body.append("  </Block>")
    return ('<?xml version="1.0"?>\n<VTKFile type="vtkMultiBlockDataSet" version="1.0">\n<vtkMultiBlockDataSet>\n'
            + "\n".join(body) + "\n</vtkMultiBlockDataSet>\n</VTKFile>\n")


def write_exodus(path: Path, times=TIMES) -> Path:
    """The series as one Exodus II file with a time step per time (VTK's writer, fed by a timed source)."""
    import pyvista as pv
    from vtkmodules.util.vtkAlgorithm import VTKPythonAlgorithmBase
    from vtkmodules.vtkCommonDataModel import vtkUnstructuredGrid
    from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as pipeline
    from vtkmodules.vtkIOExodus import vtkExodusIIWriter

    grid = tet_grid(0.0)
    cells = np.concatenate([np.full((len(grid.types), 1), 4), grid.conn.reshape(-1, 4)], axis=1).ravel()
    base = pv.UnstructuredGrid(cells, np.full(len(grid.types), VTK_TETRA, np.uint8), grid.points)

    class TimedSource(VTKPythonAlgorithmBase):
        def __init__(self):
            super().__init__(nInputPorts=0, nOutputPorts=1, outputType="vtkUnstructuredGrid")

        def RequestInformation(self, request, inputs, outputs):
            info = outputs.GetInformationObject(0)
            info.Set(pipeline.TIME_STEPS(), list(times), len(times))
            info.Set(pipeline.TIME_RANGE(), [times[0], times[-1]], 2)
            return 1

        def RequestData(self, request, inputs, outputs):
            info = outputs.GetInformationObject(0)
            t = info.Get(pipeline.UPDATE_TIME_STEP()) if info.Has(pipeline.UPDATE_TIME_STEP()) else times[0]
            step = base.copy()
            step.point_data["s"] = field(np.asarray(step.points), t)
            step.cell_data["ObjectId"] = np.ones(step.n_cells, np.int32)
            vtkUnstructuredGrid.GetData(outputs).ShallowCopy(step)
            return 1

    source = TimedSource()   # kept alive while the writer pulls from it
    writer = vtkExodusIIWriter()
    writer.SetFileName(str(path))
    writer.SetInputConnection(source.GetOutputPort())
    writer.WriteAllTimeStepsOn()
    writer.Write()
    return path
