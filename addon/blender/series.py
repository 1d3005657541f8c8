"""Time-series volumes: one object whose step follows the scene frame, and the scalar chosen again after import.

A series (a .pvd, or a numbered sequence such as ``flow_0000.vtu`` ...) is
imported as one volume object. Its mesh stores the step on show like any
volume (`storage`), so the engine, the viewport and a .blend opened without
the files draw it as they draw any volume; ``Mesh.bivar_series``
(`BivarSeriesSettings`) says where the steps come from:

- the source (a ``//``-relative path once the .blend is saved: `on_save`
  rewrites it for the file's new folder), the scalar and the gradient
  source, the step times and the s and g ranges over all steps (read once
  at import and stored, so reopening the file reads no step);
- the frame that shows step 0 (``frame_offset``) and the steps per frame
  (``speed``): frame f shows step ``floor((f - frame_offset) * speed)``,
  held at the first and last step outside the series.

`sync_scene` (on ``frame_change_post``, which F12 animations and
``blender -b file.blend -a`` run before each frame, and after edits of these
settings) shows the step a frame needs. A step is read through
`bivar.io.series` (numpy only) and prepared for drawing (the frame planner's
cell table, `bivar.io.series.prepare_for_rendering`: the geometry of the
last step reused when the cells are the same), and the last few steps stay
in memory (`bivar.core.series.TimeSeries`). Showing a step held in memory
stores it and hands its cells to the volume's pass; the proxy surface is
rebuilt only when the cells move.

In Blender's interface a step not in memory is loaded on a worker thread
(`background_loading`): the viewport keeps drawing the last step and says
which one is loading (`loading_text`), and a timer on the main thread shows
the step once it is ready (`poll_loads`), if the frame still wants it; the
step after it is then loaded ahead. Renders never show a wrong step: in
background mode (``blender -b ... -a``) and between ``render_init`` and the
render's end every step is loaded before its frame draws, and
``render_pre`` waits for the step of the frame being rendered (F12 while a
step loads).

`BIVAR_OT_pack_series` stores every step in the .blend (its size shown in
the panel), so the file needs no source files; unpacking reads them again.

`BIVAR_OT_change_scalar` reads a volume's source again with another scalar
or gradient source, for a single mesh or a series (the ranges over all
steps are read again), and updates the histogram.
"""
from __future__ import annotations

import json
import math
import os
import threading

import bpy
import numpy as np
from bpy.app.handlers import persistent
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

RANGE_ITEMS = (("global", "Global", "Every step's values as they are: one transfer function means the same at "
                                    "every step"),
               ("per-step", "Per Step", "Each step's s and g ranges mapped onto the ranges over all steps"))

_series = {}   # (mesh session_uid, source, scalar, gmag, drop) -> TimeSeries
_MAX_SERIES = 8
_errors = {}   # mesh name -> the last error of loading a step (reported once)

#: Load a step not in memory on a worker thread while the viewport draws the last one. None: on in
#: Blender's interface, off in background mode (``blender -b``), where every frame waits for its step.
#: Renders always wait for their step.
background_loading = None
#: Seconds between the main thread's looks at the loads under way.
POLL_SECONDS = 0.05
_rendering = False   # between render_init and the render's end: every step is loaded before its frame
_jobs = {}           # object name -> (step, ranges) loading on a worker thread (one at a time per object)
_finished = {}       # object name -> (step, ranges, error or None), written by the workers
_jobs_lock = threading.Lock()


