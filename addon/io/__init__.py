"""Mesh files in, `TetMesh` out.

`readers.read_mesh` (command line, Python API) and `native.read_native`
(Blender) read the formats bivar parses itself with numpy alone
(`xml_vtk`, `legacy_vtk`, `plot3d`), through `grid.grid_to_mesh`; other
formats go to VTK in a child process (`foreign`). `convert` / `write_vtu`
make a .vtu of any readable file.
"""
