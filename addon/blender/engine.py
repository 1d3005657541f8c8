"""The bivar render engine: the scene camera's view of every bivar volume, through `gpu_pass`.

Select *bivar* as the render engine (Render properties) and render (F12,
``blender -b file.blend -f 1``, or ``bpy.ops.render.render()`` in module
mode). Each volume object is drawn with its evaluated transform and its
transfer-function tree as evaluated for the frame (keyframed widget
parameters follow the frame), into an RGBA32F offscreen; objects are
composited back to front by the distance of their centres (exact when they
do not overlap on screen in depth). The Combined pass gets premultiplied
linear RGBA: over transparent black with Film > Transparent, else over the
World colour with alpha 1. Other scene objects are not drawn.

The camera becomes the spec's camera (`camera_view`): eye and basis from
the camera's world matrix, the clip scales from Blender's own projection
(``calc_matrix_camera``: sensor fit, lens, ortho scale, pixel aspect), so a
Blender render and ``bivar render`` with ``View.to_camera()`` give the same image.
Each volume is drawn in full-width tiles with progress after each and Esc
(``test_break``) between them; its world matrix is a uniform of the pass.
"""
from __future__ import annotations

import time
from dataclasses import replace

import bpy
import numpy as np

from ..core.errors import BivarError

ENGINE_ID = "BIVAR"
_PASSES: dict = {}   # (object name, order) -> (mesh, GPUPass)
_MAX_PASSES = 6


# ---------------------------------------------------------------------------
# numpy helpers (no GPU)

def world_mesh(mesh, matrix):
    """`mesh` (object-local) in world coordinates under the 4x4 `matrix`.

    Points are mapped by the matrix; the per-vertex gradients (used for
    shading and the silhouette) as covectors, by the inverse transpose of
    its linear part, so normals stay normal to the iso-surfaces under any
    scale or shear. ``s`` and ``g`` are data values and are kept.
    """
    M = np.asarray(matrix, dtype=np.float64).reshape(4, 4)
    if np.array_equal(M, np.eye(4)):
        return mesh
    A, t = M[:3, :3], M[:3, 3]
    if abs(np.linalg.det(A)) < 1e-300:
        raise BivarError("the object's transform is singular (a zero scale): nothing to draw")
    return replace(mesh, points=mesh.points @ A.T + t, gradient=mesh.gradient @ np.linalg.inv(A))


def _matrix(m) -> np.ndarray:
    return np.array([list(row) for row in m], dtype=np.float64)


def get_pass(obj, mesh, order: str = "mpvo"):
    """The cached `GPUPass` of a volume object's mesh (in its own frame: the transform is a uniform).

    One pass per object; new mesh data replaces it, a new transform does not.
    """
    from . import gpu_pass
    key = (obj.name_full, order)
    entry = _PASSES.get(key)
    if entry is not None and entry[0] is mesh:
        return entry[1]
    _PASSES.pop(key, None)
    while len(_PASSES) >= _MAX_PASSES:
        _PASSES.pop(next(iter(_PASSES)))
    drawer = gpu_pass.GPUPass(mesh, order=order)
    _PASSES[key] = (mesh, drawer)
    return drawer


def clear_passes():
    _PASSES.clear()


def camera_view(cam_obj, depsgraph, width: int, height: int):
    """The `bivar.plan.View` of a Blender camera object for a width x height image."""
    from ..plan import View
    if cam_obj.data.type == "PANO":
        raise BivarError("bivar renders perspective and orthographic cameras, not panoramic ones")
    render = depsgraph.scene.render
    P = cam_obj.calc_matrix_camera(depsgraph, x=width, y=height,
                                   scale_x=render.pixel_aspect_x, scale_y=render.pixel_aspect_y)
    V = cam_obj.matrix_world.normalized().inverted()
    return View.from_matrices(_matrix(V), _matrix(P), width, height)


def resolution(scene) -> tuple:
    r = scene.render
    return (max(1, int(r.resolution_x * r.resolution_percentage / 100)),
            max(1, int(r.resolution_y * r.resolution_percentage / 100)))


# ---------------------------------------------------------------------------

def volume_instances(depsgraph):
    """(original object, evaluated object, world matrix) of every visible bivar volume."""
    found = []
    for inst in depsgraph.object_instances:
        obj = inst.object
        original = obj.original
        if original.type == "MESH" and original.bivar.is_volume:
            found.append((original, obj, inst.matrix_world.copy()))
    return found


def evaluated_tf(obj_eval, original):
    """The object's transfer function as evaluated for this depsgraph's frame."""
    from .nodes.convert import tree_to_tf
    tree = obj_eval.bivar.tree or original.bivar.tree
    if tree is None:
        raise BivarError(f"volume {original.name!r} has no transfer-function tree")
    return tree_to_tf(tree)


#: Pixels per render tile: small enough that progress and Esc come about every
#: second on llvmpipe for the Blunt Fin, large enough that the cells reaching
#: several tiles (each tile draws the cells whose outline reaches it) stay few.
TILE_PIXELS = 512 * 512


