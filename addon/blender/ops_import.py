"""File > Import > Tetrahedral Mesh: read a mesh with numpy, make one volume object.

The file is read and checked completely (`bivar.io.native.read_native`)
before anything is added to the scene (`bivar.blender.volumes.create_volume_object`); a failure is reported in Blender's
UI and leaves the file as it was. The new object's mesh is the boundary
surface (the proxy users select and transform); the tetrahedral data is
stored inside it (`storage`), so a saved .blend needs no source file.
"""
import os
import time

import bpy
from bpy.props import BoolProperty, StringProperty
from bpy_extras.io_utils import ImportHelper

_scan_cache = {}  # (path, mtime, size) -> list of (name, description) or error text
_SCAN_LIMIT = 64 * 2 ** 20  # larger files are not scanned while the file browser redraws


def _arrays_for(path: str):
    try:
        st = os.stat(path)
    except OSError:
        return None
    if not os.path.isfile(path) or st.st_size > _SCAN_LIMIT:
        return None
    key = (path, st.st_mtime_ns, st.st_size)
    if key not in _scan_cache:
        from ..io.native import scan_arrays
        try:
            _scan_cache[key] = scan_arrays(path)
        except Exception as exc:
            _scan_cache[key] = str(exc)
        if len(_scan_cache) > 16:
            _scan_cache.pop(next(iter(_scan_cache)))
    return _scan_cache[key]


#: Words of the reader's notes that mean the data was changed or partly left out.
_WARNING_WORDS = ("degenerate", "averaged", "dropped", "ignored", "reduced")


def note_level(note: str) -> str:
    """The report type of one of the reader's notes: WARNING where data was changed or left out.

    Splitting cells into tetrahedra, the file's format and the arrays chosen
    are INFO; degenerate cells, cell data averaged to points, dropped cells
    and ignored parts of the file are WARNING ("0 of n ... degenerate" is INFO).
    """
    if note.startswith("0 of ") or not any(word in note for word in _WARNING_WORDS):
        return "INFO"
    return "WARNING"


class BIVAR_OT_import_tets(bpy.types.Operator, ImportHelper):
    """Import a tetrahedral (unstructured) mesh as a bivar volume object"""

    bl_idname = "import_mesh.bivar_tets"
    bl_label = "Import Tetrahedral Mesh"
    bl_options = {"REGISTER", "UNDO"}

    filename_ext = ".vtu"
    filter_glob: StringProperty(default="*.vtu;*.vts;*.vtr;*.vti;*.vtk;*.pvtu;*.pvts;*.vtm;*.pvd;*.bin;*.xyz;*.x;"
                                        "*.g;*.grd;*.p3d", options={"HIDDEN"})
    scalar: StringProperty(name="Scalar", default="",
                           description="Array to use as s (\"Name\", \"Name:k\" or \"Name:magnitude\"); "
                                       "empty: the file's active scalars (PLOT3D: Density)")
    gmag: StringProperty(name="Gradient Magnitude", default="",
                         description="Array to use as g; empty: the magnitude of the per-vertex gradient")
    q_filepath: StringProperty(name="PLOT3D Solution", default="", subtype="FILE_PATH",
                               description="PLOT3D q file for a grid file; empty: guessed from the "
                                           "grid's name (bluntfinxyz.bin -> bluntfinq.bin)")
    drop_nonfinite: BoolProperty(name="Drop Non-finite", default=False,
                                 description="Drop cells touching NaN / inf values instead of failing")
    new_tree: BoolProperty(name="New Transfer Function", default=True,
                           description="Give the object a starter transfer-function node tree")
    sequence: BoolProperty(name="Numbered Sequence", default=False,
                           description="Read every file numbered like this one (flow_0000.vtu, flow_0001.vtu, ...) "
                                       "as the steps of one time series (a .pvd is one always)")

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "scalar")
        layout.prop(self, "gmag")
        layout.prop(self, "q_filepath")
        layout.prop(self, "drop_nonfinite")
        layout.prop(self, "new_tree")
        layout.prop(self, "sequence")
        arrays = _arrays_for(self.filepath)
        box = layout.box()
        if isinstance(arrays, str):
            box.label(text="Cannot read this file:", icon="ERROR")
            box.label(text=arrays[-120:])
        elif arrays:
            box.label(text="Arrays in this file:")
            col = box.column(align=True)
            for name, description in arrays[:40]:
                col.label(text=f"{name}  ({description})")

    def check(self, context):
        return True

    def execute(self, context):
        from ..core.errors import BivarError
        from ..io.native import read_native
        wm = context.window_manager
        start = time.perf_counter()
        wm.progress_begin(0, 100)
        if self.sequence or self.filepath.lower().endswith(".pvd"):
            try:
                return self._import_series(context, start)
            finally:
                wm.progress_end()
        try:
            try:
                mesh = read_native(self.filepath, scalar=self.scalar or None, gmag=self.gmag or None,
                                   q=self.q_filepath or None, drop_nonfinite=self.drop_nonfinite,
                                   progress=lambda f: wm.progress_update(int(80 * f)))
            except BivarError as exc:
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
            except (OSError, MemoryError) as exc:
                self.report({"ERROR"}, f"{self.filepath}: {exc}")
                return {"CANCELLED"}
            wm.progress_update(85)
            name = os.path.splitext(os.path.basename(self.filepath))[0] or "bivar volume"
            from .volumes import create_volume_object
            try:
                obj = create_volume_object(context, mesh, name, source=self.filepath,
                                           new_tree=self.new_tree)
            except Exception as exc:
                self.report({"ERROR"}, f"could not create the volume object: {exc}")
                return {"CANCELLED"}
            wm.progress_update(90)
            from . import histogram, viewport, volumes
            histogram.update(obj)
            wm.progress_update(93)
            volumes.prepare_now(obj)
            viewport.prepare_first_draw([obj])
        finally:
            wm.progress_end()
        self.report({"INFO"}, f"{obj.name}: {mesh.n_points} points, {mesh.n_tets} tetrahedra "
                              f"({mesh.n_degenerate} degenerate), s = {mesh.scalar_name!r}, "
                              f"{time.perf_counter() - start:.2f} s")
        for note in mesh.notes:  # after the summary: the status bar shows the last report
            self.report({note_level(note)}, f"{obj.name}: {note}")
        return {"FINISHED"}


    def _import_series(self, context, start):
        """A .pvd or numbered sequence as one time-series object (`bivar.blender.series`)."""
        from ..core.errors import BivarError
        from . import histogram, series
        try:
            path = self.filepath if self.filepath.lower().endswith(".pvd") else \
                series.sequence_pattern(self.filepath)
            obj, steps = series.import_series(context, path, scalar=self.scalar or None, gmag=self.gmag or None,
                                              drop_nonfinite=self.drop_nonfinite, new_tree=self.new_tree)
        except (BivarError, OSError, MemoryError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        histogram.update(obj)
        ranges = steps.ranges
        self.report({"INFO"}, f"{obj.name}: {steps.n_steps} steps (t = {steps.times[0]:g} .. {steps.times[-1]:g}), "
                              f"s over all steps [{ranges.s[0]:.6g}, {ranges.s[1]:.6g}], "
                              f"{time.perf_counter() - start:.2f} s")
        return {"FINISHED"}


def menu_import(self, context):
    self.layout.operator(BIVAR_OT_import_tets.bl_idname, text="Tetrahedral Mesh (bivar)")


classes = (BIVAR_OT_import_tets,)


def register():
    bpy.types.TOPBAR_MT_file_import.append(menu_import)


def unregister():
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    _scan_cache.clear()
