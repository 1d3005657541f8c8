"""Plain helpers the tests share (`from support import ...`): sample paths, a small structured
mesh, a transfer-function builder. Fixtures are in conftest.py; tests/ mirrors the package."""
from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples"
LOX = SAMPLES / "lox_post" / "post_tets.vtu"
BLUNTFIN_XYZ = SAMPLES / "bluntfin" / "bluntfinxyz.bin"
BLUNTFIN_Q = SAMPLES / "bluntfin" / "bluntfinq.bin"


def curved_field(p: np.ndarray) -> np.ndarray:
    """A field whose value, gradient and gradient magnitude all vary over the unit cube."""
    return p[:, 0] + 0.5 * p[:, 1] * p[:, 2] + 0.3 * np.sin(3 * p[:, 2])


def grid_mesh(n: int = 4, field=curved_field, gmag=None, z_axis=None):
    """The unit cube as an n^3 Freudenthal grid (x fastest) with a point field; `z_axis`
    replaces the z coordinates (e.g. to make a sliver layer)."""
    from bivar.core.mesh import build_mesh
    from bivar.core.tetrahedralize import freudenthal_structured

    axis = np.linspace(0.0, 1.0, n + 1)
    z_axis = axis if z_axis is None else np.asarray(z_axis, float)
    k, j, i = np.meshgrid(z_axis, axis, axis, indexing="ij")
    points = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)
    tets = freudenthal_structured((n + 1, n + 1, len(z_axis)), points)
    return build_mesh(points, tets, field(points), scalar_name="f", gmag=gmag)


def make_tf(widgets, **extra):
    """A parsed `bivar-tf/1` transfer function from a widget list and top-level fields."""
    from bivar.core.transfer import parse_transfer_function

    return parse_transfer_function({"format": "bivar-tf/1", "widgets": widgets, **extra})


#: One widget of each type and a 1D table, with values that reach the `grid_mesh` field's range
#: (the GL tests' transfer functions: steep bands, overlapping supports).
WIDGETS = {
    "box": {"type": "box", "s": [0.2, 0.9], "g": [0.0, 5.0], "color": [1, 0.5, 0.1], "opacity": 2.0},
    "gaussian": {"type": "gaussian", "center": [0.6, 1.3], "sigma": [0.1, 0.3], "color": [0.2, 0.6, 1], "opacity": 8.0},
    "triangle_bands": {"type": "triangle_bands", "s": [0.0, 1.5], "g": [0.0, 9.0], "period": 0.1, "phase": 0.05,
                       "half_width": 0.02, "color": [1, 1, 1], "opacity": 20.0},
    "sine_bands": {"type": "sine_bands", "s": [0.0, 1.5], "g": [0.0, 9.0], "period": 0.1, "phase": 0.0,
                   "half_width": 0.05, "color": [0.9, 0.2, 0.2], "opacity": 5.0},
    "trapezoid": {"type": "trapezoid", "s": [0.1, 1.2], "top": [0.45, 0.6], "g": [0.0, 9.0], "color": [0.3, 1, 0.4],
                  "opacity": 4.0},
    "tent": {"type": "tent", "s": [0.3, 0.9], "peak": 0.5, "g": [0.5, 9.0], "color": [1, 0.8, 0.1], "opacity": 6.0},
    "ramp": {"type": "ramp", "s": [0.0, 1.5], "g": [0.2, 2.5], "axis": "g", "ends": [1.0, 0.1],
             "color": [0.6, 0.1, 1], "opacity": 3.0},
}
T1D = {"s": [0.0, 0.5, 1.0], "rgba": [[0, 0, 0, 0], [1, 0.4, 0, 4], [1, 1, 1, 0]]}
#: Scenes unlike the cost model's calibration, for the tests of its predictions on both GPU backends
#: (tests/gl/test_gl_cost_model.py, tests/blender/test_blender_cost_model.py): name -> (grid cells per
#: side, image side, widgets, camera). Frames faster than COST_FLOOR_MS compare against it (timer and
#: driver noise at that size).
COST_SCENES = {
    "12 widgets": (12, 96, [dict(WIDGETS["gaussian"], center=[0.1 * k, 0.3 * k]) for k in range(12)],
                   "outside"),
    "dense bands, camera inside": (8, 112, [WIDGETS["triangle_bands"], WIDGETS["sine_bands"]], "inside"),
    "every widget type, bigger image": (8, 144, list(WIDGETS.values()), "outside"),
}
COST_FLOOR_MS = 30.0
#: Colour ramps along s (bivar's extension) for the GL tests: knots inside and beyond the field's range.
COLOR_RAMPS = {"warm": {"s": [0.2, 0.55, 1.1], "rgb": [[1, 0.1, 0], [1, 0.9, 0.2], [0.2, 0.4, 1]]},
               "cool": {"s": [0.4, 0.8, 2.0], "rgb": [[0, 0.3, 1], [0.8, 1, 1], [0.1, 0.1, 0.1]]}}


