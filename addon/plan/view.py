"""What a frame is drawn for: the eye, the projection, the image, the part of it drawn.

A `View` is backend-neutral: `from_camera` makes one from a ``bivar-camera/1``
camera (CLI, moderngl), `from_matrices` from a host's view and projection
matrices (Blender's viewport and its render camera). `region` draws one tile
of the image (render tiles, progressive refinement, a render region);
`scaled` the whole image at a lower resolution with the
same rays' geometry (previews).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..core.camera import Camera
from ..core.errors import BivarError


@dataclass
class View:
    """Eye, orthonormal basis, clip scales and image size; optionally a region and the host's depth.

    ``proj`` is the (x, y) scale to clip space: ``1 / (tan(fov/2) aspect), 1 /
    tan(fov/2)`` for a perspective view, ``1 / half width, 1 / half height``
    for an orthographic one. ``region`` = (x0, y0, w, h) in pixels of the full
    ``width`` x ``height`` image, rows counted from the bottom (GL), default
    the whole image. ``scene_depth`` is the host's depth image (rows from the
    bottom, ``depth_scale`` texels per image pixel) and ``clip_rows`` (world
    coordinates) two rows (a, b) such that a point X = (x, y, z, 1) on a
    surface has ``depth_map[0] * stored + depth_map[1] = (a . X) / (b . X)``,
    1 or more where there is no surface. A window depth buffer: the z and w
    rows of the host's projection x view with the map (2, -1) (the default:
    stored [0, 1] to NDC, exact in float32). Blender renders store view
    depth / a scale with the map (1, 0) (`bivar.blender.surfaces`): float32
    keeps its relative precision at every distance. With both, each ray ends
    at the scene's surface. ``view_range`` (start, end) keeps only what lies
    between two view depths (a camera's clip start and end): rays start and
    end on those planes. ``shift`` is a lens shift (`bivar.core.camera.Camera`'s
    extension): the frame moved by that many image widths and heights, so
    a pixel's ray is the centred view's ray of NDC pixel NDC + 2 shift.
    """

    position: np.ndarray
    forward: np.ndarray
    right: np.ndarray
    up: np.ndarray
    proj: tuple
    is_ortho: bool
    width: int
    height: int
    region: tuple | None = None
    clip_rows: np.ndarray | None = None
    scene_depth: np.ndarray | None = None
    depth_scale: float = 1.0
    depth_map: tuple = (2.0, -1.0)
    view_range: tuple | None = None
    shift: tuple = (0.0, 0.0)

    @property
    def ndc_shift(self) -> tuple:
        """What the lens shift adds to a pixel's NDC to give its ray's (2 shift)."""
        return (2.0 * self.shift[0], 2.0 * self.shift[1])

    def basis(self):
        return self.forward, self.right, self.up

    @property
    def rect(self) -> tuple:
        """(x0, y0, w, h) of what is drawn."""
        return tuple(self.region) if self.region is not None else (0, 0, self.width, self.height)

    @property
    def has_depth(self) -> bool:
        return self.clip_rows is not None and self.scene_depth is not None

    def key(self) -> tuple:
        """What the visibility order depends on (not the size, region or depth)."""
        return (tuple(np.round(self.position, 12)), tuple(np.round(self.forward, 12)), self.is_ortho)

    def tile(self, x0: int, y0: int, w: int, h: int) -> "View":
        """The same view restricted to a region of its image."""
        return replace(self, region=(int(x0), int(y0), int(w), int(h)))

    def scaled(self, factor: int) -> "View":
        """The whole image at 1/`factor` of the resolution (a preview); the depth is sampled, not resized.

        The scene depth becomes the texels that the passes read at the preview's pixel centres (each
        pixel's, ``ivec2(pixel * depth_scale)`` in float32 as the shaders compute it), and the last row or
        column where that falls past the image: the shaders read within the texture (GL leaves a fetch
        out of range undefined; 0 reads as a surface at the near plane), and a preview uploads its own
        pixels' depths (1.6 ms less at 1920x1080 on llvmpipe).
        """
        factor = max(1, int(factor))
        width, height = max(1, -(-self.width // factor)), max(1, -(-self.height // factor))
        scale = self.depth_scale * self.width / width
        if self.scene_depth is None:
            return replace(self, width=width, height=height, region=None, depth_scale=scale)
        depth = np.asarray(self.scene_depth)

        def texels(n, limit):
            centres = (np.arange(n, dtype=np.float32) + np.float32(0.5)) * np.float32(scale)
            return np.minimum(centres.astype(np.int64), limit - 1)

        sampled = depth[texels(height, depth.shape[0])[:, None], texels(width, depth.shape[1])]
        return replace(self, width=width, height=height, region=None, depth_scale=1.0,
                       scene_depth=np.ascontiguousarray(sampled))

    @classmethod
    def from_camera(cls, camera: Camera) -> "View":
        forward, right, up = camera.basis()
        if camera.is_ortho:
            hw, hh = camera.ortho_height * camera.aspect / 2.0, camera.ortho_height / 2.0
            proj = (1.0 / hw, 1.0 / hh)
        else:
            t = camera.tan_half_fov()
            proj = (1.0 / (t * camera.aspect), 1.0 / t)
        return cls(np.array(camera.position, float), forward, right, up, proj, camera.is_ortho,
                   camera.width, camera.height, shift=tuple(camera.shift or (0.0, 0.0)))

    @classmethod
    def from_matrices(cls, view_matrix, projection, width: int, height: int, *, depth: bool = False) -> "View":
        """From a host's view matrix (world to view) and projection (OpenGL conventions).

        An off-centre projection (a lens shift, a zoomed or panned camera view in
        a viewport) becomes the view's ``shift``: perspective NDC x = P00 x / d
        - P02, orthographic P00 x + P03, so the frame's shift is P02 / 2,
        respectively -P03 / 2 (and the same for y).

        Raises
        ------
        BivarError
            A skewed projection (P01 or P10 not 0), which no pinhole gives.
        """
        V = np.array(view_matrix, float).reshape(4, 4)
        P = np.array(projection, float).reshape(4, 4)
        if abs(P[0, 1]) > 1e-12 or abs(P[1, 0]) > 1e-12:
            raise BivarError("bivar draws unskewed projections only (the projection's P01 and P10 are not 0)")
        rot = V[:3, :3]
        scale = np.linalg.norm(rot, axis=1)
        rot = rot / scale[:, None]
        eye = -rot.T @ (V[:3, 3] / scale)
        right, up, forward = rot[0], rot[1], -rot[2]
        ortho = abs(P[3, 3]) > 0.5
        if ortho:
            # Blender's orthographic views start behind their eye point (negative clip start).
            near = (P[2, 3] + 1.0) / P[2, 2]   # z_view = -near maps to ndc -1
            if near < 0:
                eye = eye + near * forward
        shift = (-0.5 * P[0, 3], -0.5 * P[1, 3]) if ortho else (0.5 * P[0, 2], 0.5 * P[1, 2])
        return cls(eye, forward, right, up, (float(P[0, 0]), float(P[1, 1])), bool(ortho), int(width), int(height),
                   clip_rows=(P @ V)[2:4].copy() if depth else None,
                   shift=(float(shift[0]) + 0.0, float(shift[1]) + 0.0))

    def to_camera(self) -> Camera:
        """The ``bivar-camera/1`` camera of this view (its pixels must be square)."""
        sx, sy = self.proj
        aspect = self.width / self.height
        # float32 matrices: the two scales agree to a few float32 ulps at best.
        if abs(sx * aspect - sy) > 1e-5 * abs(sy):
            raise BivarError("the spec's camera has square pixels: set the pixel aspect to 1")
        common = dict(position=self.position, target=self.position + self.forward, up=self.up,
                      width=self.width, height=self.height, shift=self.shift if any(self.shift) else None)
        if self.is_ortho:
            return Camera(ortho_height=2.0 / sy, **common)
        return Camera(fov_y=math.degrees(2.0 * math.atan(1.0 / sy)), **common)