class BivarSeriesSettings(bpy.types.PropertyGroup):
    """Where a time-series volume's steps come from, and which step a frame shows."""

    is_series: BoolProperty(name="Time Series", default=False)
    source: StringProperty(name="Series", subtype="FILE_PATH",
                           description="The .pvd or the numbered file pattern the steps are read from "
                                       "('//' relative to the .blend once it is saved)")
    scalar: StringProperty(name="Scalar", description="Array used as s at every step")
    gmag: StringProperty(name="Gradient Magnitude", description="Array used as g (empty: |grad s|)")
    drop_nonfinite: BoolProperty(name="Drop Non-finite", default=False)
    n_steps: IntProperty(name="Steps", default=0)
    step: IntProperty(name="Step Shown", default=-1, description="The step the mesh holds now")
    frame_offset: IntProperty(name="Frame Offset", default=1, description="The frame that shows step 0")
    speed: FloatProperty(name="Steps per Frame", default=1.0, min=1e-4, soft_max=16.0,
                         description="Steps advanced per frame (0.5: each step held for two frames)")
    ranges: EnumProperty(name="Ranges", items=RANGE_ITEMS, default="global")
    ranges_json: StringProperty(name="Stored ranges", description="s and g ranges over all steps and per step")
    packed_bytes: IntProperty(name="Packed Bytes", default=0,
                              description="Size of the steps packed into the .blend (0: read from the source)")


# ---------------------------------------------------------------------------
# Steps

def source_path(settings) -> str:
    """The series' source as an absolute path (a '//' path is relative to the .blend)."""
    return bpy.path.abspath(settings.source)


def step_for_frame(settings, frame: float) -> int:
    """The step frame `frame` shows: ``floor((frame - frame_offset) * speed)``, held at both ends."""
    k = math.floor((frame - settings.frame_offset) * settings.speed + 1e-9)
    return min(max(k, 0), max(settings.n_steps - 1, 0))


def series_of(me):
    """The `TimeSeries` behind mesh `me` (opened once per source and scalar, its ranges the stored ones)."""
    from ..core.series import SeriesRanges
    from ..io.series import open_series, prepare_for_rendering
    settings = me.bivar_series
    path = source_path(settings)
    key = (me.session_uid, path, settings.scalar, settings.gmag, settings.drop_nonfinite)
    series = _series.get(key)
    if series is None:
        stored = SeriesRanges.from_dict(json.loads(settings.ranges_json), settings.n_steps) \
            if settings.ranges_json else None
        if settings.packed_bytes:
            from ..core.series import TimeSeries
            series = TimeSeries(list(settings["times"]), lambda k: unpack_step(me, k), source=me.name,
                                labels=[f"packed step {k}" for k in range(settings.n_steps)], ranges=stored,
                                prepare=prepare_for_rendering)
        else:
            series = open_series(path, scalar=settings.scalar or None, gmag=settings.gmag or None,
                                 drop_nonfinite=settings.drop_nonfinite, native=True, ranges=stored,
                                 prepare=prepare_for_rendering)
        for stale in [k for k in _series if k[0] == me.session_uid]:
            del _series[stale]
        while len(_series) >= _MAX_SERIES:
            _series.pop(next(iter(_series)))
        _series[key] = series
    return series


def show_step(obj, step: int) -> None:
    """Store step `step` of the object's series in its mesh (read and prepared here unless held already).

    Its prepared cells go to the volume's pass (`volumes.offer_cells`); the
    proxy is rebuilt only if the cells moved.
    """
    from . import storage, volumes
    from ..io.series import same_geometry
    me = obj.data
    settings = me.bivar_series
    mesh, cells = series_of(me).prepared(step, settings.ranges)
    old = storage.load(me)
    storage.store(me, mesh, source=settings.source, keep=True)
    volumes.offer_cells(obj, mesh, cells)
    if old is None or not same_geometry(old, mesh):
        me.clear_geometry()
        storage.fill_proxy(me, mesh)
    settings.step = step
    from . import handlers
    handlers.object_changed(obj)   # the viewport and the histogram draw the new step


def loads_in_background() -> bool:
    """Whether a step not in memory is loaded on a worker thread now (never for a render)."""
    if _rendering:
        return False
    return not bpy.app.background if background_loading is None else bool(background_loading)


def _report_error(obj, step, exc) -> None:
    message = f"{obj.name}: step {step}: {exc}"
    if _errors.get(obj.data.name_full) != message:
        _errors[obj.data.name_full] = message
        print(f"bivar: {message}")
        from . import volumes
        volumes.update_record(obj, error=message)


