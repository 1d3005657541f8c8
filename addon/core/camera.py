"""Cameras in the ``bivar-camera/1`` format and their pixel rays (spec section 3).

A camera is a pinhole (``fov_y``) or an orthographic view (``ortho_height``)
with an image size. :meth:`Camera.rays` turns it into one ray per pixel using
exactly the formulas of the spec, so that every renderer starts from the same
rays; :mod:`bivar.core.raycast` also uses :meth:`Camera.basis` to project mesh
vertices onto the same pixel grid; `fit_camera` (`Camera.fit`) frames a mesh.
Files of cameras are read and written by `bivar.io.documents`.

Examples
--------
>>> cam = camera_from_dict({"format": "bivar-camera/1", "position": [3, 2, 4],
...                         "target": [0, 0, 0], "up": [0, 0, 1], "fov_y": 35.0,
...                         "width": 4, "height": 3})
>>> origins, directions = cam.rays()
>>> origins.shape, directions.shape
((12, 3), (12, 3))
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .documents import is_number, real, shown
from .errors import CameraError

FORMAT = "bivar-camera/1"

# The fields a bivar-camera/1 file may hold. Anything else is rejected, so a
# misspelt "ortho_heigth" is reported instead of silently giving a perspective view.
_FIELDS = ("format", "position", "target", "up", "fov_y", "ortho_height", "width", "height", "shift")

# A lens shift beyond this many image sizes is no longer a view of the scene in front of the camera
# (and the pixel rays' NDC would lose their half-pixel exactness).
MAX_SHIFT = 1e3

# |forward x up| / |up| below this means `up` gives no usable "right" vector:
# the basis would be dominated by rounding.
_PARALLEL_TOL = 1e-9


# Coordinates beyond this would overflow float64 in the camera's basis
# (|target - position|^2); image sides beyond this are not an image.
MAX_COORDINATE = 1e150
MAX_IMAGE_SIDE = 1 << 20
# The narrowest views: a perspective angle in degrees, and an orthographic height, absolute and per unit of the
# position's largest coordinate. Below them neighbouring pixels' rays (1 / MAX_IMAGE_SIDE of the view apart)
# round to one ray and squares of the pixel offsets underflow: a blank image and numpy warnings.
MIN_FOV_Y = 1e-6
MIN_ORTHO_HEIGHT = 1e-100
ORTHO_HEIGHT_PER_COORDINATE = 1e-9


def _vector3(value, name: str) -> np.ndarray:
    """Check that ``value`` is three finite numbers of a sane size; return them as float64."""
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != 3:
        raise CameraError(f"camera field '{name}' must be a list of 3 numbers, got {shown(value)}")
    vec = np.array([real(v, CameraError, f"camera field '{name}' (item {k})") for k, v in enumerate(value)])
    if np.abs(vec).max() > MAX_COORDINATE:
        raise CameraError(f"camera field '{name}' has a coordinate of {np.abs(vec).max():.3g}: beyond "
                          f"{MAX_COORDINATE:.0e} the view basis overflows float64; scale the scene")
    return vec


def _number(value, name: str) -> float:
    """Check that ``value`` is one finite real number."""
    return real(value, CameraError, f"camera field '{name}'")


def _size(value, name: str) -> int:
    """Check that ``value`` is a positive integer (an integral float is accepted) of at most MAX_IMAGE_SIDE."""
    number = real(value, CameraError, f"camera field '{name}'")
    if not number.is_integer() or number <= 0:
        raise CameraError(f"camera field '{name}' must be a positive integer, got {shown(value)}")
    if number > MAX_IMAGE_SIDE:
        raise CameraError(f"camera field '{name}' is {shown(value)} pixels, over the limit of {MAX_IMAGE_SIDE:,}")
    return int(number)


def _normalize(v: np.ndarray) -> np.ndarray:
    """``v / |v|`` along the last axis (the spec's normalize)."""
    return v / np.sqrt(np.sum(v * v, axis=-1, keepdims=True))


@dataclass
class Camera:
    """A validated ``bivar-camera/1`` camera.

    Parameters
    ----------
    position, target, up : array_like of 3 floats
        Eye point, look-at point and the approximate up direction (world units).
    fov_y : float or None
        Full vertical field of view in degrees, in the open interval (0, 180).
    ortho_height : float or None
        Height of the orthographic view in world units (> 0). When given, the
        camera is orthographic even if ``fov_y`` is given too.
    width, height : int
        Image size in pixels (> 0).
    shift : pair of floats or None
        A lens shift (bivar's extension of the spec's camera, for hosts such
        as Blender): the image frame moves across the image plane by
        ``shift[0]`` image widths to the right and ``shift[1]`` image heights
        up, the eye and the view direction staying where they are. Pixel
        ``(i, j)`` then takes the spec's ray of NDC ``(x + 2 shift[0], y + 2
        shift[1])``. None or (0, 0): the spec's centred camera. (Blender's
        ``shift_x``/``shift_y`` are in units of the image's larger side.)

    Raises
    ------
    CameraError
        When a field is missing, not finite or out of range; the message
        names the field.
    """

    position: np.ndarray
    target: np.ndarray
    up: np.ndarray
    fov_y: float | None = None
    ortho_height: float | None = None
    width: int = 512
    height: int = 512
    shift: tuple | None = None

    def __post_init__(self):
        self.position = _vector3(self.position, "position")
        self.target = _vector3(self.target, "target")
        self.up = _vector3(self.up, "up")
        if self.fov_y is None and self.ortho_height is None:
            raise CameraError("camera needs 'fov_y' (perspective) or 'ortho_height' (orthographic)")
        if self.fov_y is not None:
            self.fov_y = _number(self.fov_y, "fov_y")
            if not 0.0 < self.fov_y < 180.0:
                raise CameraError(f"camera field 'fov_y' must be in (0, 180) degrees, got {self.fov_y}")
            if not MIN_FOV_Y <= self.fov_y <= 180.0 - MIN_FOV_Y:
                raise CameraError(f"camera field 'fov_y' is {self.fov_y} degrees: give {MIN_FOV_Y:g} to "
                                  f"{180.0 - MIN_FOV_Y:.10g} (nearer 0 every pixel's ray rounds to one, nearer "
                                  "180 the view's width overflows)")
        if self.ortho_height is not None:
            self.ortho_height = _number(self.ortho_height, "ortho_height")
            if not self.ortho_height > 0.0:
                raise CameraError(
                    f"camera field 'ortho_height' must be positive, got {self.ortho_height}")
        self.width = _size(self.width, "width")
        self.height = _size(self.height, "height")
        if self.shift is not None:
            if not isinstance(self.shift, (list, tuple, np.ndarray)) or len(self.shift) != 2:
                raise CameraError(f"camera field 'shift' must be a list of 2 numbers, got {shown(self.shift)}")
            shift = tuple(real(v, CameraError, f"camera field 'shift' (item {k})") for k, v in enumerate(self.shift))
            if max(abs(v) for v in shift) > MAX_SHIFT:
                raise CameraError(f"camera field 'shift' is {list(shift)}: give at most {MAX_SHIFT:g} image sizes")
            self.shift = shift if any(shift) else None

        view = self.target - self.position
        if not np.sum(view * view) > 0.0:
            raise CameraError("camera field 'target' equals 'position' (or lies within rounding of it): "
                              "there is no view direction")
        if self.ortho_height is not None and self.ortho_height > MAX_COORDINATE:
            raise CameraError(f"camera field 'ortho_height' is {self.ortho_height:.3g}, over {MAX_COORDINATE:.0e}")
        if self.ortho_height is not None:
            # Pixel centres ortho_height / height apart must stay apart once added to the position.
            scale = float(np.abs(self.position).max())
            smallest = max(MIN_ORTHO_HEIGHT, ORTHO_HEIGHT_PER_COORDINATE * scale)
            if self.ortho_height < smallest:
                raise CameraError(f"camera field 'ortho_height' is {self.ortho_height:.3g}: give {smallest:.3g} to "
                                  f"{MAX_COORDINATE:.0e} for a camera at coordinates up to {scale:.3g} (below, "
                                  "every pixel's ray rounds to one)")
        forward = _normalize(view)
        up_len = math.sqrt(float(np.dot(self.up, self.up)))
        if not up_len > 0.0:
            raise CameraError("camera field 'up' is the zero vector")
        side = np.cross(forward, self.up / up_len)
        if math.sqrt(float(np.dot(side, side))) <= _PARALLEL_TOL:
            raise CameraError("camera field 'up' is parallel to the view direction (target - position)")

    def __eq__(self, other) -> bool:
        # The generated __eq__ would compare numpy arrays, whose truth value is
        # ambiguous; two cameras are equal when their files would be.
        if not isinstance(other, Camera):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    # ------------------------------------------------------------------ geometry
    @property
    def is_ortho(self) -> bool:
        """True for an orthographic camera (``ortho_height`` given)."""
        return self.ortho_height is not None

    @property
    def aspect(self) -> float:
        """``width / height``."""
        return self.width / self.height

    @property
    def n_rays(self) -> int:
        """Number of pixels, ``width * height``."""
        return self.width * self.height

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The camera frame of the spec.

        Returns
        -------
        forward, right, up_ : (3,) float64
            ``forward = normalize(target - position)``,
            ``right = normalize(forward x up)``, ``up_ = right x forward``.
        """
        forward = _normalize(self.target - self.position)
        right = _normalize(np.cross(forward, self.up))
        up_ = np.cross(right, forward)
        return forward, right, up_

    def tan_half_fov(self) -> float:
        """``tan(fov_y / 2)`` of a perspective camera."""
        if self.fov_y is None:
            raise CameraError("camera has no 'fov_y'")
        return math.tan(math.radians(self.fov_y) / 2.0)

    def pixel_ndc(self) -> tuple[np.ndarray, np.ndarray]:
        """NDC coordinates of the pixel centres, row-major with row 0 at the top.

        Returns
        -------
        x, y : (height * width,) float64
            ``x = 2 (i + 0.5) / width - 1`` and ``y = 1 - 2 (j + 0.5) / height``
            for pixel ``(i, j)`` at flat index ``j * width + i``.
        """
        i = np.arange(self.width, dtype=np.float64)
        j = np.arange(self.height, dtype=np.float64)
        x = 2.0 * (i + 0.5) / self.width - 1.0
        y = 1.0 - 2.0 * (j + 0.5) / self.height
        return np.tile(x, self.height), np.repeat(y, self.width)

    @property
    def ndc_shift(self) -> tuple:
        """What the lens shift adds to a pixel's NDC to give its ray's: ``2 shift`` ((0, 0) unshifted)."""
        return (0.0, 0.0) if self.shift is None else (2.0 * self.shift[0], 2.0 * self.shift[1])

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """One ray per pixel, exactly as spec section 3 defines them.

        Returns
        -------
        origins : (height * width, 3) float64
        directions : (height * width, 3) float64, unit vectors

        Notes
        -----
        Flat index ``j * width + i`` is column ``i`` (from the left) of row ``j``
        (from the top), the order of a C-contiguous ``(height, width)`` image.
        """
        forward, right, up_ = self.basis()
        x, y = self.pixel_ndc()
        if self.shift is not None:
            x, y = x + self.ndc_shift[0], y + self.ndc_shift[1]
        n = self.n_rays
        if self.is_ortho:
            half_h = self.ortho_height / 2.0
            half_w = self.ortho_height * self.aspect / 2.0
            origins = (self.position[None, :] + (x * half_w)[:, None] * right[None, :]
                       + (y * half_h)[:, None] * up_[None, :])
            directions = np.broadcast_to(forward, (n, 3)).copy()
        else:
            t = self.tan_half_fov()
            origins = np.broadcast_to(self.position, (n, 3)).copy()
            directions = _normalize(forward[None, :] + (x * t * self.aspect)[:, None] * right[None, :]
                                    + (y * t)[:, None] * up_[None, :])
        return origins, directions

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        """The camera as a JSON-ready ``bivar-camera/1`` dictionary."""
        out = {"format": FORMAT,
               "position": self.position.tolist(),
               "target": self.target.tolist(),
               "up": self.up.tolist()}
        if self.fov_y is not None:
            out["fov_y"] = self.fov_y
        if self.ortho_height is not None:
            out["ortho_height"] = self.ortho_height
        out["width"] = self.width
        out["height"] = self.height
        if self.shift is not None:
            out["shift"] = list(self.shift)
        return out

    @classmethod
    def fit(cls, mesh, width: int = 1024, height: int = 768, **options) -> "Camera":
        """The camera that frames the whole of `mesh` (a `TetMesh` or an (n, 3) array of points).

        `fit_camera`'s options: ``direction``, ``up``, ``fov_y``, ``ortho``, ``fill``.
        """
        return fit_camera(getattr(mesh, "points", mesh), width, height, **options)


def camera_from_dict(data: dict, source: str = "camera") -> Camera:
    """Validate a ``bivar-camera/1`` dictionary and build a :class:`Camera`.

    Parameters
    ----------
    data : dict
        The parsed JSON object.
    source : str
        What to call the input in error messages (a file name, say).

    Raises
    ------
    CameraError
        On a wrong ``format``, an unknown or missing field or an invalid value.
    """
    if not isinstance(data, dict):
        raise CameraError(f"{source}: a camera must be a JSON object, got {type(data).__name__}")
    if data.get("format") != FORMAT:
        raise CameraError(f"{source}: field 'format' must be {FORMAT!r}, got {shown(data.get('format'))}")
    unknown = sorted(set(data) - set(_FIELDS))
    if unknown:
        raise CameraError(f"{source}: unknown camera field {unknown[0]!r} (allowed: {', '.join(_FIELDS)})")
    for name in ("position", "target", "up", "width", "height"):
        if name not in data:
            raise CameraError(f"{source}: camera field '{name}' is missing")
    try:
        return Camera(position=data["position"], target=data["target"], up=data["up"],
                      fov_y=data.get("fov_y"), ortho_height=data.get("ortho_height"),
                      width=data["width"], height=data["height"], shift=data.get("shift"))
    except CameraError as exc:
        raise CameraError(f"{source}: {exc}") from None


def orbit_camera(camera: Camera, degrees: float) -> Camera:
    """The camera turned by ``degrees`` about its target, around its up vector.

    The eye moves on the circle through it about the axis ``target + t * up``
    (Rodrigues' rotation; positive angles turn counter-clockwise seen from the
    tip of ``up``); the target, the up vector, the projection and the image size
    stay as they are, so the distance to the target and the angle between the
    view direction and ``up`` are kept. Whole turns are taken off first
    (``fmod(degrees, 360)``) and a zero angle keeps the eye bit for bit, so 0 and
    360 give back exactly the start.

    Parameters
    ----------
    camera : Camera
    degrees : float
        Finite angle in degrees.

    Returns
    -------
    Camera
        A new camera; ``camera`` is not changed.

    Raises
    ------
    CameraError
        When ``degrees`` is not a finite number.

    Examples
    --------
    >>> cam = camera_from_dict({"format": "bivar-camera/1", "position": [2, 0, 1],
    ...                    "target": [0, 0, 0], "up": [0, 0, 1], "fov_y": 35.0,
    ...                    "width": 4, "height": 3})
    >>> np.round(orbit_camera(cam, 90.0).position, 12).tolist()
    [0.0, 2.0, 1.0]
    """
    if not is_number(degrees) or not math.isfinite(float(degrees)):
        raise CameraError(f"orbit angle must be a finite number of degrees, got {degrees!r}")
    a = math.radians(math.fmod(float(degrees), 360.0))
    if a == 0.0:
        # target + (position - target) may differ from position in the last bit.
        position = camera.position.copy()
    else:
        up = camera.up / np.linalg.norm(camera.up)
        r = camera.position - camera.target
        rotated = (r * math.cos(a) + np.cross(up, r) * math.sin(a) + up * np.dot(up, r) * (1 - math.cos(a)))
        position = camera.target + rotated
    return Camera(position, camera.target, camera.up, fov_y=camera.fov_y,
                  ortho_height=camera.ortho_height, width=camera.width, height=camera.height)


# ----------------------------------------------------------------------------
# Framing: a camera that frames a mesh: the whole mesh in view, filling most of the image, never cut off.
#
# `fit_camera` looks at the mesh from a direction (by default a three-quarter
# view from above, the way a figure shows a part) and places the eye so that
# every vertex projects inside the image with a margin. A tetrahedron's image
# is the convex hull of its vertices' images, so the vertices in view means
# the whole mesh in view. The fit is exact for the projection the spec
# defines, not a bounding-sphere guess: the subject fills the frame along its
# longer projected side. Coordinates are taken relative to the mesh's centre,
# so a mesh far from the origin (translated by 1e5, say) frames as well as
# one at it.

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
