"""A camera that frames a mesh: the whole mesh in view, filling most of the image, never cut off.

`fit_camera` looks at the mesh from a direction (by default a three-quarter
view from above, the way a figure shows a part) and places the eye so that
every vertex projects inside the image with a margin. A tetrahedron's image
is the convex hull of its vertices' images, so the vertices in view means
the whole mesh in view. The fit is exact for the projection the spec
defines, not a bounding-sphere guess: the subject fills the frame along its
longer projected side. Coordinates are taken relative to the mesh's centre,
so a mesh far from the origin (translated by 1e5, say) frames as well as
one at it.
"""
from __future__ import annotations

import math

import numpy as np

from .camera import Camera
from .errors import CameraError

#: Where the default camera looks from, relative to the mesh centre (world axes,
#: z up): front right, above, so that three faces of a box-like part show.
DEFAULT_DIRECTION = (1.0, -1.6, 0.9)
DEFAULT_FOV_Y = 30.0
#: The share of the image's half-width (or half-height) that the subject may fill.
DEFAULT_FILL = 0.9


def _frame(forward, up):
    forward = forward / np.linalg.norm(forward)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-6 * np.linalg.norm(up):   # looking along `up`: take another up
        up = np.array([0.0, 1.0, 0.0]) if abs(forward[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
        right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    return forward, right, np.cross(right, forward), up


def fit_camera(points, width: int = 1024, height: int = 768, *, direction=DEFAULT_DIRECTION, up=(0.0, 0.0, 1.0),
               fov_y: float | None = DEFAULT_FOV_Y, ortho: bool = False, fill: float = DEFAULT_FILL) -> Camera:
    """The camera looking along ``-direction`` at `points` that shows them all, as large as `fill` allows.

    Parameters
    ----------
    points : (n, 3) array_like
        The mesh's vertices (a `TetMesh`'s ``points``).
    width, height : int
        Image size in pixels.
    direction : 3 floats
        From the mesh towards the eye.
    up : 3 floats
        Approximate up direction of the image.
    fov_y : float
        Vertical field of view in degrees (perspective).
    ortho : bool
        An orthographic camera instead (its height fits the mesh).
    fill : float in (0, 1]
        The largest share of the image's half-width and half-height the
        projected mesh may reach from the image centre.

    Raises
    ------
    CameraError
        No finite point, or a bad direction, field of view or fill.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) == 0:
        raise CameraError("cannot frame a mesh with no finite point")
    if not 0.0 < fill <= 1.0:
        raise CameraError(f"fill must be in (0, 1], got {fill}")
    direction = np.asarray(direction, dtype=np.float64)
    if direction.shape != (3,) or not np.all(np.isfinite(direction)) or not np.linalg.norm(direction) > 0:
        raise CameraError(f"direction must be 3 finite numbers, not all 0, got {direction.tolist()}")
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    rel = pts - centre
    extent = float(np.linalg.norm(hi - lo)) or max(1.0, float(np.abs(centre).max())) * 1e-6
    forward, right, up_, up = _frame(-direction, np.asarray(up, dtype=np.float64))
    x, y, z = rel @ right, rel @ up_, rel @ forward   # z grows away from the eye
    aspect = width / height
    if ortho:
        # Centre the projected box, then the height that holds both of its sides.
        cx, cy = 0.5 * (x.min() + x.max()), 0.5 * (y.min() + y.max())
        half_h = max((y.max() - y.min()) / 2.0, (x.max() - x.min()) / (2.0 * aspect)) / fill
        half_h = max(half_h, 1e-6 * extent)
        target = centre + cx * right + cy * up_
        position = target - forward * (extent + max(0.0, -z.min()))   # outside the mesh
        return Camera(position, target, up, ortho_height=2.0 * half_h, width=width, height=height)
    if fov_y is None or not 0.0 < fov_y < 180.0:
        raise CameraError(f"fov_y must be in (0, 180) degrees, got {fov_y}")
    ty = math.tan(math.radians(fov_y) / 2.0) * fill
    tx = ty * aspect
    # Eye at centre + a right + b up_ - d forward. A point is inside the image's
    # fill when |x - a| <= tx (z + d): a >= max(x - tx z) - tx d and
    # a <= min(x + tx z) + tx d. The least d for which such an a exists makes
    # that interval one point; its midpoint does not depend on d. So does y.
    hi_x, lo_x = np.max(x - tx * z), np.min(x + tx * z)
    hi_y, lo_y = np.max(y - ty * z), np.min(y + ty * z)
    d = max((hi_x - lo_x) / (2.0 * tx), (hi_y - lo_y) / (2.0 * ty), 1e-6 * extent)
    eye = centre + 0.5 * (hi_x + lo_x) * right + 0.5 * (hi_y + lo_y) * up_ - d * forward
    return Camera(eye, eye + d * forward, up, fov_y=fov_y, width=width, height=height)