def _start_load(obj, series, step: int, ranges: str) -> None:
    """Load and prepare `step` on a worker thread (numpy only); `poll_loads` shows it when it is ready."""
    name = obj.name
    with _jobs_lock:
        if name in _jobs:
            return   # one at a time: when it ends, `poll_loads` looks at the step the frame wants then
        _jobs[name] = (step, ranges)

    def work():
        error = None
        try:
            series.prepared(step, ranges)
        except Exception as exc:   # noqa: BLE001 - reported on the main thread by poll_loads
            error = exc
        with _jobs_lock:
            _finished[name] = (step, ranges, error)
    threading.Thread(target=work, name=f"bivar {name} step {step}", daemon=True).start()
    if not bpy.app.timers.is_registered(_poll_timer):
        bpy.app.timers.register(_poll_timer, first_interval=POLL_SECONDS)


def sync_object(obj, frame: float, *, wait: bool | None = None) -> bool:
    """Show the step `frame` needs; True if the mesh changed. A step that cannot be read keeps the one shown.

    With `wait` False (default: `loads_in_background`) a step that is not
    in memory yet is loaded on a worker thread and the mesh keeps the step it
    shows until `poll_loads` finds the new one ready.
    """
    settings = obj.data.bivar_series
    step = step_for_frame(settings, frame)
    if step == settings.step:
        return False
    background = loads_in_background() if wait is None else not wait
    try:
        series = series_of(obj.data)
        # A packed series is read out of the .blend's ID data: on the main thread only.
        background = background and not settings.packed_bytes
        if background and not series.is_prepared(step, settings.ranges):
            _start_load(obj, series, step, settings.ranges)
            return False
        show_step(obj, step)
    except Exception as exc:   # a missing or broken step file: the last step stays, the error is said once
        _report_error(obj, step, exc)
        return False
    _errors.pop(obj.data.name_full, None)
    if background and step + 1 < series.n_steps:   # playing forward finds the next step ready
        series.prefetch(step + 1, settings.ranges, prepared=True)
    return True


def poll_loads(scene=None) -> int:
    """Main thread: after each background load that ended, the object shows the step its frame wants now.

    A step whose load failed is reported (once) and the last step stays.
    Returns how many objects changed their step.
    """
    with _jobs_lock:
        finished = list(_finished.items())
        _finished.clear()
        for name, _ in finished:
            _jobs.pop(name, None)
    scene = scene if scene is not None else bpy.context.scene
    changed = 0
    for name, (step, _ranges, error) in finished:
        obj = bpy.data.objects.get(name)
        if obj is None or not is_series(obj):
            continue
        if error is not None and step == step_for_frame(obj.data.bivar_series, _frame(scene)):
            _report_error(obj, step, error)
            continue
        changed += sync_object(obj, _frame(scene))
    if finished:
        from . import handlers
        for name, _ in finished:   # the viewport drops its "loading" line
            obj = bpy.data.objects.get(name)
            if obj is not None:
                handlers.object_changed(obj)
    return changed


def loads_pending() -> bool:
    with _jobs_lock:
        return bool(_jobs) or bool(_finished)


def wait_loads(timeout: float = 60.0) -> bool:
    """Until every worker of `_start_load` has ended (tests, scripts); False on timeout."""
    import time
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with _jobs_lock:
            if all(name in _finished for name in _jobs):
                return True
        time.sleep(0.01)
    return False


def _poll_timer():
    try:
        poll_loads()
    except (RuntimeError, AttributeError, ReferenceError):   # no scene here (file loading): the next look
        pass
    return POLL_SECONDS if loads_pending() else None


def loading_text() -> list:
    """One line per volume whose step is loading in the background, for the viewport and the panel."""
    with _jobs_lock:
        jobs = dict(_jobs)
    lines = []
    for name, (step, _ranges) in sorted(jobs.items()):
        obj = bpy.data.objects.get(name)
        if obj is not None and is_series(obj):
            settings = obj.data.bivar_series
            lines.append(f"{name}: loading step {step} of {settings.n_steps} (showing step {settings.step})")
    return lines