def holes_mesh(n: int = 6):
    """The `grid_mesh` with cells taken out (a tunnel through it along y, a pocket inside around
    (0.3, 0.75, 0.7)): a non-convex mesh whose rays leave and re-enter it."""
    from bivar.core.mesh import build_mesh

    full = grid_mesh(n)
    centroids = full.points[full.tets].mean(axis=1)
    tunnel = (np.abs(centroids[:, 0] - 0.5) < 0.2) & (np.abs(centroids[:, 2] - 0.5) < 0.2)
    pocket = np.linalg.norm(centroids - [0.3, 0.75, 0.7], axis=1) < 0.15
    return build_mesh(full.points, full.tets[~(tunnel | pocket)], curved_field(full.points), scalar_name="f")


def lox_seam():
    """(mesh, transfer function, camera, tile) of tests/data/lox_seam.npz: the 166 cells of the LOx post grid
    (616,050 tets; its cells in Morton order, its point numbers kept, as they order the boundary faces) around
    a ray that enters the mesh where the grid's seam (faces that do not match across it, boundary faces on
    both sides) meets the outer boundary: two coplanar boundary faces cross it at the same z, one through
    its triangle, one beside it within the entry slack, the latter drawn first. The unused points lie on
    the diagonal of the original points' box, which sets the cell frame (and so the float32 planes)."""
    import json

    from bivar.core.camera import camera_from_dict
    from bivar.core.mesh import build_mesh
    from bivar.core.transfer import parse_transfer_function

    data = np.load(Path(__file__).parent / "data" / "lox_seam.npz")
    n, used, (lo, hi) = int(data["n_points"]), data["used"], data["box"]
    points = lo + np.linspace(0.0, 1.0, n)[:, None] * (hi - lo)
    points[used] = data["points"]
    scalar, gmag = np.zeros(n), np.zeros(n)
    scalar[used], gmag[used] = data["scalar"], data["gmag"]
    mesh = build_mesh(points, data["tets"], scalar, scalar_name="Pressure", gmag=gmag)
    return (mesh, parse_transfer_function(json.loads(str(data["tf"]))), camera_from_dict(json.loads(str(data["camera"]))),
            tuple(int(v) for v in data["tile"]))


def vertex_views(n: int) -> dict:
    """Axis-aligned orthographic views of the n^3 `grid_mesh` whose 19 x 19 pixel centres are grid
    vertices k/n (k = (n - 18)/2 ... (n + 18)/2): every ray runs along grid edges, through vertices,
    in face planes, and the view lies inside the mesh (n > 18)."""
    from bivar.core.camera import Camera

    h = 19.0 / n
    return {"z": Camera([0.5, 0.5, 3.0], [0.5, 0.5, 0.0], [0, 1, 0], ortho_height=h, width=19, height=19),
            "x": Camera([3.0, 0.5, 0.5], [0.0, 0.5, 0.5], [0, 0, 1], ortho_height=h, width=19, height=19),
            "y": Camera([0.5, -3.0, 0.5], [0.5, 0.0, 0.5], [0, 0, 1], ortho_height=h, width=19, height=19)}


