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
(``test_break``) before each and before each pass is written; a cancelled
render reports an error and saves nothing (`BivarRenderEngine.render`). A
Depth pass (View Layer > Passes > Z) is written when enabled. Every enabled
view layer renders into its own result (Blender calls `render` once per
layer, with that layer's depsgraph: excluded collections are not in it), and
every view of stereo and multiview renders with its own camera (position
and off-axis shift from Blender's stereo settings).

The camera becomes the spec's camera (`camera_view`): eye and basis from
the camera's world matrix, the clip scales and the lens shift from Blender's
own projection (``calc_matrix_camera``: sensor fit, lens, ortho scale, pixel
aspect, shift), so a Blender render and ``bivar render`` with
``View.to_camera()`` give the same image.
"""
from __future__ import annotations

import time

import bpy
import numpy as np
from bpy.props import BoolProperty, FloatProperty, PointerProperty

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


def shift_to_ndc(camera, width: int, height: int, render) -> tuple:
    """What one unit of a camera's shift_x, shift_y adds to P02, P12 (perspective; minus to P03, P13 orthographic).

    Blender's view plane (``BKE_camera_params_compute_viewplane``): the shift
    is in units of the side the sensor fits, ``2 shift viewfac / winx`` in NDC.
    """
    ax, ay = render.pixel_aspect_x, render.pixel_aspect_y
    ycor = ay / ax
    fit = camera.sensor_fit
    horizontal = fit == "HORIZONTAL" or (fit == "AUTO" and ax * width >= ay * height)
    viewfac = width if horizontal else ycor * height
    return 2.0 * viewfac / width, 2.0 * viewfac / (ycor * height)


def camera_matrices(cam_obj, depsgraph, width: int, height: int, *, engine=None, view_name: str = ""):
    """(view, projection) 4x4 float64 of a Blender camera for a width x height image (pixel aspect and
    lens shift included).

    With a render `engine` and a `view_name` (stereo, multiview: the engine's
    active view), the view's own camera: its eye from
    ``camera_model_matrix`` and its shift from ``camera_shift_x`` (the
    off-axis stereo mode shifts each eye).
    """
    render = settings_scene(depsgraph.scene).render
    P = volumes.matrix4(cam_obj.calc_matrix_camera(depsgraph, x=width, y=height,
                                                   scale_x=render.pixel_aspect_x, scale_y=render.pixel_aspect_y))
    model = cam_obj.matrix_world
    if engine is not None and view_name:
        model = engine.camera_model_matrix(cam_obj)
        extra = engine.camera_shift_x(cam_obj) - cam_obj.data.shift_x
        if extra:
            fx, _ = shift_to_ndc(cam_obj.data, width, height, render)
            if cam_obj.data.type == "ORTHO":
                P[0, 3] -= fx * extra
            else:
                P[0, 2] += fx * extra
    V = model.normalized().inverted()
    return volumes.matrix4(V), P


def camera_view(cam_obj, depsgraph, width: int, height: int, *, engine=None, view_name: str = ""):
    """The `bivar.plan.View` of a Blender camera object for a width x height image (clip start/end included)."""
    from ..plan import View
    if cam_obj.data.type == "PANO":
        raise BivarError("bivar renders perspective and orthographic cameras, not panoramic ones")
    matrices = camera_matrices(cam_obj, depsgraph, width, height, engine=engine, view_name=view_name)
    view = View.from_matrices(*matrices, width, height)
    view.view_range = (float(cam_obj.data.clip_start), float(cam_obj.data.clip_end))
    return view


def with_surfaces(view, depsgraph, cam_obj, *, engine=None, view_name: str = ""):
    """`view` with the depth of the scene's opaque surfaces from the camera (`bivar.blender.surfaces`)."""
    from . import surfaces
    geometry = surfaces.surface_geometry(depsgraph, volumes.is_volume, flags_layer(depsgraph))
    if geometry is None:
        return view
    V, P = camera_matrices(cam_obj, depsgraph, view.width, view.height, engine=engine, view_name=view_name)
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


def _world_colour(world):
    """(RGB, exact): the World's Background colour x strength, or its viewport colour when the node
    tree is not a plain colour (exact False)."""
    if world is None:
        return np.zeros(3, np.float32), True
    tree = world.node_tree if getattr(world, "use_nodes", True) else None
    if tree is not None:
        outputs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"]
        active = [n for n in outputs if n.is_active_output] or outputs
        links = active[0].inputs["Surface"].links if active else ()
        node = links[0].from_node if links else None
        if node is not None and node.bl_idname == "ShaderNodeBackground":
            color, strength = node.inputs["Color"], node.inputs["Strength"]
            rgb = color.default_value[:3]
            if color.is_linked and color.links[0].from_node.bl_idname == "ShaderNodeRGB":
                rgb = color.links[0].from_socket.default_value[:3]   # an RGB node is a colour too
            elif color.is_linked:
                rgb = None
            if rgb is not None and not strength.is_linked:
                return np.array(rgb, np.float32) * np.float32(strength.default_value), True
    elif tree is None and not getattr(world, "use_nodes", True):
        return np.array(world.color[:3], np.float32), True   # no nodes: the World's colour is what renders
    return np.array(world.color[:3], np.float32), False


def world_background(world):
    """The RGB a render without Film > Transparent sits on: the World's Background shader colour x strength.

    The World Output's surface must be a Background node whose colour (a
    value or an RGB node) and strength are plain values; anything else (a
    sky texture, an HDRI, a node chain) falls back to the World's viewport
    colour, and the render says so (`render_warnings`).
    """
    return _world_colour(world)[0]


def render_warnings(scene, camera, source=None) -> list:
    """What a bivar render of `scene` through `camera` does not do as Cycles or Eevee would, one line each.

    `source`: the scene a composite companion renders for (`settings_scene`),
    whose motion blur setting counts (its surfaces are blurred, the volume
    laid over them is not).

    The World when it is not a plain colour (its viewport colour is used),
    motion blur (the volume is drawn at the frame's time, sharp) and depth of
    field (in focus everywhere). Reported as warnings by every render that
    meets them; docs/blender.md has the recipes.
    """
    out = []
    if not scene.render.film_transparent:
        rgb, exact = _world_colour(scene.world)
        if not exact:
            out.append(f"bivar: World {scene.world.name!r} is not a plain Background colour (a texture or node "
                       f"chain): its viewport colour ({rgb[0]:.3g}, {rgb[1]:.3g}, {rgb[2]:.3g}) is used; for the "
                       "real background use Film > Transparent and Composite Volumes over Cycles or Eevee")
    if (source or scene).render.use_motion_blur:
        out.append("bivar: motion blur is not drawn: the volume is sharp, at the frame's time")
    dof = getattr(getattr(camera, "data", None), "dof", None)
    if dof is not None and dof.use_dof:
        out.append(f"bivar: depth of field of camera {camera.name!r} is not drawn: the volume is in focus "
                   "everywhere")
    return out


def see_through_warnings(depsgraph) -> list:
    """One line per camera-visible surface whose material lets light through (`surfaces.see_through`)."""
    from . import surfaces
    if not volumes.instances(depsgraph):
        return []
    return [f"bivar: {obj!r} (material {material!r}: {why}) does not hide the volume: the volume behind it is "
            "drawn over it, neither refracted nor tinted (docs/blender_render.md: transparent surfaces)"
            for obj, material, why in surfaces.see_through_objects(depsgraph, volumes.is_volume)]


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


#: The passes a render writes when the view layer has them, in writing order (View Layer > Passes:
#: Z gives Depth, Emission gives Emit and Volume, Object Index gives IndexOB; bivar's own Volume
#: Depth toggle gives VolumeDepth; a composite's companion also writes HoldoutMask, which
#: `compositing` multiplies the scene's render by).
PASSES = ("Depth", "VolumeDepth", "Emit", "Volume", "IndexOB", "HoldoutMask", "Combined")
#: The Volume Depth pass's search: the first round tries 16 depths spread over the volumes' depth
#: range, each later round 16 inside the bracket the last one found (17 times narrower), and the
#: depth is then interpolated inside the last bracket (the log of the transmittance, linear there).
#: 5 rounds narrow the range 16 x 17^4 = 1.3 million times: a 10 m volume is bracketed to 8 um.
VOLUME_DEPTH_ROUNDS = 5
#: Trial depths per round: 4 RGBA32F targets of `gpu_pass.GPUPass.transmittance`.
VOLUME_DEPTH_TRIALS = 16


class RenderCancelled(Exception):
    """Esc during a render (`RenderEngine.test_break`)."""


def _depth_range(found, view) -> tuple:
    """(nearest, farthest) view depth of the volumes' bounding boxes, within the camera's clip range."""
    lo, hi = np.inf, -np.inf
    for volume in found:
        a, b = volume.mesh.points.min(axis=0), volume.mesh.points.max(axis=0)
        corners = np.array([[x, y, z, 1.0] for x in (a[0], b[0]) for y in (a[1], b[1]) for z in (a[2], b[2])])
        world = corners @ np.asarray(volume.matrix, float).T
        depth = (world[:, :3] - view.position) @ np.asarray(view.forward, float)
        lo, hi = min(lo, float(depth.min())), max(hi, float(depth.max()))
    if view.view_range is not None:
        lo, hi = max(lo, view.view_range[0]), min(hi, view.view_range[1])
    return lo, hi


def volume_depth(found, view, threshold: float, *, engine=None, order: str = "mpvo") -> np.ndarray:
    """The Volume Depth pass of `view`'s region: (h, w) float32, row 0 at the top.

    The first view depth where the opacity accumulated from the eye through
    every volume of `found` reaches `threshold` (rays ending at the scene's
    surfaces and the clip range as in the image): the exact transmittance at
    trial depths (`gpu_pass.GPUPass.transmittance`, every volume multiplied
    in, whatever their order) searched in `VOLUME_DEPTH_ROUNDS` rounds, then
    interpolated in the last bracket. `gpu_pass.BACKGROUND_DEPTH` where the
    threshold is never reached. `bivar.core.render.threshold_depth` is its
    CPU reference. Esc is checked before each volume of each round.
    """
    from .gpu_pass import BACKGROUND_DEPTH
    x0, y0, w, h = view.rect
    limit = 1.0 - float(threshold)
    near, far = _depth_range(found, view)
    if not found or not far > near:
        return np.full((h, w), BACKGROUND_DEPTH, np.float32)
    lo, hi = np.full((h, w), near), np.full((h, w), far)
    t_lo, t_hi = np.ones((h, w)), np.ones((h, w))
    live = np.ones((h, w), bool)
    n = VOLUME_DEPTH_TRIALS
    for round_ in range(VOLUME_DEPTH_ROUNDS):
        # The first round's last trial is the far end (does the ray pass the threshold at all?).
        steps = np.arange(1, n + 1) / (n if round_ == 0 else n + 1)
        trial = lo[..., None] + (hi - lo)[..., None] * steps
        trial[~live] = -1e30   # settled pixels: every segment lies behind, nothing to integrate
        through = np.ones((h, w, n))
        for volume in found:
            if engine is not None and engine.test_break():
                raise RenderCancelled()
            tf = evaluated_tf(volume.evaluated, volume.original)
            through *= volume.drawer(order).transmittance(tf, view, trial, mode=volume.original.bivar.mode,
                                                          n_parts=volume.original.bivar.segments,
                                                          model=volume.matrix)
        if round_ == 0:
            live &= through[..., -1] <= limit
        # The bracket's new ends: the trials either side of the first one that passes (the old
        # ends where that is the first trial, or where none does: then it lies past the last).
        passed = through <= limit
        none = ~passed.any(axis=-1)
        j = np.where(none, n, np.argmax(passed, axis=-1))[..., None]
        before = np.maximum(j - 1, 0)
        first = (j == 0)[..., 0]
        at_j = np.minimum(j, n - 1)
        new_hi = np.where(none, hi, np.take_along_axis(trial, at_j, -1)[..., 0])
        new_t_hi = np.where(none, t_hi, np.take_along_axis(through, at_j, -1)[..., 0])
        new_lo = np.where(first, lo, np.take_along_axis(trial, before, -1)[..., 0])
        new_t_lo = np.where(first, t_lo, np.take_along_axis(through, before, -1)[..., 0])
        lo, hi = np.where(live, new_lo, lo), np.where(live, new_hi, hi)
        t_lo, t_hi = np.where(live, new_t_lo, t_lo), np.where(live, new_t_hi, t_hi)
    # ln T is smooth inside a segment: linear in the last bracket (T itself where T_hi is 0).
    log_lo, log_hi = np.log(np.maximum(t_lo, 1e-300)), np.log(np.maximum(t_hi, 1e-300))
    span = np.where(log_lo > log_hi, log_lo - log_hi, 1.0)
    at = lo + (hi - lo) * np.clip((log_lo - np.log(limit)) / span, 0.0, 1.0)
    return np.where(live, at, BACKGROUND_DEPTH).astype(np.float32)


def render_depsgraph(depsgraph, width: int, height: int, *, rect=None, engine=None, order: str = "mpvo",
                     surfaces: bool = True, depth: bool = False, view_name: str = "", extra: dict | None = None,
                     depth_threshold: float | None = None):
    """The bivar image of the scene camera's view: (h, w, 4) float32 of `rect` (default all), row 0 at the top.

    Each volume is drawn in full-width bands sized to take about
    `TILE_SECONDS` each; with an `engine`, ``engine.test_break()`` (Esc)
    before each band raises `RenderCancelled` and progress (the share of
    the rows done) is reported after each. With `surfaces`, the scene's
    opaque objects end the rays. With `depth`, (image, depth): the Depth
    pass, (h, w) view depth (`gpu_pass.mean_depth`: the alpha-weighted mean
    of the segments' middles; `gpu_pass.BACKGROUND_DEPTH` where the alpha is
    below 1/255), with the scene's opaque surfaces counted as a last, opaque
    segment (`combined_depth`). `view_name`: a stereo or multiview view
    (`camera_matrices`). `extra`, a dict, receives the other passes
    (`PASSES`): "Volume" (the volumes alone, premultiplied RGBA, no World)
    and "IndexOB" (the Pass Index of the nearest volume a pixel sees), and
    with a `depth_threshold` "VolumeDepth" (`volume_depth`).

    Per view layer (Blender's flags): a volume in a holdout collection (or an
    object set to holdout) cuts its coverage out of everything behind it and
    of the World, adding no colour; an indirect-only one is not seen by the
    camera, which is all bivar draws, so it is left out.
    """
    from .gpu_pass import DEPTH_ALPHA_MIN
    from ..plan import FrameStats
    scene = depsgraph.scene
    cam = settings_scene(scene).camera
    if cam is None:
        raise BivarError("the scene has no camera")
    cam_eval = cam.evaluated_get(depsgraph)
    rect = tuple(rect) if rect is not None else (0, 0, width, height)
    x0, y0, w, h = rect
    view = camera_view(cam_eval, depsgraph, width, height, engine=engine, view_name=view_name)
    from .compositing import companion_draws, source_scene
    # A composite's companion adds nothing when its scene renders the volumes itself (never twice).
    found = volumes.far_to_near(volumes.instances(depsgraph), view) if companion_draws(scene) else []
    layer = flags_layer(depsgraph)
    if layer is not depsgraph.view_layer:   # a companion's layer: its scene's layer of that name decides
        found = [v for v in found if v.original.name in layer.objects]
    found = [v for v in found if not v.original.indirect_only_get(view_layer=layer)]
    holdout = [bool(getattr(v.original, "is_holdout", False) or v.original.holdout_get(view_layer=layer))
               for v in found]
    if found and surfaces:
        view = with_surfaces(view, depsgraph, cam_eval, engine=engine, view_name=view_name)
    images, depths = [], []
    for k, volume in enumerate(found):
        tf = evaluated_tf(volume.evaluated, volume.original)
        drawer = volume.drawer(order)
        image = np.zeros((h, w, 4), np.float32)
        weighted = np.zeros((h, w, 4), np.float32) if depth else None
        clock = time.perf_counter()
        stats = FrameStats()
        drawn, predicted, ty, rows = 0, 0.0, y0, _first_rows(volume.name, w)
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
                                 depth_output=depth, method=volume.original.bivar.method)
            top = y0 + h - (ty + th)   # rows from the top of the rect
            if depth:
                tile, weighted[top:top + th] = tile
            image[top:top + th] = tile
            drawn, predicted = max(drawn, stats.cells_drawn), predicted + stats.predicted_ms
            ty += th
            seconds = time.perf_counter() - started
            _RATES[volume.name] = th * w / max(seconds, 1e-3)
            rows = _next_rows(th, seconds, w)
            if engine is not None:
                engine.update_progress((k + (ty - y0) / h) / len(found))
        volumes.record(volume.original, cells_drawn=drawn, cells_culled=stats.cells_total - drawn,
                       frame_ms=1e3 * (time.perf_counter() - clock), where="render", method=stats.method,
                       method_reason=stats.method_reason, predicted_ms=predicted)
        images.append(image)
        depths.append(weighted)
    if any(holdout):
        # Back to front: a holdout volume adds no colour and hides what is behind it by its alpha.
        out, cover = np.zeros((h, w, 4), np.float32), np.zeros((h, w, 1), np.float32)
        for image, hold in zip(images, holdout):
            a = image[..., 3:4]
            out = (0.0 if hold else image) + (1.0 - a) * out
            cover = a + (1.0 - a) * cover
    else:
        out = volumes.composite(images) if images else np.zeros((h, w, 4), np.float32)
        cover = out[..., 3:4]
    if extra is not None:
        extra["Volume"] = out.copy()
        index = np.zeros((h, w), np.float32)
        for volume, image in zip(found, images):   # far to near: the nearest seen volume wins
            index[image[..., 3] >= DEPTH_ALPHA_MIN] = volume.original.pass_index
        extra["IndexOB"] = index
        if depth_threshold is not None:
            extra["VolumeDepth"] = volume_depth(found, view.tile(x0, y0, w, h), depth_threshold, engine=engine,
                                                order=order)
    if extra is not None and source_scene(scene) is not None:
        # A companion's HoldoutMask: what the scene's render is multiplied by (Set Alpha) before the
        # volumes go over it, so that it keeps 1 - cover, as behind a Cycles holdout:
        # (1 - cover) / (1 - volume alpha), 1 where the volumes are opaque or nothing is held out.
        left = 1.0 - out[..., 3]
        extra["HoldoutMask"] = np.where(left > 1e-6, (1.0 - cover[..., 0]) / np.maximum(left, 1e-6), 1.0)
    if not scene.render.film_transparent:
        out[..., :3] += (1.0 - cover) * world_background(scene.world)
        out[..., 3:4] += 1.0 - cover   # 1, less what holdouts cut out
    if depth:
        weighted = volumes.composite(depths) if depths else np.zeros((h, w, 4), np.float32)
        return out, combined_depth(weighted, view, rect)
    return out


def flags_layer(depsgraph):
    """The view layer whose exclusion, holdout and indirect-only flags a render of `depsgraph` follows.

    The depsgraph's own layer; for a composite's companion scene, the layer
    of the same name of the scene it composites for (`compositing`), so
    every layer of the composite shows the volumes as the bivar engine would
    render that layer (the companion's own layers hold nothing: the scene is
    its background set, seen through the companion's one set of flags).
    """
    layer = depsgraph.view_layer
    from .compositing import source_scene
    source = source_scene(depsgraph.scene)
    if source is not None:
        return source.view_layers.get(layer.name, layer)
    return layer


def combined_depth(weighted, view, rect):
    """The Depth pass of a rect: the volume's alpha-weighted mean view depth (`gpu_pass.mean_depth`) with
    the scene's opaque surface as a last segment of the weight the volume lets through.

    sum T_k a_k z_k + T z_surface over sum T_k a_k + T (T the transmittance
    left at the surface): the surface's own depth where no volume covers
    it, the volume's where the volume is opaque. Where neither is seen
    (alpha below 1/255, no surface): `gpu_pass.BACKGROUND_DEPTH`.
    """
    from .gpu_pass import mean_depth
    from .surfaces import DEPTH_SCALE
    if view.scene_depth is None:
        return mean_depth(weighted)
    x0, y0, w, h = rect
    stored = view.scene_depth[y0:y0 + h, x0:x0 + w][::-1]            # rows from the top, as the image
    hit = stored < 1.0
    surface = stored.astype(np.float64) * (DEPTH_SCALE * view.view_range[1])
    left = 1.0 - weighted[..., 3].astype(np.float64)
    z = np.where(hit, (weighted[..., 0] + left * surface) / np.maximum(weighted[..., 3] + left, 1e-30), 0.0)
    return np.where(hit, z, mean_depth(weighted)).astype(np.float32)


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
        """One view layer (Blender calls this once per enabled layer), every view of it (stereo, multiview).

        A cancel (Esc: ``test_break``; Ctrl-C: KeyboardInterrupt) is checked
        before each band and before each pass is written. The result is then
        closed with a plain ``end_result``, never ``end_result(cancel=True)``,
        which crashed Blender (SIGSEGV) when the result had been written to,
        and an error is reported: Blender then neither saves the image
        (``write_still``, ``-f``) nor goes on with an animation.
        """
        from .gpu_pass import GPUUnavailableError
        scene = depsgraph.scene
        width, height = self.resolution_x, self.resolution_y   # the resolution percentage applied
        clock = time.perf_counter()
        # With a Render Region Blender hands out a result of the region's size (Crop or not).
        # Named after this layer: its passes are this layer's, not the first layer's.
        result = self.begin_result(0, 0, width, height, layer=depsgraph.view_layer.name)
        try:
            self._render_views(depsgraph, result, width, height)
        except RenderCancelled:
            self._cancelled("Esc")
        except KeyboardInterrupt:
            self._cancelled("interrupted")
        except BivarError as error:   # GPUUnavailableError's message names bivar itself
            self._fail(str(error) if isinstance(error, GPUUnavailableError) else f"bivar: {error}")
        else:
            self.update_stats("bivar", f"{1e3 * (time.perf_counter() - clock):.0f} ms")
            source = settings_scene(scene)
            for message in render_warnings(scene, source.camera, source) + see_through_warnings(depsgraph):
                self.report({"WARNING"}, message)
        finally:
            self.end_result(result)   # never cancel=True (see above); never left open

    def _render_views(self, depsgraph, result, width, height):
        """Draw each view of `result` (one unless stereo/multiview) and write its passes."""
        scene = depsgraph.scene
        rect = region_rect(settings_scene(scene).render, width, height, (result.resolution_x, result.resolution_y))
        layer = result.layers[0]
        names = [view.name for view in result.views] or [""]
        depth = layer.passes.find_by_name("Depth", names[0]) is not None
        threshold = None
        if layer.passes.find_by_name("VolumeDepth", names[0]) is not None:
            threshold = flags_layer(depsgraph).bivar.depth_threshold
        for name in names:
            if name:
                self.active_view_set(name)   # camera_model_matrix and camera_shift_x follow the view
            extra = {}
            image = render_depsgraph(depsgraph, width, height, rect=rect, engine=self, depth=depth,
                                     view_name=name, extra=extra, depth_threshold=threshold)
            if depth:
                image, extra["Depth"] = image
            extra["Emit"] = extra["Volume"][..., :3]
            extra["Combined"] = image
            for pass_name in PASSES:   # Combined last: a cancel before it leaves no finished image
                target = layer.passes.find_by_name(pass_name, name)
                if target is not None:
                    self._check_break()
                    target.rect.foreach_set(np.ascontiguousarray(extra[pass_name][::-1]).ravel())

    def _check_break(self):
        if self.test_break():
            raise RenderCancelled()

    def _cancelled(self, how: str):
        self.update_stats("bivar", "cancelled")
        # An error report is what makes Blender skip saving the image and stop an
        # animation; Esc has already set that flag, Ctrl-C in a script has not.
        self.report({"ERROR"}, f"bivar: render cancelled ({how}); no image saved")

    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
        if renderlayer.use_pass_z:
            self.register_pass(scene, renderlayer, "Depth", 1, "Z", "VALUE")
        if renderlayer.use_pass_emit:
            self.register_pass(scene, renderlayer, "Emit", 3, "RGB", "COLOR")
            self.register_pass(scene, renderlayer, "Volume", 4, "RGBA", "COLOR")
        if renderlayer.use_pass_object_index:
            self.register_pass(scene, renderlayer, "IndexOB", 1, "X", "VALUE")
        if renderlayer.bivar.volume_depth:
            self.register_pass(scene, renderlayer, "VolumeDepth", 1, "Z", "VALUE")
        from .compositing import source_scene
        if source_scene(scene) is not None:
            self.register_pass(scene, renderlayer, "HoldoutMask", 1, "X", "VALUE")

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


class BivarLayerPasses(bpy.types.PropertyGroup):
    """bivar's own passes of a view layer (``ViewLayer.bivar``)."""

    # No update= callback here (Blender 4.2 crashes at exit on one defined in a sub-module): the
    # toggle is an operator, which asks for the layer's passes again (`BIVAR_OT_volume_depth`).
    volume_depth: BoolProperty(name="Volume Depth", default=False,
                               description="Write the VolumeDepth pass (use bivar.volume_depth to switch "
                                           "it, so the compositor sees the new pass)")
    depth_threshold: FloatProperty(name="Depth Threshold", default=0.5, min=1e-4, max=0.9999, precision=4,
                                   description="The Volume Depth pass is the first view depth where the "
                                               "opacity accumulated from the camera reaches this value")


class BIVAR_OT_volume_depth(bpy.types.Operator):
    """Write the VolumeDepth pass (the first depth where the volumes' accumulated opacity reaches the layer's threshold), or stop writing it"""

    bl_idname = "bivar.volume_depth"
    bl_label = "Volume Depth Pass"
    bl_options = {"REGISTER", "UNDO"}

    enable: BoolProperty(name="Enable", default=True)

    def execute(self, context):
        layer = context.view_layer
        layer.bivar.volume_depth = self.enable
        layer.update_render_passes()   # the Render Layers node gets (or loses) its socket
        return {"FINISHED"}


class VIEWLAYER_PT_bivar_passes(bpy.types.Panel):
    bl_label = "bivar Passes"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "view_layer"

    @classmethod
    def poll(cls, context):
        from .compositing import is_set_up
        return context.scene is not None and (context.engine == ENGINE_ID or is_set_up(context.scene))

    def draw(self, context):
        layer = context.view_layer
        col = self.layout.column()
        col.prop(layer, "use_pass_z", text="Z (Depth)")
        col.prop(layer, "use_pass_emit", text="Emission (Emit, Volume)")
        col.prop(layer, "use_pass_object_index", text="Object Index (IndexOB)")
        on = layer.bivar.volume_depth
        op = col.operator(BIVAR_OT_volume_depth.bl_idname, text="Volume Depth: " + ("On" if on else "Off"),
                          icon="CHECKBOX_HLT" if on else "CHECKBOX_DEHLT", depress=on)
        op.enable = not on
        sub = col.row()
        sub.active = on
        sub.prop(layer.bivar, "depth_threshold")


classes = (BivarRenderEngine, RENDER_PT_bivar_film, BivarLayerPasses, BIVAR_OT_volume_depth,
           VIEWLAYER_PT_bivar_passes)
_added_compat = []


def register():
    bpy.types.ViewLayer.bivar = PointerProperty(type=BivarLayerPasses)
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
    del bpy.types.ViewLayer.bivar
    volumes.clear_passes()
    surfaces.free()