def _frame(scene) -> float:
    return scene.frame_current + scene.frame_subframe


def is_series(obj) -> bool:
    return obj.type == "MESH" and getattr(obj.data, "bivar_series", None) is not None and \
        obj.data.bivar_series.is_series and getattr(obj, "bivar", None) is not None and obj.bivar.is_volume


def sync_scene(scene, *, wait: bool | None = None) -> int:
    """Every series volume of the file shows the step of `scene`'s current frame; how many changed.

    `wait` as in `sync_object`: True reads every step needed here (renders).
    """
    frame = _frame(scene)
    changed = 0
    for obj in bpy.data.objects:
        if is_series(obj) and obj.library is None:
            changed += sync_object(obj, frame, wait=wait)
    return changed


_syncing = False


@persistent
def on_frame_change(scene, depsgraph=None):
    global _syncing
    if _syncing:
        return
    _syncing = True   # storing a step is a depsgraph update of its own: no second pass from there
    try:
        sync_scene(scene)
    finally:
        _syncing = False


@persistent
def on_render_init(*_args):
    global _rendering
    _rendering = True   # F12 and animations: each frame waits for its step (frame_change_post, render_pre)


@persistent
def on_render_pre(scene, *_args):
    """A render draws the step of its frame, even one that was still loading in the background."""
    global _syncing
    if _syncing:
        return
    _syncing = True
    try:
        sync_scene(scene, wait=True)
    finally:
        _syncing = False


@persistent
def on_render_end(*_args):
    global _rendering
    _rendering = False


@persistent
def on_depsgraph_update(scene=None, depsgraph=None):
    # An edit of Frame Offset, Steps per Frame or Ranges: the mesh of the step the frame needs now.
    if scene is not None and depsgraph is not None and any(
            update.id.bl_rna.identifier == "Mesh" for update in depsgraph.updates):
        try:
            on_frame_change(scene)
        except (RuntimeError, AttributeError):   # ID data not writable here (drawing, file reading)
            pass


@persistent
def on_save(filepath, *_args):
    """Series sources relative to the folder the .blend is saved to (absolute where no relative path exists)."""
    folder = os.path.dirname(os.path.abspath(filepath))
    for me in bpy.data.meshes:
        settings = getattr(me, "bivar_series", None)
        if settings is None or not settings.is_series or me.library is not None:
            continue
        absolute = source_path(settings)
        try:
            relative = "//" + os.path.relpath(absolute, folder).replace(os.sep, "/")
        except ValueError:   # another drive
            relative = absolute
        if settings.source != relative:
            settings.source = relative


@persistent
def on_load(*_args):
    _series.clear()
    _errors.clear()
    with _jobs_lock:   # workers still running for the old file report into nothing
        _jobs.clear()
        _finished.clear()


# ---------------------------------------------------------------------------
# Packing

#: The arrays of a packed step, as `storage` stores the step on show (float64 and int32 ID arrays).
_PACKED = (("points", np.float64), ("tets", np.int32), ("scalar", np.float64), ("gmag", np.float64),
           ("gradient", np.float64))


def pack_series(me) -> int:
    """Every step of mesh `me`'s series stored in the .blend (read first, all or nothing); the bytes stored.

    A packed series needs no source files: reopened anywhere, each frame
    still shows its step. Unpacking (`unpack_series`) reads the source again.
    """
    settings = me.bivar_series
    series = series_of(me)
    steps = [series.mesh(k) for k in range(settings.n_steps)]   # every step read before anything is written
    group = {}
    for k, mesh in enumerate(steps):
        group[str(k)] = {name: np.ascontiguousarray(getattr(mesh, name), dtype=kind).ravel()
                         for name, kind in _PACKED}
        group[str(k)]["scalar_name"] = mesh.scalar_name
    me.bivar_series["packed"] = group
    settings.packed_bytes = sum(a.nbytes for step in group.values() for a in step.values()
                                if isinstance(a, np.ndarray))
    _series.clear()
    return settings.packed_bytes


