"""The bivar render engine: the scene camera's view of every bivar volume, through `gpu_pass`.

Select *bivar* as the render engine (Render properties) and render (F12,
``blender -b file.blend -f 1``, or ``bpy.ops.render.render()`` in module
mode). Each volume object is drawn with its evaluated transform and its
transfer-function tree as evaluated for the frame (keyframed widget
parameters follow the frame), into an RGBA32F offscreen; objects are
composited back to front by the distance of their centres (exact when they
do not overlap on screen in depth). The scene's other objects are not drawn
but end the rays where they are (`surfaces`: their depth from the render
camera), so an opaque object hides the volume behind it and cuts the rays
that enter it; the camera's clip start and end bound the rays too.

The Combined pass gets premultiplied linear RGBA: over transparent black
with Film > Transparent, else over the World's background colour with alpha
1. The Render Region is honoured with and without Crop (only its pixels are
drawn), and the resolution percentage. A volume is drawn in full-width bands
sized to take about `TILE_SECONDS` each, with progress after each and Esc
(``test_break``) before each; a Depth pass (View Layer > Passes > Z) is
written when enabled.

The camera becomes the spec's camera (`camera_view`): eye and basis from
the camera's world matrix, the clip scales from Blender's own projection
(``calc_matrix_camera``: sensor fit, lens, ortho scale, pixel aspect), so a
Blender render and ``bivar render`` with ``View.to_camera()`` give the same image.
"""
from __future__ import annotations

import time

import bpy
import numpy as np

from ..core.errors import BivarError
from .. import ENGINE_ID
from . import volumes


def settings_scene(scene):
    """The scene whose camera, pixel aspect and Render Region a render of `scene` follows.

    `scene` itself, or for a composite's companion scene the scene it
    composites for (`compositing.source_scene`): Blender renders the
    companion at that scene's size and region.
    """
    from .compositing import source_scene
    return source_scene(scene) or scene


def camera_matrices(cam_obj, depsgraph, width: int, height: int):
    """(view, projection) 4x4 float64 of a Blender camera for a width x height image (pixel aspect included)."""
    render = settings_scene(depsgraph.scene).render
    P = cam_obj.calc_matrix_camera(depsgraph, x=width, y=height,
                                   scale_x=render.pixel_aspect_x, scale_y=render.pixel_aspect_y)
    V = cam_obj.matrix_world.normalized().inverted()
    return volumes.matrix4(V), volumes.matrix4(P)


def camera_view(cam_obj, depsgraph, width: int, height: int):
    """The `bivar.plan.View` of a Blender camera object for a width x height image (clip start/end included)."""
    from ..plan import View
    if cam_obj.data.type == "PANO":
        raise BivarError("bivar renders perspective and orthographic cameras, not panoramic ones")
    view = View.from_matrices(*camera_matrices(cam_obj, depsgraph, width, height), width, height)
    view.view_range = (float(cam_obj.data.clip_start), float(cam_obj.data.clip_end))
    return view


def with_surfaces(view, depsgraph, cam_obj):
    """`view` with the depth of the scene's opaque surfaces from the camera (`bivar.blender.surfaces`)."""
    from . import surfaces
    geometry = surfaces.surface_geometry(depsgraph, volumes.is_volume)
    if geometry is None:
        return view
    V, P = camera_matrices(cam_obj, depsgraph, view.width, view.height)
    view.depth_map = (1.0, 0.0)   # view depth / scale, as stored
    view.scene_depth, view.clip_rows = surfaces.depth_image(geometry, V, P, view.width, view.height,
                                                            cam_obj.data.clip_end)
    return view


def region_rect(render, width: int, height: int, size=None) -> tuple:
    """(x0, y0, w, h), rows from the bottom, of the pixels a render of `width` x `height` draws.

    The whole image, or with a Render Region (Crop or not) the region as
    Blender computes it (float32 border x size, truncated). `size` is the
    (w, h) of the result Blender handed out: smaller than the image, it is a
    region even where this scene's Render Region is off (the compositor
    renders a composite's companion with the main render's region, whose
    values are then the other scene's: `settings_scene`).
    """
    region = render.use_border if size is None else tuple(size) != (width, height)
    if not region:
        return (0, 0, width, height)
    f32 = np.float32
    x0, x1 = int(f32(render.border_min_x) * f32(width)), int(f32(render.border_max_x) * f32(width))
    y0, y1 = int(f32(render.border_min_y) * f32(height)), int(f32(render.border_max_y) * f32(height))
    w, h = (x1 - x0, y1 - y0) if size is None else (int(size[0]), int(size[1]))
    return (max(0, min(x0, width - w)), max(0, min(y0, height - h)), w, h)


