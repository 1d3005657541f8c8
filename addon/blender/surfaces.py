"""The scene's opaque surfaces seen from the render camera: a depth image where the volume's rays end.

The bivar engine draws no scene objects, but they must hide the volume
behind them and cut the rays that enter them, as in the viewport (whose
depth buffer Blender provides). For a render, every mesh-like object of the
depsgraph that the camera can see (not a bivar volume, not hidden from
camera rays) is rasterized with Blender's ``gpu`` module from the render
camera, at the image's full resolution, into an RGBA32F offscreen whose red
channel holds the nearest surface's view depth divided by `DEPTH_SCALE`
times the camera's clip end (1 where there is none). That encoding keeps
float32's relative precision at every distance (a window depth buffer loses
it with distance: 2^-24 of the clip range at the far end), and its two
rows (`View.clip_rows`) let the pass's fragment stage turn it back into the
ray parameter exactly as it does the viewport's window depth (with the
map (1, 0): `View.depth_map`).

See-through materials (`see_through`: a Principled BSDF with transmission or
alpha below 1, a Glass, Refraction or Transparent BSDF in the material,
Eevee's Blended render method) do not end the rays: their
triangles are left out, so the volume behind a glass pane is drawn, not
deleted. Objects the view layer does not show to the camera (an excluded
collection, Indirect Only) do not end the rays either. It is drawn over the pane, neither refracted nor tinted (the engine
does not shade materials); `see_through_objects` names them so the render
can say so.
"""
from __future__ import annotations

import numpy as np

import gpu

#: Object types whose evaluated geometry is rasterized (through ``to_mesh`` unless a mesh).
SURFACE_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META"}
#: Stored depth = view depth / (DEPTH_SCALE x clip end): visible surfaces stay below 1 / DEPTH_SCALE.
DEPTH_SCALE = 2.0

_SHADER = {}


def _shader():
    shader = _SHADER.get("depth")
    if shader is None:
        info = gpu.types.GPUShaderCreateInfo()
        info.vertex_in(0, "VEC3", "pos")              # eye-relative world position
        info.push_constant("MAT4", "clip_from_rel")   # projection x rotation of the view
        info.push_constant("VEC4", "depth_row")       # forward / scale
        iface = gpu.types.GPUStageInterfaceInfo("bivar_surface_iface")
        iface.smooth("FLOAT", "v_depth")
        info.vertex_out(iface)
        info.fragment_out(0, "VEC4", "color")
        info.vertex_source("void main() { gl_Position = clip_from_rel * vec4(pos, 1.0); "
                           "v_depth = dot(depth_row.xyz, pos); }")
        # Perspective-correct interpolation of an affine function of position: exact to float32.
        info.fragment_source("void main() { color = vec4(v_depth, 0.0, 0.0, 1.0); }")
        shader = _SHADER["depth"] = gpu.shader.create_from_info(info)
    return shader


#: Shader nodes that let light through a surface.
SEE_THROUGH_NODES = {"ShaderNodeBsdfGlass": "glass", "ShaderNodeBsdfRefraction": "refraction",
                     "ShaderNodeBsdfTransparent": "transparent BSDF"}


def see_through(material):
    """Why light passes through `material` ("transmission", "alpha 0.5", ...), or None when opaque.

    Conservative: a linked Transmission or Alpha input counts as see-through.
    """
    if material is None:
        return None
    # Eevee's render method (4.2+; the legacy blend_method reads HASHED for every default material).
    if getattr(material, "surface_render_method", None) == "BLENDED":
        return "Eevee blended render method"
    tree = material.node_tree   # (use_nodes is deprecated in 5.x; a switched-off tree still counts)
    if tree is None:
        return None
    for node in tree.nodes:
        if node.mute:
            continue
        if node.bl_idname in SEE_THROUGH_NODES:
            return SEE_THROUGH_NODES[node.bl_idname]
        if node.bl_idname == "ShaderNodeBsdfPrincipled":
            for name, label in (("Transmission Weight", "transmission"), ("Transmission", "transmission")):
                socket = node.inputs.get(name)
                if socket is not None and (socket.is_linked or socket.default_value > 0.0):
                    return label
            alpha = node.inputs.get("Alpha")
            if alpha is not None and (alpha.is_linked or alpha.default_value < 1.0):
                return "alpha" if alpha.is_linked else f"alpha {alpha.default_value:.3g}"
    return None


def _see_through_slots(obj) -> dict:
    """{material index: reason} of the object's see-through material slots."""
    return {k: why for k, slot in enumerate(getattr(obj, "material_slots", ()))
            if (why := see_through(slot.material)) is not None}


def see_through_objects(depsgraph, is_volume) -> list:
    """[(object name, material name, reason)] of the camera-visible surfaces whose material lets light through."""
    found, seen = [], set()
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type not in SURFACE_TYPES or is_volume(obj.original) or obj.original.name in seen:
            continue
        if not getattr(obj, "visible_camera", True):
            continue
        seen.add(obj.original.name)
        for index, why in _see_through_slots(obj).items():
            found.append((obj.original.name, obj.material_slots[index].name, why))
    return found


