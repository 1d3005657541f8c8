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

from .output import check_output
from .write_vtu import write_vtu


def convert_to_vtu(source, target) -> str:
    """Read `source` in any format `bivar.io.readers.read_grid` takes and write it as .vtu `target`.

    Returns a one-line summary of what was written.
    """
    from .readers import read_grid
    target = Path(target)
    check_output(target, suffixes=(".vtu",), inputs={"the source": source})   # before the (slow) read
    grid = read_grid(source)
    write_vtu(grid, target)
    return (f"wrote {target}: {grid.n_points} points, {grid.n_cells} cells, "
            f"{len(grid.point_arrays)} point and {len(grid.cell_arrays)} cell arrays")


def cmd_convert(args) -> int:
    print(convert_to_vtu(args.source, args.target))
    return 0


def add_convert_parser(commands) -> None:
    """Register ``convert`` on the `bivar` command line's sub-command parsers."""
    convert = commands.add_parser("convert", help="rewrite any mesh file bivar or VTK reads as a .vtu "
                                                  "(what the Blender add-on reads)")
    convert.add_argument("source", help="mesh file (.exo, .e, .msh, .vtm, .vtu, .vtk, ...)")
    convert.add_argument("target", help="the .vtu file to write")
    convert.set_defaults(run=cmd_convert)