def world_background(world):
    """The RGB a render without Film > Transparent sits on: the World's Background shader colour x strength.

    The World Output's surface must be a Background node whose colour and
    strength are plain values; anything else (a sky texture, a node chain)
    falls back to the World's viewport colour.
    """
    if world is None:
        return np.zeros(3, np.float32)
    tree = world.node_tree if getattr(world, "use_nodes", True) else None
    if tree is not None:
        outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"]
        active = [n for n in outputs if n.is_active_output] or outputs
        links = active[0].inputs["Surface"].links if active else ()
        node = links[0].from_node if links else None
        if node is not None and node.bl_idname == "ShaderNodeBackground":
            color, strength = node.inputs["Color"], node.inputs["Strength"]
            if not color.is_linked and not strength.is_linked:
                return np.array(color.default_value[:3], np.float32) * np.float32(strength.default_value)
    return np.array(world.color[:3], np.float32)


#: Seconds a render tile aims at: progress and Esc come about this often, whatever
#: the machine, mesh and image size (each band costs a re-cull, a cell texture and
#: the triangles of the cells it shares with others: 32 bands of a Blunt Fin 1080p
#: frame took 8% more than one). Each tile is a full-width band; the next
#: band's height is the last one's rows x TILE_SECONDS / its time, at most twice
#: the last (an empty band is quick, the next one may not be), and at most
#: TILE_PIXELS pixels (each tile repeats the cells whose outline reaches it).
#: None: fixed bands of TILE_PIXELS (reproducible tilings, for tests).
TILE_SECONDS = 1.0
#: The first band's pixels when no earlier band of the volume was timed, and the
#: largest band's. Once timed, a volume's first band is what its last band's rate
#: draws in TILE_SECONDS (a 512x512 Blunt Fin frame is then one band, as before bands).
FIRST_TILE_PIXELS = 64 * 1024
TILE_PIXELS = 512 * 512
_RATES: dict = {}   # object name -> pixels per second of its last band