def beside(camera, distance: float = 1e-6):
    """The same camera moved `distance` along a generic direction: every ray 1e-6 beside the original."""
    import dataclasses

    step = distance * np.array([0.31, 0.74, 0.6]) / np.linalg.norm([0.31, 0.74, 0.6])
    return dataclasses.replace(camera, position=np.asarray(camera.position) + step,
                               target=np.asarray(camera.target) + step)


def ray_cameras() -> dict:
    """The ray path's hard views of the unit-cube meshes: outside, inside (perspective and orthographic:
    rays entering behind the eye), orthographic along face diagonals, and `holes_mesh`'s views across
    the tunnel, from inside the pocket (an eye in no cell), orthographic through the tunnel and from inside
    it."""
    from bivar.core.camera import Camera

    return {
        "perspective": Camera([2.5, -1.7, 1.9], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=48, height=40),
        "inside": Camera([0.45, 0.4, 0.42], [1.0, 0.9, 0.6], [0, 0, 1], fov_y=70.0, width=40, height=40),
        "ortho-inside": Camera([0.45, 0.4, 0.42], [1.0, 0.9, 0.6], [0, 0, 1], ortho_height=0.6, width=32, height=32),
        "ortho-diagonal": Camera([3.0, 3.0, 3.0], [0.0, 0.0, 0.0], [0, 0, 1], ortho_height=1.6, width=32, height=32),
        "holes-across": Camera([0.5, -2.0, 0.5], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=30.0, width=40, height=40),
        "holes-pocket": Camera([0.3, 0.75, 0.7], [0.9, 0.2, 0.4], [0, 0, 1], fov_y=80.0, width=32, height=32),
        "holes-ortho": Camera([0.5, 3.0, 0.5], [0.5, 0.0, 0.5], [0, 0, 1], ortho_height=1.2, width=32, height=32),
        # In the tunnel beside its wall (x = 1/3), looking along it: wall faces reaching behind the eye enter rays.
        "holes-tunnel": Camera([0.34, 0.3, 0.5], [0.36, 1.0, 0.48], [0, 0, 1], fov_y=70.0, width=32, height=32),
    }


def image_tiles(width: int, height: int) -> list:
    """Regions (x0, y0, w, h), rows from the bottom, that cover a `width` x `height` image once: tiles of
    one row and one column up to half the image."""
    cuts_y = sorted({0, 1, 3, height // 2, height - 2, height})
    cuts_x = sorted({0, 5, width // 3, width - 1, width})
    return [(x0, y0, x1 - x0, y1 - y0) for y0, y1 in zip(cuts_y, cuts_y[1:]) for x0, x1 in zip(cuts_x, cuts_x[1:])]


def with_window_depth(view, surface_depth: float, columns):
    """`view` (a `bivar.plan.View`) with a window depth buffer as Blender's viewport reads it (the z and w
    rows of an OpenGL projection x view, near 0.5, far 10): a surface at view depth `surface_depth` over
    the image's `columns` (a slice), none elsewhere (1.0)."""
    import dataclasses

    forward, right, up = view.basis()
    V = np.eye(4)
    V[0, :3], V[1, :3], V[2, :3] = right, up, -forward
    V[:3, 3] = -V[:3, :3] @ view.position
    near, far = 0.5, 10.0
    zw = np.array([[0.0, 0.0, (far + near) / (near - far), 2.0 * far * near / (near - far)], [0.0, 0.0, -1.0, 0.0]])
    ndc = ((far + near) / (near - far) * -surface_depth + 2.0 * far * near / (near - far)) / surface_depth
    depth = np.ones((view.height, view.width), np.float32)
    depth[:, columns] = 0.5 * (ndc + 1.0)
    return dataclasses.replace(view, clip_rows=zw @ V, scene_depth=depth)
