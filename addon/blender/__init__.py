"""The Blender add-on: importer, transfer-function node tree, panels, render engine, viewport drawing.

Every class is registered from the one `classes` tuple; menus, handlers and
previews are added and removed beside it, so `unregister` leaves nothing
behind (``tests/blender/test_blender_addon.py`` checks). Modules hold only bpy
glue: meshes are read by `bivar.io.native`, transfer functions validated by
`bivar.core.transfer`.
"""
import bpy

from . import compositing, engine, handlers, histogram, nodes, ops_import, ops_tf, panels, props, viewport

classes = (
    *props.classes,
    *nodes.classes,
    *ops_import.classes,
    *ops_tf.classes,
    *panels.classes,
    *engine.classes,
    *compositing.classes,
)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    props.register()
    ops_import.register()
    nodes.register()
    histogram.register()
    handlers.register()
    engine.register()
    viewport.register()


def unregister():
    viewport.unregister()
    engine.unregister()
    handlers.unregister()
    histogram.unregister()
    nodes.unregister()
    ops_import.unregister()
    props.unregister()
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
