"""The bivar volume objects of a scene, as the engine and the viewport draw them.

One place owns what both drawing paths share: which objects of a depsgraph
are volumes (`instances`, as `Volume` records with their world matrix and
tetrahedral mesh), their GPU passes (`get_pass`: one per object, kept while
its mesh data is the same), their back-to-front compositing (`composite`),
and the live statistics the Statistics panel shows (`STATS`, written with
`record`). It also keeps the proxies (the boundary meshes that stand for the
volumes in the viewport) out of other engines' renders (`keep_out_of_renders`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import bpy
import numpy as np

from ..core.errors import BivarError

#: Live statistics of the last drawing of each volume: object name -> dict with
#: ``cells_drawn``, ``cells_culled``, ``frame_ms``, ``where`` ("render" or
#: "viewport"), ``method`` and ``method_reason``, a render's ``predicted_ms`` (the cost
#: model's, 0 without one), and ``refining`` (viewport tiles to go) or ``error``.
STATS: dict = {}

_PASSES: dict = {}   # (object name, order) -> (mesh, GPUPass)
_MAX_PASSES = 6
_OFFERED: dict = {}  # object name -> (mesh, its CellTable prepared elsewhere): one per object, the step shown


def matrix4(m) -> np.ndarray:
    """A Blender 4x4 matrix (or nested rows) as float64 numpy."""
    return np.array([list(row) for row in m], dtype=np.float64)


def world_mesh(mesh, matrix):
    """`mesh` (object-local) in world coordinates under the 4x4 `matrix`.

    Points are mapped by the matrix; the per-vertex gradients (used for
    shading and the silhouette) as covectors, by the inverse transpose of
    its linear part, so normals stay normal to the iso-surfaces under any
    scale or shear. ``s`` and ``g`` are data values and are kept. (The
    passes take the matrix as a uniform; this is for CPU references.)
    """
    M = np.asarray(matrix, dtype=np.float64).reshape(4, 4)
    if np.array_equal(M, np.eye(4)):
        return mesh
    A, t = M[:3, :3], M[:3, 3]
    if abs(np.linalg.det(A)) < 1e-300:
        raise BivarError("the object's transform is singular (a zero scale): nothing to draw")
    return replace(mesh, points=mesh.points @ A.T + t, gradient=mesh.gradient @ np.linalg.inv(A))


@dataclass
class Volume:
    """One visible volume of a depsgraph."""

    original: object      # the bpy Object (its settings, its name)
    evaluated: object     # the depsgraph's copy (keyframed tree values for the frame)
    matrix: np.ndarray    # 4x4 world matrix of this instance
    mesh: object          # TetMesh in the object's own frame

    @property
    def name(self) -> str:
        return self.original.name_full

    def distance(self, view) -> float:
        """View depth of the mesh's centre: the order in which volumes are composited."""
        centre = self.matrix @ np.append(self.mesh.points.mean(axis=0), 1.0)
        return float(np.dot(centre[:3] - view.position, view.forward))

    def drawer(self, order: str = "mpvo"):
        return get_pass(self.original, self.mesh, order)


def is_volume(obj) -> bool:
    return obj.type == "MESH" and getattr(obj, "bivar", None) is not None and obj.bivar.is_volume


def instances(depsgraph) -> list:
    """Every visible volume of `depsgraph` that holds tetrahedral data, as `Volume` records."""
    from . import storage
    found = []
    for inst in depsgraph.object_instances:
        original = inst.object.original
        if not is_volume(original):
            continue
        mesh = storage.load_object(original)
        if mesh is not None:
            found.append(Volume(original, inst.object, matrix4(inst.matrix_world), mesh))
    return found


def far_to_near(volumes, view) -> list:
    return sorted(volumes, key=lambda v: -v.distance(view))


def composite(images) -> np.ndarray:
    """Premultiplied RGBA images, farthest first, composited with "over"."""
    out = None
    for image in images:
        out = image.copy() if out is None else image + (1.0 - image[..., 3:4]) * out
    return out


def get_pass(obj, mesh, order: str = "mpvo"):
    """The cached `GPUPass` of a volume object's mesh (in its own frame: the transform is a uniform).

    One pass per object; new mesh data replaces it, a new transform does not. Mesh data with the
    pass's points and cells (a time series' next step) keeps the pass: only its fields go up again.
    """
    from ..io.series import same_geometry
    from . import gpu_pass
    key = (obj.name_full, order)
    entry = _PASSES.get(key)
    if entry is not None and entry[0] is mesh:
        return entry[1]
    offered = _OFFERED.get(obj.name_full)
    cells = offered[1] if offered and offered[0] is mesh else None
    if entry is not None and same_geometry(entry[0], mesh):
        entry[1].use_step(mesh, cells)
        _PASSES[key] = (mesh, entry[1])
        return entry[1]
    _PASSES.pop(key, None)
    while len(_PASSES) >= _MAX_PASSES:
        _PASSES.pop(next(iter(_PASSES)))
    drawer = gpu_pass.GPUPass(mesh, order=order, cells=cells)
    _PASSES[key] = (mesh, drawer)
    return drawer


