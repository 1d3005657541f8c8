"""The Blender add-on: importer, transfer-function node tree, panels, render engine, viewport drawing.

Every class is registered from the one `classes` tuple; menus, handlers and
previews are added and removed beside it, so `unregister` leaves nothing
behind (``tests/blender/test_blender_addon.py`` checks). Modules hold only bpy
glue: meshes are read by `bivar.io.native`, transfer functions validated by
`bivar.core.transfer`.
"""
import atexit

import bpy

from . import (calibration, compositing, engine, handlers, histogram, nodes, ops_import, ops_starter, ops_tf, panels,
               props, series, viewport)

classes = (
    *props.classes,
    *nodes.classes,
    *ops_import.classes,
    *ops_tf.classes,
    *ops_starter.classes,
    *panels.classes,
    *engine.classes,
    *compositing.classes,
    *calibration.classes,
    *series.classes,   # after panels: its panel sits inside the volume panel
)


#: Set by `atexit` (module mode: the interpreter is ending; Blender disables the add-ons after it).
_exiting = False


def _note_exit():
    global _exiting
    _exiting = True


def register():
    global _exiting
    _exiting = False
    atexit.register(_note_exit)
    for cls in classes:
        bpy.utils.register_class(cls)
    props.register()
    series.register()
    ops_import.register()
    nodes.register()
    histogram.register()
    handlers.register()
    engine.register()
    viewport.register()


def unregister():
    # Blender 4.2 (not 4.5) frees an unregistered Python node type while the
    # depsgraph's evaluated copies of the trees using it still refer to it;
    # freeing those copies later (at exit) then crashes (SIGSEGV after all
    # work, about one run in four). At interpreter exit the node types stay
    # registered (Blender frees them itself, after the copies); on a disable
    # the trees leave the depsgraphs first.
    old_blender = bpy.app.version < (4, 5, 0)
    keep = set(nodes.classes) if _exiting and old_blender else set()
    detached = _detach_trees() if old_blender and not _exiting else []
    viewport.unregister()
    engine.unregister()
    handlers.unregister()
    histogram.unregister()
    nodes.unregister()
    ops_import.unregister()
    series.unregister()
    props.unregister()
    for cls in reversed(classes):
        if cls not in keep:
            bpy.utils.unregister_class(cls)
    for obj, tree in detached:  # as ID properties now: back in the depsgraph with undefined types
        obj["bivar"]["tree"] = tree
    atexit.unregister(_note_exit)


def _detach_trees():
    """Unset every object's tree and evaluate, so no depsgraph copy of a bivar tree remains (4.2).

    Returns the (object, tree) pairs to set back once the node types are gone.
    """
    detached = [(obj, obj.bivar.tree) for obj in bpy.data.objects if obj.bivar.tree is not None]
    for obj, _ in detached:
        obj.bivar.tree = None
    if detached:
        for scene in bpy.data.scenes:
            for view_layer in scene.view_layers:
                view_layer.depsgraph.update()
    return detached
