"""What happens when a transfer function, an object or the frame changes.

Property `update=` callbacks and ``NodeTree.update`` call `tree_changed` /
`object_changed`; they drop the cached `TransferFunction` and tell
`listeners` (the viewport and the histogram subscribe there, each to
rebuild only what a change invalidates; this module imports neither).
Keyframed node properties change without `update=` callbacks during
playback, so ``frame_change_post`` does the same for every animated tree.
New volume objects (imported, duplicated, appended, in a loaded file) get
their proxy kept out of other engines' renders
(`bivar.blender.volumes.keep_out_of_renders`).

Caches are plain dicts keyed by data-block session ids; file loads and undo
steps clear them (the data-blocks behind them are new).
"""
import bpy
from bpy.app.handlers import persistent

#: Callables ``f(kind, id_data)`` with kind "tree" or "object", called after a change
#: (and "refine" from the viewport's timer, with None).
listeners = []
#: Bumped on every depsgraph update (objects moved, edited, added, ...): the
#: viewport redraws its cached image without reading the scene's depth while
#: it and the view stay the same.
scene_generation = 0
_tf_cache = {}  # tree session_uid -> TransferFunction or the error it raised
_active = False  # between register() and unregister(): Blender calls tree updates while unregistering


def transfer_function(tree):
    """The tree's validated `TransferFunction` (cached until the tree changes).

    Raises
    ------
    TransferFunctionError
    """
    from .nodes.convert import tree_to_tf
    key = tree.session_uid
    if key not in _tf_cache:
        try:
            _tf_cache[key] = tree_to_tf(tree)
        except Exception as exc:  # kept, so a broken tree is not re-evaluated on every redraw
            _tf_cache[key] = exc
    value = _tf_cache[key]
    if isinstance(value, Exception):
        raise value
    return value


def _notify(kind, id_data):
    for listener in list(listeners):
        listener(kind, id_data)


def users_of(tree):
    return [obj for obj in bpy.data.objects
            if obj.type == "MESH" and getattr(obj, "bivar", None) is not None
            and obj.bivar.is_volume and obj.bivar.tree == tree]


def tree_changed(tree):
    if tree is None or not _active:
        return
    _tf_cache.pop(tree.session_uid, None)
    _notify("tree", tree)


def object_changed(obj):
    if not _active:
        return
    _notify("object", obj)


def _animated(tree):
    anim = tree.animation_data
    return anim is not None and (anim.action is not None or len(anim.drivers) > 0)


@persistent
def on_frame_change(scene, depsgraph=None):
    for tree in bpy.data.node_groups:
        if tree.bl_idname == "BivarTransferTree" and _animated(tree):
            tree_changed(tree)


@persistent
def on_depsgraph_update(scene=None, depsgraph=None):
    global scene_generation
    scene_generation += 1
    if depsgraph is not None and any(update.id.bl_rna.identifier == "Object" and update.is_updated_geometry
                                     for update in depsgraph.updates):
        _keep_proxies_out()


def _keep_proxies_out():
    from . import volumes
    try:
        volumes.keep_all_out_of_renders()
    except (RuntimeError, AttributeError):   # where ID data may not be written (drawing, file reading)
        pass


@persistent
def on_load(*_args):
    from . import storage
    storage.clear_cache()
    _tf_cache.clear()
    _keep_proxies_out()


@persistent
def on_undo(*_args):
    from . import storage
    storage.clear_cache()
    _tf_cache.clear()


HANDLERS = ((bpy.app.handlers.frame_change_post, on_frame_change),
            (bpy.app.handlers.depsgraph_update_post, on_depsgraph_update),
            (bpy.app.handlers.load_post, on_load),
            (bpy.app.handlers.undo_post, on_undo),
            (bpy.app.handlers.redo_post, on_undo))


def register():
    global _active
    _active = True
    for handler_list, func in HANDLERS:
        if func not in handler_list:
            handler_list.append(func)


def unregister():
    global _active
    _active = False
    for handler_list, func in HANDLERS:
        while func in handler_list:
            handler_list.remove(func)
    listeners.clear()
    _tf_cache.clear()