def offer_cells(obj, mesh, cells) -> None:
    """The cell table of `mesh`, the mesh `obj` shows now, prepared already (a time series' step, on a worker
    thread): the object's next passes take it instead of preparing their own."""
    _OFFERED[obj.name_full] = (mesh, cells)


def prepare_now(obj) -> None:
    """Prepare a new volume's cell table and the ray path's tables now (during its import, which the user
    waits for anyway): the first viewport draw then only compiles and draws. The cells and the ray geometry
    are built anywhere (on the Blunt Fin this moves 260 ms out of the first preview); the tables go up to
    the GPU where this process can draw (Blender's interface, or a background process that has rendered),
    unless the volume's method is PT."""
    from . import storage
    from ..plan.cells import prepare_cells
    from ..plan.rays import build_ray_tables
    from .gpu_pass import can_draw
    mesh = storage.load_object(obj)
    try:
        cells = prepare_cells(mesh)
        build_ray_tables(cells)   # keeps its geometric part on the table (`CellTable.ray_geometry`)
    except (MemoryError, ValueError, BivarError):
        return   # the first draw prepares them again, and reports what fails by name
    offer_cells(obj, mesh, cells)
    if obj.bivar.method != "pt" and can_draw():
        drawer = get_pass(obj, mesh)
        try:
            drawer.rays.prepare(drawer.planner.rays)
        except Exception:   # an early start only: the first draw uploads again and says by name what fails
            pass


def clear_passes():
    _PASSES.clear()
    _OFFERED.clear()


def record(obj, **entry):
    """Replace the object's statistics with `entry`."""
    STATS[obj.name_full] = entry


def update_record(obj, **entry):
    """Add `entry` to the object's statistics."""
    STATS.setdefault(obj.name_full, {}).update(entry)


# ---------------------------------------------------------------------------
# Proxies in other engines

PROXY_GROUP = "bivar proxy: viewport only"
PROXY_MODIFIER = "bivar: not in renders"


def _proxy_group():
    """A geometry-nodes group that passes its geometry through in the viewport only.

    Renders of any engine (Cycles, Eevee, Workbench, the compositor's other
    scenes) evaluate it with Is Viewport false: the proxy is an empty mesh
    there, while the object itself stays in the depsgraph (the bivar engine
    finds the volume by it and draws the tetrahedra stored in its data).
    """
    group = bpy.data.node_groups.get(PROXY_GROUP)
    if group is not None and group.bl_idname == "GeometryNodeTree":
        return group
    group = bpy.data.node_groups.new(PROXY_GROUP, "GeometryNodeTree")
    group.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    group.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = group.nodes, group.links
    source, sink = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    viewport, switch = nodes.new("GeometryNodeIsViewport"), nodes.new("GeometryNodeSwitch")
    switch.input_type = "GEOMETRY"
    links.new(viewport.outputs[0], switch.inputs["Switch"])
    links.new(source.outputs[0], switch.inputs["True"])
    links.new(switch.outputs[0], sink.inputs[0])
    source.location, viewport.location, switch.location, sink.location = (-300, 0), (-300, 150), (0, 0), (250, 0)
    return group


def keep_out_of_renders(obj) -> bool:
    """Make sure the proxy of volume `obj` renders as nothing in every engine; True if it changed.

    A geometry-nodes modifier empties the mesh outside the viewport (F12,
    command-line renders, Workbench included), and the ray visibility flags
    keep it out of Cycles' and Eevee's rendered viewport. The bivar engine and
    viewport read the volume from the object's stored data, not its mesh.
    """
    changed = False
    modifier = obj.modifiers.get(PROXY_MODIFIER)
    if modifier is None or modifier.type != "NODES":
        modifier = obj.modifiers.new(PROXY_MODIFIER, "NODES")
        modifier.show_in_editmode = False
        changed = True
    if modifier.node_group is None or modifier.node_group.name != PROXY_GROUP:
        modifier.node_group = _proxy_group()
        changed = True
    for flag in ("visible_camera", "visible_diffuse", "visible_glossy", "visible_transmission",
                 "visible_volume_scatter", "visible_shadow"):
        if getattr(obj, flag, False):
            setattr(obj, flag, False)
            changed = True
    return changed


