"""``bivar convert IN OUT.vtu``: any mesh file bivar or VTK reads, as a .vtu the Blender add-on reads.

Blender has no VTK, so files only VTK reads (Exodus, Gmsh .msh, multi-block
.vtm, LZ4-compressed .vtu, ...) are refused there with this command in the
message. It reads IN as the command line does (`bivar.io.readers.read_grid`:
bivar's own reader, else VTK in a child process) and writes every cell and
numeric array to OUT (`bivar.io.write_vtu`). OUT is checked before IN is read and
written whole or not at all (`bivar.io.output`): it may not be IN, by any name or link.
"""
from __future__ import annotations

from pathlib import Path

from ..core.errors import MeshError
from .output import check_output
from .write_vtu import write_vtu


def _summary(target, grid) -> str:
    return (f"wrote {target}: {grid.n_points} points, {grid.n_cells} cells, "
            f"{len(grid.point_arrays)} point and {len(grid.cell_arrays)} cell arrays")


def convert_to_vtu(source, target, *, blocks=None) -> str:
    """Read `source` in any format `bivar.io.readers.read_grid` takes and write it as .vtu `target`.

    Returns a one-line summary of what was written.
    """
    from .readers import read_grid
    target = Path(target)
    check_output(target, suffixes=(".vtu",), inputs={"the source": source})   # before the (slow) read
    grid = read_grid(source, blocks=blocks)
    write_vtu(grid, target)
    return _summary(target, grid)


def series_pvd_path(target: Path) -> Path:
    """The .pvd written beside the steps ``out_####.vtu``: ``out.pvd``."""
    stem = target.name.split("#")[0].rstrip("_-.") or "series"
    return target.with_name(stem + ".pvd")


def convert_series(source, target, *, steps=None, blocks=None, grids=None) -> list:
    """Write steps of the time series `source` (all by default) to `target`, a name with a run of ``#``.

    Step k goes to `target` with k in place of the ``#`` run (``out_####.vtu``
    -> ``out_0003.vtu``), and a .pvd beside them (`series_pvd_path`) lists
    each file with its time, relative to the .pvd, so the converted series
    reads back as the original. Every output is checked before the first
    step is read. `grids` is `bivar.io.series.series_grids`' answer when the
    caller has it already. Returns one line per file written.
    """
    from .output import NUMBER_RUN, frame_path, write_output
    from .readers import read_grid
    from .series import series_grids
    target = Path(target)
    times, _labels, load = grids or series_grids(source, blocks=blocks, read_grid=read_grid)
    steps = list(range(len(times))) if steps is None else list(steps)
    if len(steps) > 1 and not NUMBER_RUN.search(target.name):
        raise MeshError(f"{target}: {len(steps)} steps go to one file each: put a run of # in the name for the "
                        "step number, e.g. out_####.vtu")
    pvd = series_pvd_path(target)
    outputs = [frame_path(target, k) for k in steps]
    for path in outputs:
        check_output(path, suffixes=(".vtu",), inputs={"the source": source})
    if len(steps) > 1:
        check_output(pvd, suffixes=(".pvd",), inputs={"the source": source})
    lines = []
    for k, path in zip(steps, outputs):
        grid = load(k)
        write_vtu(grid, path)
        lines.append(_summary(path, grid) + f" (step {k}, t = {times[k]:g})")
    if len(steps) > 1:
        rows = "".join(f'    <DataSet timestep="{times[k]!r}" part="0" file="{path.name}"/>\n'
                       for k, path in zip(steps, outputs))
        write_output(pvd, '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n  <Collection>\n'
                     f"{rows}  </Collection>\n</VTKFile>\n", option="the series' .pvd")
        lines.append(f"wrote {pvd}: {len(steps)} steps")
    return lines


def cmd_convert(args) -> int:
    from ..series_cli import blocks_option, chosen_step, input_series, is_series_source

    blocks = blocks_option(args)
    if not is_series_source(args.source):
        args.mesh = args.source
        input_series(args)   # --step / --time on one file: one line naming the problem
        print(convert_to_vtu(args.source, args.target, blocks=blocks))
        return 0
    from ..core.series import TimeSeries
    from .readers import read_grid
    from .series import series_grids
    grids = series_grids(args.source, blocks=blocks, read_grid=read_grid)
    step = chosen_step(args, TimeSeries(grids[0], grids[2], source=args.source))
    for line in convert_series(args.source, args.target, steps=None if step is None else [step], blocks=blocks,
                               grids=grids):
        print(line)
    return 0


def add_convert_parser(commands) -> None:
    """Register ``convert`` on the `bivar` command line's sub-command parsers."""
    convert = commands.add_parser("convert", help="rewrite any mesh file bivar or VTK reads as a .vtu "
                                                  "(what the Blender add-on reads)")
    convert.add_argument("source", help="mesh file (.exo, .e, .msh, .vtm, .vtu, .vtk, ...)")
    convert.add_argument("target", help="the .vtu file to write; for every step of a time series a name with a "
                                        "run of # for the step number (out_####.vtu), and out.pvd beside them")
    convert.add_argument("--step", metavar="K", help="time series: write step K only (counted from 0)")
    convert.add_argument("--time", metavar="T", help="time series: write the step nearest to time T only")
    convert.add_argument("--blocks", metavar="NAMES", help="multi-block (.vtm): the blocks to write, by name or "
                                                           "shell pattern, comma-separated")
    convert.set_defaults(run=cmd_convert)