def unpack_series(me) -> None:
    """Drop the packed steps: the series is read from its source again."""
    if "packed" in me.bivar_series:
        del me.bivar_series["packed"]
    me.bivar_series.packed_bytes = 0
    _series.clear()


def unpack_step(me, step: int):
    """Step `step` of a packed series, as the `TetMesh` that was packed (copies of the stored arrays)."""
    from ..core.mesh import TetMesh, degenerate_mask
    data = me.bivar_series["packed"][str(step)]
    points = np.array(data["points"], dtype=np.float64).reshape(-1, 3)
    tets = np.array(data["tets"], dtype=np.int64).reshape(-1, 4)
    return TetMesh(points=points, tets=tets, scalar=np.array(data["scalar"], dtype=np.float64),
                   scalar_name=str(data["scalar_name"]),
                   gradient=np.array(data["gradient"], dtype=np.float64).reshape(-1, 3),
                   gmag=np.array(data["gmag"], dtype=np.float64), degenerate=degenerate_mask(points, tets),
                   notes=[f"packed step {step}"])


class BIVAR_OT_pack_series(bpy.types.Operator):
    """Store every step of the series in the .blend (no source files needed), or drop the packed steps"""

    bl_idname = "object.bivar_pack_series"
    bl_label = "Pack Series"
    bl_options = {"REGISTER", "UNDO"}

    unpack: BoolProperty(name="Unpack", default=False, description="Drop the packed steps and read the source")

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and is_series(obj)

    def execute(self, context):
        from ..core.errors import BivarError
        me = context.active_object.data
        if self.unpack:
            unpack_series(me)
            self.report({"INFO"}, f"{me.name}: steps read from {me.bivar_series.source} again")
            return {"FINISHED"}
        try:
            size = pack_series(me)
        except (BivarError, OSError, MemoryError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{me.name}: {me.bivar_series.n_steps} steps packed, {size / 2 ** 20:.1f} MiB")
        return {"FINISHED"}


# ---------------------------------------------------------------------------
# Import

def sequence_pattern(path: str) -> str:
    """The printf pattern of the numbered sequence a file belongs to: ``flow_0012.vtu`` -> ``flow_%04d.vtu``."""
    import re
    folder, name = os.path.split(path)
    runs = list(re.finditer(r"\d+", name))
    if not runs:
        raise ValueError(f"{name}: no number in the name, so no numbered sequence to read")
    run = runs[-1]
    width = len(run.group())
    conversion = f"%0{width}d" if run.group().startswith("0") and width > 1 else "%d"
    return os.path.join(folder, name[:run.start()] + conversion + name[run.end():])


def import_series(context, path: str, *, scalar=None, gmag=None, drop_nonfinite=False, new_tree=True,
                  frame_offset=None):
    """Open the series `path` (read every step once for its ranges), make its volume object; the object.

    Raises `bivar.core.errors.BivarError` (nothing is created) for any bad
    step or collection.
    """
    from ..io.series import open_series, prepare_for_rendering
    from .volumes import create_volume_object
    series = open_series(path, scalar=scalar, gmag=gmag, drop_nonfinite=drop_nonfinite, native=True,
                         prepare=prepare_for_rendering)
    ranges = series.ranges   # every step read once here: a bad one fails the import, before anything is made
    first = series.mesh(0)
    stem = os.path.basename(path).split("%")[0].split("*")[0].rstrip("_-.") or "series"
    name = os.path.splitext(stem)[0] or "series"
    # The starter transfer function spans the ranges over all steps: the same widgets at every step.
    from .volumes import default_tree
    tree = default_tree(f"{name} TF", first, s_range=ranges.s, g_max=ranges.g[1]) if new_tree else None
    try:
        obj = create_volume_object(context, first, name, source=path, tree=tree, new_tree=False)
    except Exception:
        if tree is not None:
            bpy.data.node_groups.remove(tree)
        raise
    settings = obj.data.bivar_series
    settings.is_series = True
    settings.source = bpy.path.relpath(path) if bpy.data.filepath else path
    settings.scalar = scalar or first.scalar_name
    settings.gmag = gmag or ""
    settings.drop_nonfinite = drop_nonfinite
    settings.n_steps = series.n_steps
    settings.frame_offset = context.scene.frame_start if frame_offset is None else frame_offset
    settings.ranges_json = json.dumps(ranges.to_dict())
    settings.step = 0
    obj.data.bivar_series["times"] = np.asarray(series.times, dtype=np.float64)
    set_global_histogram(obj, ranges)
    _series[(obj.data.session_uid, source_path(settings), settings.scalar, settings.gmag, drop_nonfinite)] = series
    sync_object(obj, context.scene.frame_current, wait=True)
    return obj, series


def set_global_histogram(obj, ranges) -> None:
    """The histogram's axes over all steps, so it reads the same at every step."""
    obj.bivar.histogram_s_range = ranges.s if ranges.s[1] > ranges.s[0] else (0.0, 0.0)
    obj.bivar.histogram_g_min = 0.0
    obj.bivar.histogram_g_max = ranges.g[1]


# ---------------------------------------------------------------------------
# Scalar after import

class BIVAR_OT_change_scalar(bpy.types.Operator):
    """Read the volume's source again with another scalar or gradient source (a series: every step)"""

    bl_idname = "object.bivar_change_scalar"
    bl_label = "Change Scalar"
    bl_options = {"REGISTER", "UNDO"}

    scalar: StringProperty(name="Scalar", description="Array to use as s (\"Name\", \"Name:k\", "
                                                      "\"Name:magnitude\")")
    gmag: StringProperty(name="Gradient Magnitude", description="Array to use as g; empty: |grad s|")

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "MESH" and obj.bivar.is_volume

    def invoke(self, context, event):
        obj = context.active_object
        self.scalar = obj.data.bivar_tets.scalar_name
        self.gmag = obj.data.bivar_tets.gmag_name
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        from ..core.errors import BivarError
        obj = context.active_object
        try:
            message = change_scalar(obj, self.scalar or None, self.gmag or None)
        except (BivarError, OSError, MemoryError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, message)
        return {"FINISHED"}


def change_scalar(obj, scalar, gmag) -> str:
    """Read `obj`'s source again with `scalar` / `gmag`; all or nothing. A one-line summary."""
    from . import histogram, storage
    me = obj.data
    settings = me.bivar_series
    if is_series(obj) and settings.packed_bytes:
        raise ValueError(f"{obj.name}: the series is packed: unpack it (its source is read again) to change the "
                         "scalar")
    if is_series(obj):
        from ..io.series import open_series, prepare_for_rendering
        series = open_series(source_path(settings), scalar=scalar, gmag=gmag,
                             drop_nonfinite=settings.drop_nonfinite, native=True, prepare=prepare_for_rendering)
        if series.n_steps != settings.n_steps:
            raise ValueError(f"{settings.source}: has {series.n_steps} steps now, {settings.n_steps} at import")
        ranges = series.ranges   # every step read with the new arrays before anything changes
        mesh = series.mesh(max(settings.step, 0))
        settings.scalar, settings.gmag = mesh.scalar_name, gmag or ""
        settings.ranges_json = json.dumps(ranges.to_dict())
        _series[(me.session_uid, source_path(settings), settings.scalar, settings.gmag,
                 settings.drop_nonfinite)] = series
        settings.step = -1
        show_step(obj, step_for_frame(settings, bpy.context.scene.frame_current))
        set_global_histogram(obj, ranges)
        what = f"{series.n_steps} steps, s over all steps [{ranges.s[0]:.6g}, {ranges.s[1]:.6g}]"
    else:
        from ..io.native import read_native
        source = bpy.path.abspath(me.bivar_tets.source)
        if not source or not os.path.exists(source):
            raise ValueError(f"{obj.name}: its source file {me.bivar_tets.source or '(none)'} is not there to "
                             "read another scalar from")
        mesh = read_native(source, scalar=scalar, gmag=gmag)
        storage.store(me, mesh, source=me.bivar_tets.source)
        what = f"s [{float(mesh.scalar.min()):.6g}, {float(mesh.scalar.max()):.6g}]"
    histogram.update(obj)
    return f"{obj.name}: s = {mesh.scalar_name!r}" + (f", g = {gmag!r}" if gmag else "") + f"; {what}"


# ---------------------------------------------------------------------------
# Panel

class OBJECT_PT_bivar_series(bpy.types.Panel):
    bl_label = "Time Series"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"
    bl_parent_id = "OBJECT_PT_bivar_volume"

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "MESH" and obj.bivar.is_volume

    def draw(self, context):
        obj = context.active_object
        layout = self.layout
        layout.operator(BIVAR_OT_change_scalar.bl_idname, icon="FILE_REFRESH")
        settings = obj.data.bivar_series
        if not settings.is_series:
            return
        layout.prop(settings, "source")
        times = settings.get("times")
        k = settings.step
        when = f", t = {times[k]:g}" if times is not None and 0 <= k < len(times) else ""
        layout.label(text=f"Step {k} of {settings.n_steps}{when}")
        for line in loading_text():
            if line.startswith(f"{obj.name}: "):
                layout.label(text=line.split(": ", 1)[1], icon="SORTTIME")
        layout.prop(settings, "frame_offset")
        layout.prop(settings, "speed")
        layout.prop(settings, "ranges")
        row = layout.row()
        if settings.packed_bytes:
            row.label(text=f"Packed: {settings.packed_bytes / 2 ** 20:.1f} MiB in the .blend", icon="PACKAGE")
            row.operator(BIVAR_OT_pack_series.bl_idname, text="Unpack").unpack = True
        else:
            row.operator(BIVAR_OT_pack_series.bl_idname, icon="UGLYPACKAGE").unpack = False


classes = (BivarSeriesSettings, BIVAR_OT_change_scalar, BIVAR_OT_pack_series, OBJECT_PT_bivar_series)
HANDLERS = ((bpy.app.handlers.frame_change_post, on_frame_change),
            (bpy.app.handlers.render_init, on_render_init),
            (bpy.app.handlers.render_pre, on_render_pre),
            (bpy.app.handlers.render_complete, on_render_end),
            (bpy.app.handlers.render_cancel, on_render_end),
            (bpy.app.handlers.depsgraph_update_post, on_depsgraph_update),
            (bpy.app.handlers.save_pre, on_save),
            (bpy.app.handlers.load_post, on_load))


_text_handle = None


def _draw_loading():
    """The viewport's corner line while a step loads in the background (the volume shows the last step)."""
    lines = loading_text()
    if not lines:
        return
    import blf
    font = 0
    blf.size(font, 12)
    blf.color(font, 1.0, 0.8, 0.3, 1.0)
    for k, line in enumerate(lines):
        blf.position(font, 12, 40 + 16 * k, 0)
        blf.draw(font, "bivar: " + line)


def register():
    global _text_handle
    from bpy.props import PointerProperty
    bpy.types.Mesh.bivar_series = PointerProperty(type=BivarSeriesSettings)
    for handler_list, func in HANDLERS:
        if func not in handler_list:
            handler_list.append(func)
    if _text_handle is None:
        _text_handle = bpy.types.SpaceView3D.draw_handler_add(_draw_loading, (), "WINDOW", "POST_PIXEL")


def unregister():
    global _text_handle
    for handler_list, func in HANDLERS:
        while func in handler_list:
            handler_list.remove(func)
    if _text_handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_text_handle, "WINDOW")
        _text_handle = None
    if bpy.app.timers.is_registered(_poll_timer):
        bpy.app.timers.unregister(_poll_timer)
    del bpy.types.Mesh.bivar_series
    _series.clear()
    _errors.clear()
    with _jobs_lock:
        _jobs.clear()
        _finished.clear()