def keep_all_out_of_renders(data=None) -> int:
    """`keep_out_of_renders` for every volume object of the file; how many changed."""
    data = data if data is not None else bpy.data
    return sum(keep_out_of_renders(obj) for obj in data.objects
               if is_volume(obj) and obj.library is None and obj.override_library is None)


# ---------------------------------------------------------------------------
# Making volume objects (import of a mesh or of a time series)

def default_tree(name, mesh, s_range=None, g_max=None):
    """A new tree holding the starter transfer function of `mesh` (`bivar.core.starter`).

    `s_range` and `g_max` (a time series' ranges over all steps) replace the mesh's own.
    """
    from ..core.starter import starter_transfer_function
    from .nodes.convert import dict_to_tree
    doc = starter_transfer_function(mesh, s_range=s_range, g_max=g_max)
    tree = bpy.data.node_groups.new(name, "BivarTransferTree")
    tree.use_fake_user = True  # a tree no object uses any more is kept in the file
    try:
        dict_to_tree(doc, tree)
    except Exception:
        bpy.data.node_groups.remove(tree)
        raise
    return tree


def create_volume_object(context, mesh, name: str, *, source: str = "", tree=None, new_tree=True):
    """Add an object for `mesh` (a TetMesh) to the active collection; all or nothing."""
    from . import storage
    created = []
    try:
        me = bpy.data.meshes.new(name)
        created.append((bpy.data.meshes, me))
        storage.fill_proxy(me, mesh)
        storage.store(me, mesh, source=source)
        obj = bpy.data.objects.new(name, me)
        created.append((bpy.data.objects, obj))
        obj.bivar.is_volume = True
        obj.display_type = "WIRE"
        if tree is None and new_tree:
            tree = default_tree(f"{name} TF", mesh)
            created.append((bpy.data.node_groups, tree))
        (context.collection or context.scene.collection).objects.link(obj)
        obj.bivar.tree = tree
    except Exception:
        for collection, block in reversed(created):
            try:
                collection.remove(block)
            except ReferenceError:
                pass
        raise
    for other in context.view_layer.objects:
        other.select_set(False)
    obj.select_set(True)
    context.view_layer.objects.active = obj
    return obj


def fit_scene_camera(context, objects, *, fill: float = 0.9):
    """Point the scene camera (made if there is none) at `objects` (volumes) so that all of them are in view.

    The camera keeps its view direction, lens and type (perspective or
    orthographic); its position (and an orthographic camera's scale) is
    `bivar.core.camera.fit_camera`'s for the volumes' world-space vertices,
    through the projection Blender builds for the render (sensor fit, pixel
    aspect). A lens shift is not taken into account. Returns the camera object.
    """
    from ..core.camera import fit_camera
    from . import storage
    scene = context.scene
    points = [world_mesh(storage.load_object(obj), obj.matrix_world).points for obj in objects]
    points = [p for p in points if len(p)]
    if not points:
        raise BivarError("no bivar volume to frame")
    cam = scene.camera
    if cam is None:
        data = bpy.data.cameras.new("Camera")
        cam = bpy.data.objects.new("Camera", data)
        scene.collection.objects.link(cam)
        scene.camera = cam
        cam.rotation_euler = (1.1, 0.0, 0.56)   # a three-quarter view from above, like the CLI's
        context.view_layer.update()
    render = scene.render
    width, height = render.resolution_x, render.resolution_y
    # Blender's own projection (sensor fit, lens, pixel aspect): its y scale is 1 / tan(fov_y / 2)
    # (perspective) or 1 / half height (orthographic).
    depsgraph = context.evaluated_depsgraph_get()
    P = cam.evaluated_get(depsgraph).calc_matrix_camera(depsgraph, x=width, y=height, scale_x=render.pixel_aspect_x,
                                                         scale_y=render.pixel_aspect_y)
    matrix = cam.matrix_world
    forward, up = -np.array(matrix.col[2][:3]), np.array(matrix.col[1][:3])
    ortho = cam.data.type == "ORTHO"
    aspect = P[1][1] / P[0][0]    # the image's shape as the projection sees it (pixel aspect included)
    fitted = fit_camera(np.concatenate(points), max(1, int(round(1000 * aspect))), 1000, direction=-forward, up=up,
                        fov_y=float(np.degrees(2.0 * np.arctan(1.0 / P[1][1]))), ortho=ortho, fill=fill)
    cam.location = [float(v) for v in fitted.position]
    if ortho:   # scale Blender's ortho scale by the wanted over the present half height
        cam.data.ortho_scale *= float(fitted.ortho_height / 2.0 * P[1][1])
    return cam