def _next_rows(rows: int, seconds: float, width: int) -> int:
    """Rows of the next band after one of `rows` rows took `seconds` (`TILE_SECONDS`)."""
    cap = max(1, TILE_PIXELS // max(width, 1))
    if TILE_SECONDS is None:
        return cap
    return int(max(1, min(cap, 2 * rows, rows * TILE_SECONDS / max(seconds, 1e-3))))


def _first_rows(name: str, width: int) -> int:
    """Rows of a volume's first band: from its last timed rate, else `FIRST_TILE_PIXELS`."""
    cap = max(1, TILE_PIXELS // max(width, 1))
    if TILE_SECONDS is None:
        return cap
    rate = _RATES.get(name)
    pixels = FIRST_TILE_PIXELS if rate is None else TILE_SECONDS * rate
    return int(max(1, min(cap, pixels // max(width, 1))))


class RenderCancelled(Exception):
    """Esc during a render (`RenderEngine.test_break`)."""


def render_depsgraph(depsgraph, width: int, height: int, *, rect=None, engine=None, order: str = "mpvo",
                     surfaces: bool = True, depth: bool = False):
    """The bivar image of the scene camera's view: (h, w, 4) float32 of `rect` (default all), row 0 at the top.

    Each volume is drawn in full-width bands sized to take about
    `TILE_SECONDS` each; with an `engine`, ``engine.test_break()`` (Esc)
    before each band raises `RenderCancelled` and progress (the share of
    the rows done) is reported after each. With `surfaces`, the scene's
    opaque objects end the rays. With `depth`, (image, depth): the Depth
    pass, (h, w) view depth (`gpu_pass.mean_depth`: the alpha-weighted mean
    of the segments' middles; `gpu_pass.BACKGROUND_DEPTH` where the alpha is
    below 1/255).
    """
    from .gpu_pass import mean_depth
    from ..plan import FrameStats
    scene = depsgraph.scene
    cam = settings_scene(scene).camera
    if cam is None:
        raise BivarError("the scene has no camera")
    cam_eval = cam.evaluated_get(depsgraph)
    rect = tuple(rect) if rect is not None else (0, 0, width, height)
    x0, y0, w, h = rect
    view = camera_view(cam_eval, depsgraph, width, height)
    found = volumes.far_to_near(volumes.instances(depsgraph), view)
    if found and surfaces:
        view = with_surfaces(view, depsgraph, cam_eval)
    images, depths = [], []
    for k, volume in enumerate(found):
        tf = evaluated_tf(volume.evaluated, volume.original)
        drawer = volume.drawer(order)
        image = np.zeros((h, w, 4), np.float32)
        weighted = np.zeros((h, w, 4), np.float32) if depth else None
        clock = time.perf_counter()
        stats = FrameStats()
        drawn, ty, rows = 0, y0, _first_rows(volume.name, w)
        while ty < y0 + h:
            left = y0 + h - ty
            # Timed bands: a last bit under half a band joins this one (no tiny last band).
            th = left if TILE_SECONDS is not None and left <= 1.5 * rows else min(rows, left)
            if engine is not None:
                if engine.test_break():
                    raise RenderCancelled()
                engine.update_stats("bivar", f"volume {volume.original.name} ({k + 1}/{len(found)}), "
                                             f"rows {ty - y0 + 1}-{ty - y0 + th} of {h}")
            started = time.perf_counter()
            stats = FrameStats()
            tile = drawer.render(tf, view.tile(x0, ty, w, th), mode=volume.original.bivar.mode,
                                 n_parts=volume.original.bivar.segments, model=volume.matrix, stats=stats,
                                 depth_output=depth)
            top = y0 + h - (ty + th)   # rows from the top of the rect
            if depth:
                tile, weighted[top:top + th] = tile
            image[top:top + th] = tile
            drawn = max(drawn, stats.cells_drawn)
            ty += th
            seconds = time.perf_counter() - started
            _RATES[volume.name] = th * w / max(seconds, 1e-3)
            rows = _next_rows(th, seconds, w)
            if engine is not None:
                engine.update_progress((k + (ty - y0) / h) / len(found))
        volumes.record(volume.original, cells_drawn=drawn, cells_culled=stats.cells_total - drawn,
                       frame_ms=1e3 * (time.perf_counter() - clock), where="render")
        images.append(image)
        depths.append(weighted)
    out = volumes.composite(images) if images else np.zeros((h, w, 4), np.float32)
    if not scene.render.film_transparent:
        out[..., :3] += (1.0 - out[..., 3:4]) * world_background(scene.world)
        out[..., 3] = 1.0
    if depth:
        return out, mean_depth(volumes.composite(depths) if depths else np.zeros((h, w, 4), np.float32))
    return out


def evaluated_tf(obj_eval, original):
    """The object's transfer function as evaluated for this depsgraph's frame."""
    from .nodes.convert import tree_to_tf
    tree = obj_eval.bivar.tree or original.bivar.tree
    if tree is None:
        raise BivarError(f"volume {original.name!r} has no transfer-function tree")
    return tree_to_tf(tree)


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
        width, height = self.resolution_x, self.resolution_y   # the resolution percentage applied
        clock = time.perf_counter()
        # With a Render Region Blender hands out a result of the region's size (Crop or not).
        result = self.begin_result(0, 0, width, height)
        rect = region_rect(settings_scene(scene).render, width, height, (result.resolution_x, result.resolution_y))
        depth = "Depth" in result.layers[0].passes
        try:
            image = render_depsgraph(depsgraph, width, height, rect=rect, engine=self, depth=depth)
        except RenderCancelled:
            self.end_result(result, cancel=True)
            self.update_stats("bivar", "cancelled")
            return
        except BivarError as error:   # GPUUnavailableError's message names bivar itself
            self.end_result(result, cancel=True)
            self._fail(str(error) if isinstance(error, GPUUnavailableError) else f"bivar: {error}")
            return
        except BaseException:
            self.end_result(result, cancel=True)   # never leave Blender a result half open
            raise
        passes = result.layers[0].passes
        if depth:
            image, z = image
            passes["Depth"].rect.foreach_set(np.ascontiguousarray(z[::-1]).ravel())
        passes["Combined"].rect.foreach_set(np.ascontiguousarray(image[::-1]).ravel())
        self.end_result(result)
        self.update_stats("bivar", f"{1e3 * (time.perf_counter() - clock):.0f} ms")

    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
        if renderlayer.use_pass_z:
            self.register_pass(scene, renderlayer, "Depth", 1, "Z", "VALUE")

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
    from . import surfaces
    for panel in _added_compat:
        panel.COMPAT_ENGINES.discard(ENGINE_ID)
    _added_compat.clear()
    volumes.clear_passes()
    surfaces.free()