def tiles(width: int, height: int, pixels: int | None = None) -> list:
    """Full-width bands (x0, y0, w, h), bottom first, of at most about `pixels` (default `TILE_PIXELS`) each."""
    pixels = TILE_PIXELS if pixels is None else pixels
    rows = max(1, min(height, pixels // max(width, 1)))
    return [(0, y0, width, min(rows, height - y0)) for y0 in range(0, height, rows)]


class RenderCancelled(Exception):
    """Esc during a render (`RenderEngine.test_break`)."""


def render_depsgraph(depsgraph, width: int, height: int, *, engine=None, order: str = "mpvo") -> np.ndarray:
    """The bivar image of the scene camera's view: (height, width, 4) float32, row 0 at the top.

    Each volume is drawn in tiles (`tiles`); with an `engine`, progress is
    reported after each tile and `engine.test_break()` (Esc) between tiles
    raises `RenderCancelled`.
    """
    from . import gpu_pass, panels, storage
    scene = depsgraph.scene
    cam = scene.camera
    if cam is None:
        raise BivarError("the scene has no camera")
    view = camera_view(cam.evaluated_get(depsgraph), depsgraph, width, height)
    items = [(original, obj_eval, matrix, storage.load_object(original))
             for original, obj_eval, matrix in volume_instances(depsgraph)]
    items = [item for item in items if item[3] is not None]
    bands = tiles(width, height)
    layers = []
    for k, (original, obj_eval, matrix, mesh) in enumerate(items):
        tf = evaluated_tf(obj_eval, original)
        drawer = get_pass(original, mesh, order)
        M = _matrix(matrix)
        image = np.zeros((height, width, 4), np.float32)
        clock = time.perf_counter()
        stats = gpu_pass.FrameStats()
        for b, (x0, y0, w, h) in enumerate(bands):
            if engine is not None:
                if engine.test_break():
                    raise RenderCancelled()
                engine.update_stats("bivar", f"volume {original.name} ({k + 1}/{len(items)}), "
                                             f"tile {b + 1}/{len(bands)}")
            stats = gpu_pass.FrameStats()
            tile = drawer.render(tf, view.tile(x0, y0, w, h), mode=original.bivar.mode,
                                 n_parts=original.bivar.segments, model=M, stats=stats)
            image[height - y0 - h:height - y0, x0:x0 + w] = tile
            if engine is not None:
                engine.update_progress((k + (b + 1) / len(bands)) / len(items))
        panels.STATS[original.name_full] = {"cells_drawn": stats.cells_drawn, "cells_culled": stats.cells_culled,
                                            "frame_ms": 1e3 * (time.perf_counter() - clock), "where": "render"}
        centre = M @ np.append(mesh.points.mean(axis=0), 1.0)
        layers.append((float(np.dot(centre[:3] - view.position, view.forward)), image))
    out = np.zeros((height, width, 4), np.float32)
    for _, image in sorted(layers, key=lambda item: -item[0]):   # farthest first, "over"
        out = image + (1.0 - image[..., 3:4]) * out
    if not scene.render.film_transparent:
        world = scene.world
        bg = np.array(world.color[:3] if world is not None else (0.0, 0.0, 0.0), np.float32)
        out[..., :3] += (1.0 - out[..., 3:4]) * bg
        out[..., 3] = 1.0
    return out


class BivarRenderEngine(bpy.types.RenderEngine):
    """Renders bivar volumes with the projected-tetrahedra pass (Blender's gpu module)."""

    bl_idname = ENGINE_ID
    bl_label = "bivar"
    bl_use_gpu_context = True
    bl_use_preview = False
    bl_use_postprocess = True

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)

    def render(self, depsgraph):
        from .gpu_pass import GPUUnavailableError
        scene = depsgraph.scene
        width, height = resolution(scene)
        clock = time.perf_counter()
        try:
            image = render_depsgraph(depsgraph, width, height, engine=self)
        except RenderCancelled:
            self.update_stats("bivar", "cancelled")
            return
        except GPUUnavailableError as error:
            self._fail(str(error))
            return
        except BivarError as error:
            self._fail(f"bivar: {error}")
            return
        result = self.begin_result(0, 0, width, height)
        result.layers[0].passes["Combined"].rect.foreach_set(np.ascontiguousarray(image[::-1]).ravel())
        self.end_result(result)
        self.update_stats("bivar", f"{1e3 * (time.perf_counter() - clock):.0f} ms")

    def _fail(self, message):
        self.report({"ERROR"}, message)
        if hasattr(self, "error_set"):
            self.error_set(message)
        print(f"bivar render error: {message}")


def _compat_panels():
    """Built-in panels that make sense with this engine (output, dimensions, film, ...)."""
    names = ("RENDER_PT_format", "RENDER_PT_frame_range", "RENDER_PT_output", "RENDER_PT_color_management",
             "RENDER_PT_film", "RENDER_PT_eevee_film", "DATA_PT_lens", "DATA_PT_camera", "DATA_PT_context_camera",
             "OBJECT_PT_context_object", "OBJECT_PT_transform")
    return [getattr(bpy.types, n) for n in names if hasattr(bpy.types, n)]


class RENDER_PT_bivar_film(bpy.types.Panel):
    bl_label = "Film"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"
    COMPAT_ENGINES = {ENGINE_ID}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES

    def draw(self, context):
        self.layout.prop(context.scene.render, "film_transparent", text="Transparent")


classes = (BivarRenderEngine, RENDER_PT_bivar_film)
_added_compat = []


def register():
    for panel in _compat_panels():
        engines = getattr(panel, "COMPAT_ENGINES", None)
        if engines is not None and ENGINE_ID not in engines:
            engines.add(ENGINE_ID)
            _added_compat.append(panel)


def unregister():
    for panel in _added_compat:
        panel.COMPAT_ENGINES.discard(ENGINE_ID)
    _added_compat.clear()
    clear_passes()
