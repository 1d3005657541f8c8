"""Viewport drawing: a ``SpaceView3D`` POST_VIEW draw handler running the bivar pass.

Every visible volume object is drawn after the scene's opaque geometry,
straight into the viewport's framebuffer with premultiplied blending, so the
volume is composited over the scene. The scene's depth buffer is read once per
redraw (a CPU round trip: no API samples the viewport's depth in a shader) and
uploaded as a texture; each ray then ends at the scene's surface, so opaque
objects in front of the volume hide it and objects inside it cut the rays
short where they are, not at cell granularity.

What is rebuilt on a change is decided by the pass's caches
(`gpu_pass.GPUPass`): a view change re-sorts; a widget range re-culls; a colour
or opacity only refills the uniform buffer. Edits reach the viewport through
`handlers.listeners`, which tag the 3D views for a redraw.

Headless tests cannot run the handler itself (there is no window); they
call `draw_view` on an offscreen with given matrices.
"""
from __future__ import annotations

import time

import bpy

_handle = None
_errors_shown: set = set()


def draw_view(depsgraph, view_matrix, window_matrix, width: int, height: int, *, depth: bool = True) -> dict:
    """Draw every volume of `depsgraph` into the bound framebuffer; return {object name: stats}.

    `view_matrix` and `window_matrix` as in ``RegionView3D`` (world to view,
    view to clip); with `depth` the rays end at the bound depth buffer's surface.
    """
    import gpu
    import numpy as np

    from . import engine, handlers, panels, storage
    from .gpu_pass import PassStats, View
    view = View.from_matrices(view_matrix, window_matrix, width, height, depth=depth)
    if depth:
        buffer = gpu.types.Buffer("FLOAT", width * height)
        gpu.state.active_framebuffer_get().read_depth(0, 0, width, height, data=buffer)
        view.scene_depth = np.asarray(buffer).reshape(height, width).copy()
    items = []
    for original, obj_eval, matrix in engine.volume_instances(depsgraph):
        mesh = storage.load_object(original)
        tree = original.bivar.tree
        if mesh is None or tree is None:
            continue
        M = engine._matrix(matrix)
        centre = M @ [*mesh.points.mean(axis=0), 1.0]
        items.append((float((centre[:3] - view.position) @ view.forward), original, mesh, tree, M))
    out = {}
    for _, original, mesh, tree, M in sorted(items, key=lambda item: -item[0]):   # farthest first
        clock = time.perf_counter()
        stats = PassStats()
        try:
            tf = handlers.transfer_function(tree)
            drawer = engine.get_pass(original, mesh, M)
            drawer.draw(tf, view, mode=original.bivar.mode, n_parts=original.bivar.segments, stats=stats)
        except Exception as error:  # a broken tree must not break the viewport's drawing
            key = (original.name_full, str(error))
            if key not in _errors_shown:
                _errors_shown.add(key)
                print(f"bivar: cannot draw {original.name!r}: {error}")
            panels.STATS[original.name_full] = {"error": str(error)}
            continue
        entry = {"cells_drawn": stats.cells_drawn, "cells_culled": stats.cells_culled,
                 "frame_ms": 1e3 * (time.perf_counter() - clock), "resorted": stats.resorted,
                 "reuploaded": stats.reuploaded, "where": "viewport"}
        panels.STATS[original.name_full] = entry
        out[original.name_full] = entry
    return out


def _draw_callback():
    context = bpy.context
    space, region, rv3d = context.space_data, context.region, context.region_data
    if space is None or rv3d is None or space.shading.type == "WIREFRAME":
        return
    try:
        draw_view(context.evaluated_depsgraph_get(), rv3d.view_matrix, rv3d.window_matrix,
                  region.width, region.height, depth=True)
    except Exception as error:
        key = ("view", str(error))
        if key not in _errors_shown:
            _errors_shown.add(key)
            print(f"bivar: viewport drawing failed: {error}")


def _on_change(kind, id_data):
    wm = getattr(bpy.context, "window_manager", None)
    if wm is None:
        return
    for window in wm.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


def register():
    global _handle
    from . import handlers
    if _handle is None:
        _handle = bpy.types.SpaceView3D.draw_handler_add(_draw_callback, (), "WINDOW", "POST_VIEW")
    if _on_change not in handlers.listeners:
        handlers.listeners.append(_on_change)


def unregister():
    global _handle
    from . import handlers
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
    while _on_change in handlers.listeners:
        handlers.listeners.remove(_on_change)
    _errors_shown.clear()


def is_registered() -> bool:
    return _handle is not None
