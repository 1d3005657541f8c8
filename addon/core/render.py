"""The exact CPU reference renderer: the spec's image, ray by ray.

Every faster renderer is measured against this one, so each step is the spec's
definition written out: cull, trace every pixel ray through every cell it
crosses (``raycast.py``), take the entry and exit values, integrate each segment
(``integrate.py``), shade, apply the silhouette term and composite front to back.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from .camera import Camera
from .errors import NumericRangeError
from .integrate import MODES, composite_front_to_back, integrate_segments
from .limits import check_image_cost, check_ranges, check_segments_memory
from .mesh import TetMesh
from .raycast import TetInterpolator, trace_camera
from .transfer import TransferFunction, visible_cells


@dataclass
class RenderStats:
    """What a render did and how long each step took (seconds)."""

    cells_total: int = 0
    cells_drawn: int = 0
    segments: int = 0
    seconds: dict = field(default_factory=dict)

    @property
    def cells_culled(self) -> int:
        return self.cells_total - self.cells_drawn


def shade_segments(tf: TransferFunction, rgb, tau, gradient, directions):
    """Apply headlight shading and the silhouette term to segments.

    Parameters
    ----------
    rgb : (k, 3) segment colours; tau : (k,) optical depths
    gradient : (k, 3) interpolated per-vertex gradient at the segment midpoints
    directions : (k, 3) unit ray directions

    Returns
    -------
    rgb : (k, 3) shaded colours; alpha : (k,) opacities
    """
    norm = np.linalg.norm(gradient, axis=1)
    # A zero gradient gives n = 0, so |n.v| = 0: ambient only, no silhouette loss.
    n_dot_v = np.abs(np.einsum("kc,kc->k", gradient, directions)) / np.where(norm > 0, norm, 1.0)
    n_dot_v = np.minimum(n_dot_v, 1.0)
    shading = tf.shading
    alpha = -np.expm1(-tau)
    if not shading.is_identity:
        rgb = rgb * (shading.ambient + shading.diffuse * n_dot_v
                     + shading.specular * n_dot_v ** shading.shininess)[:, None]
    if tf.silhouette_power > 0:
        factor = (1.0 - n_dot_v) ** tf.silhouette_power
        rgb = rgb * factor[:, None]
        alpha = alpha * factor
    return rgb, alpha


def render_cpu(mesh: TetMesh, tf: TransferFunction, camera: Camera, *, mode: str = "analytic",
               n_parts: int = 10, stats: RenderStats | None = None, progress=None) -> np.ndarray:
    """Render the spec's image with exact ray tracing and integration.

    Parameters
    ----------
    mesh : TetMesh
    tf : TransferFunction
    camera : Camera
    mode : {"analytic", "approx", "1d"}
    n_parts : int
        Parts per segment in ``approx`` mode.
    stats : RenderStats, optional
        Filled in with counts and timings when given.
    progress : callable, optional
        ``progress(stage, fraction)`` as the render goes (stages: "trace",
        "integrate", "composite").

    Returns
    -------
    (height, width, 4) float32, premultiplied linear RGBA, row 0 at the top.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    stats = stats if stats is not None else RenderStats()
    clock = time.perf_counter()

    keep = visible_cells(mesh, tf, mode)
    check_image_cost(camera.width, camera.height, "cpu")
    check_ranges(mesh, tf, mode, "cpu", eye=camera.position)
    # Culled cells contribute nothing (every value inside them is outside every
    # widget), so tracing only the kept ones gives the same image.
    visible = replace(mesh, tets=mesh.tets[keep], degenerate=mesh.degenerate[keep])
    stats.cells_total, stats.cells_drawn = mesh.n_tets, int(keep.sum())
    stats.seconds["cull"] = time.perf_counter() - clock

    report = progress or (lambda stage, fraction: None)
    clock = time.perf_counter()
    report("trace", 0.0)
    segments = trace_camera(visible, camera)
    origins, directions = camera.rays()
    stats.segments = len(segments)
    check_segments_memory(stats.segments)
    stats.seconds["trace"] = time.perf_counter() - clock

    clock = time.perf_counter()
    o, d = origins[segments.ray], directions[segments.ray]
    interpolate = TetInterpolator(visible)
    s_f, g_f, _ = interpolate(segments.tet, o + segments.l_in[:, None] * d)
    s_b, g_b, _ = interpolate(segments.tet, o + segments.l_out[:, None] * d)
    _, _, grad_mid = interpolate(segments.tet, o + (0.5 * (segments.l_in + segments.l_out))[:, None] * d)
    report("integrate", 0.0)
    tau, rgb = integrate_segments(tf, segments.length, s_f, g_f, s_b, g_b, mode=mode, n_parts=n_parts,
                                  progress=lambda fraction: report("integrate", fraction))
    stats.seconds["integrate"] = time.perf_counter() - clock

    clock = time.perf_counter()
    report("composite", 0.0)
    rgb, alpha = shade_segments(tf, rgb, tau, grad_mid, d)
    color, through = composite_front_to_back(segments.ray, camera.n_rays, rgb, 1.0 - alpha)
    image = np.concatenate([color, (1.0 - through)[:, None]], axis=1)
    stats.seconds["composite"] = time.perf_counter() - clock
    image = image.reshape(camera.height, camera.width, 4).astype(np.float32)
    check_finite_image(image, "the CPU reference")
    return image


def check_finite_image(image: np.ndarray, where: str) -> None:
    """Refuse an image with a NaN or inf pixel (the range checks should have caught its input)."""
    bad = ~np.isfinite(image).all(axis=-1)
    if bad.any():
        row, col = (int(v[0]) for v in np.nonzero(bad))
        raise NumericRangeError(f"{where} produced {int(bad.sum()):,} non-finite pixels (first at row {row}, "
                                f"column {col}): the input's values overflow float32 there")


def image_error(image: np.ndarray, reference: np.ndarray) -> dict:
    """RMSE and maximum absolute difference over all four channels."""
    if image.shape != reference.shape:
        raise ValueError(f"image shape {image.shape} differs from the reference's {reference.shape}")
    diff = image.astype(np.float64) - reference.astype(np.float64)
    return {"rmse": float(np.sqrt(np.mean(diff ** 2))), "max_abs": float(np.abs(diff).max(initial=0.0))}