def _triangles(obj):
    """(points (n, 3) float64 in the object's frame, triangles (m, 3) int32) of an evaluated object,
    without the triangles of see-through materials."""
    mesh, temporary = (obj.data, False) if obj.type == "MESH" else (obj.to_mesh(), True)
    try:
        if mesh is None or not len(mesh.polygons):
            return None
        tris = np.empty(3 * len(mesh.loop_triangles), np.int32)
        mesh.loop_triangles.foreach_get("vertices", tris)
        clear = _see_through_slots(obj)
        if clear:
            index = np.empty(len(mesh.loop_triangles), np.int32)
            mesh.loop_triangles.foreach_get("material_index", index)
            opaque = ~np.isin(index, list(clear))
            tris = tris.reshape(-1, 3)[opaque].reshape(-1)
            if not len(tris):
                return None
        points = np.empty(3 * len(mesh.vertices), np.float32)
        mesh.vertices.foreach_get("co", points)
        return points.reshape(-1, 3).astype(np.float64), tris.reshape(-1, 3)
    finally:
        if temporary:
            obj.to_mesh_clear()


def seen_in_layer(inst, view_layer) -> bool:
    """Whether the camera of `view_layer` sees a depsgraph instance's object: in the layer (no
    excluded collection holds it) and not indirect only there. An instance of a collection or of
    particles counts as its instancer does (the depsgraph had it from the layer)."""
    if view_layer is None or inst.is_instance:
        return True
    obj = inst.object.original
    if obj.name not in view_layer.objects:
        return False
    return not obj.indirect_only_get(view_layer=view_layer)


def surface_geometry(depsgraph, is_volume, view_layer=None):
    """World-space (points, triangles) of every surface the camera sees, concatenated; None if none.

    `view_layer`: the layer whose exclusion and indirect-only flags count
    (`seen_in_layer`; a composite companion renders for its scene's layer of
    the same name), default the depsgraph's own (already applied by Blender,
    save indirect only).
    """
    points, tris, base = [], [], 0
    view_layer = view_layer if view_layer is not None else depsgraph.view_layer
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type not in SURFACE_TYPES or is_volume(obj.original):
            continue
        if not getattr(obj, "visible_camera", True):   # Cycles / Eevee: hidden from camera rays
            continue
        if not seen_in_layer(inst, view_layer):
            continue
        found = _triangles(obj)
        if found is None:
            continue
        local, t = found
        M = np.array([list(row) for row in inst.matrix_world], np.float64)
        points.append(local @ M[:3, :3].T + M[:3, 3])
        tris.append(t + base)
        base += len(local)
    if not points:
        return None
    return np.concatenate(points), np.concatenate(tris)


def depth_image(geometry, view_matrix, projection, width: int, height: int, clip_end: float):
    """Rasterize `geometry` from the camera; return (depth image (h, w) rows from the bottom, clip rows).

    `view_matrix` (world to view) and `projection` are the camera's 4x4
    matrices (the projection's near and far planes clip the surfaces as the
    camera does). The clip rows (a, b) give depth = (a . X) / (b . X) for a
    world point X on a surface: view depth / (DEPTH_SCALE clip end).
    """
    from .gpu_pass import make_offscreen, read_pixels
    V = np.asarray(view_matrix, np.float64).reshape(4, 4)
    P = np.asarray(projection, np.float64).reshape(4, 4)
    rot = V[:3, :3] / np.linalg.norm(V[:3, :3], axis=1)[:, None]
    eye = -rot.T @ (V[:3, 3] / np.linalg.norm(V[:3, :3], axis=1))
    forward = -rot[2]
    scale = DEPTH_SCALE * float(clip_end)
    rows = np.array([[*(forward / scale), -(forward @ eye) / scale], [0.0, 0.0, 0.0, 1.0]])
    depth = np.ones((height, width), np.float32)
    if geometry is None:
        return depth, rows
    points, tris = geometry
    # Eye-relative in float64 before float32: the rasterizer sees small numbers near the camera.
    rel = (points - eye).astype(np.float32)
    clip_from_rel = P @ np.block([[V[:3, :3], np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]])
    import mathutils
    from gpu_extras.batch import batch_for_shader
    shader = _shader()
    batch = batch_for_shader(shader, "TRIS", {"pos": rel}, indices=tris)
    offscreen = make_offscreen(width, height)
    try:
        with offscreen.bind():
            fb = gpu.state.active_framebuffer_get()
            fb.clear(color=(1.0, 1.0, 1.0, 1.0), depth=1.0)
            with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
                gpu.state.depth_test_set("LESS_EQUAL")
                gpu.state.depth_mask_set(True)
                gpu.state.face_culling_set("NONE")
                gpu.state.blend_set("NONE")
                shader.bind()
                shader.uniform_float("clip_from_rel", mathutils.Matrix(clip_from_rel.tolist()))
                shader.uniform_float("depth_row", (*(forward / scale), 0.0))
                batch.draw(shader)
                gpu.state.depth_test_set("NONE")
                gpu.state.depth_mask_set(False)
            depth = read_pixels(fb, width, height)[::-1, :, 0].copy()   # rows from the bottom
    finally:
        offscreen.free()
    return depth, rows


def free():
    _SHADER.clear()
