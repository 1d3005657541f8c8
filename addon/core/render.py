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
from .integrate import MODES, approx_parts, composite_front_to_back, integrate_segments, transmittance_in_front
from .limits import (SECONDS_PER_SHADED_SEGMENT, check_image_cost, check_ranges, check_sampled_time,
                     check_segment_cost, check_segments_memory, integration_what, segment_advice, segment_costs)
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
    #: The whole render's time as estimated before the integration (`bivar.core.limits.check_sampled_time`).
    estimated_seconds: float = 0.0
    #: Approx mode with an error bound: the largest error any pixel may have by the a-priori bound
    #: (at most the asked-for bound unless segments were capped), and the segments capped at
    #: `bivar.core.integrate.APPROX_MAX_PARTS` parts, the mean parts per segment.
    approx_bound: float = 0.0
    approx_capped: int = 0
    approx_parts: float = 0.0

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


# Segments shaded at once by the reference; each holds about CPU_BYTES_PER_SEGMENT (bivar.core.limits)
# while its batch is in flight, so this bounds the shading stage to a few hundred MB.
SEGMENTS_PER_BATCH = 1 << 20


def ray_batches(ray: np.ndarray, size: int) -> list:
    """Slices of the ray-sorted segment list, each of whole rays and about `size` segments
    (more only where one ray alone has more)."""
    n = len(ray)
    cuts = [0]
    while cuts[-1] < n:
        stop = min(cuts[-1] + size, n)
        if stop < n:    # move the cut back to the first segment of its ray, unless the ray fills the batch
            start_of_ray = int(np.searchsorted(ray, ray[stop], side="left"))
            stop = start_of_ray if start_of_ray > cuts[-1] else int(np.searchsorted(ray, ray[stop], side="right"))
        cuts.append(stop)
    return [slice(a, b) for a, b in zip(cuts[:-1], cuts[1:])]


def render_cpu(mesh: TetMesh, tf: TransferFunction, camera: Camera, *, mode: str = "analytic",
               n_parts: int = 10, approx_error: float | None = None, stats: RenderStats | None = None,
               progress=None, brick=None) -> np.ndarray:
    """Render the spec's image with exact ray tracing and integration.

    Parameters
    ----------
    mesh : TetMesh
    tf : TransferFunction
    camera : Camera
    mode : {"analytic", "approx", "1d"}
    n_parts : int
        Parts per segment in ``approx`` mode.
    approx_error : float, optional
        ``approx`` mode: each segment takes the parts that keep every pixel within this error of
        the exact image (`bivar.core.integrate.approx_parts`) instead of `n_parts`;
        ``stats.approx_bound`` is the bound reached (above it only where segments were capped,
        ``stats.approx_capped``).
    stats : RenderStats, optional
        Filled in with counts and timings when given.
    progress : callable, optional
        ``progress(stage, fraction)`` as the render goes (stages: "trace",
        "integrate", "composite").
    brick : bivar.core.bricks.Brick, optional
        Sort-last rendering of one brick of a k-d partition: ``mesh`` is the brick's
        cells and only the segments whose midpoint lies in the brick's box are kept
        (`bivar.core.bricks`: the composite of all bricks is this image of the whole).

    Returns
    -------
    (height, width, 4) float32, premultiplied linear RGBA, row 0 at the top.
    """
    if mode not in MODES:
        raise ValueError(f"unknown mode {mode!r}; expected one of {', '.join(MODES)}")
    stats = stats if stats is not None else RenderStats()
    clock = start = time.perf_counter()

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
    if brick is not None:   # whole segments, each owned by the brick holding its midpoint
        from .bricks import owned_segments
        segments = owned_segments(segments, origins, directions, brick)
    stats.segments = len(segments)
    check_segments_memory(stats.segments, min(stats.segments, SEGMENTS_PER_BATCH))
    stats.seconds["trace"] = time.perf_counter() - clock

    # Entry and exit values of every segment first (32 bytes each), so that the
    # integration's whole cost is checked before any of it starts; then the
    # heavy per-segment arrays (positions, gradients, colours) a batch of whole
    # rays at a time, so memory stays bounded however many segments there are.
    clock = time.perf_counter()
    interpolate = TetInterpolator(visible)
    s_f, g_f, s_b, g_b = (np.empty(len(segments)) for _ in range(4))
    batches = ray_batches(segments.ray, SEGMENTS_PER_BATCH)
    for part in batches:
        o, d = origins[segments.ray[part]], directions[segments.ray[part]]
        s_f[part], g_f[part], _ = interpolate(segments.tet[part], o + segments.l_in[part, None] * d)
        s_b[part], g_b[part], _ = interpolate(segments.tet[part], o + segments.l_out[part, None] * d)
    if mode == "approx" and approx_error is not None:
        # Every ray through the mesh is a chord of its bounding box (a brick's rays too).
        points = np.asarray(mesh.points, float)
        diagonal = float(np.linalg.norm(points.max(axis=0) - points.min(axis=0))) if len(points) else 1.0
        n_parts, bound, capped = approx_parts(tf, s_f, g_f, s_b, g_b, approx_error, diagonal or 1.0)
        pixel_bound = np.bincount(segments.ray, weights=segments.length / tf.unit_distance * bound,
                                  minlength=camera.n_rays)
        stats.approx_bound = float(pixel_bound.max()) if len(pixel_bound) else 0.0
        stats.approx_capped = int(capped.sum())
        stats.approx_parts = float(n_parts.mean()) if len(n_parts) else 0.0
    cost = segment_costs(tf, mode, n_parts, s_f, s_b, g_f, g_b)
    check_segment_cost(tf, mode, n_parts, cost)
    per_segment = np.ndim(n_parts) > 0
    # The whole render's time: what it took so far, the integration from a timed sample of the
    # segments, their shading and compositing (refused here when over the limit).
    lengths = segments.length
    stats.estimated_seconds = check_sampled_time(
        lambda i: integrate_segments(tf, lengths[i], s_f[i], g_f[i], s_b[i], g_b[i], mode=mode,
                                     n_parts=n_parts[i] if per_segment else n_parts),
        len(segments), integration_what(len(segments), mode, float(cost.sum())), segment_advice(mode),
        per_item=SECONDS_PER_SHADED_SEGMENT, calls=len(batches), seconds_so_far=time.perf_counter() - start)
    stats.seconds["integrate"] = time.perf_counter() - clock     # interpolation (and the sample) count here
    stats.seconds["composite"] = 0.0

    color = np.zeros((camera.n_rays, 3))
    through = np.ones(camera.n_rays)
    report("integrate", 0.0)
    for part in batches:
        clock = time.perf_counter()
        ray, length = segments.ray[part], segments.length[part]
        d = directions[ray]
        middle = origins[ray] + (0.5 * (segments.l_in[part] + segments.l_out[part]))[:, None] * d
        _, _, grad_mid = interpolate(segments.tet[part], middle)
        done, total = part.start, max(len(segments), 1)
        tau, rgb = integrate_segments(
            tf, length, s_f[part], g_f[part], s_b[part], g_b[part], mode=mode,
            n_parts=n_parts[part] if per_segment else n_parts, progress=lambda fraction: report("integrate", (done + fraction * len(length)) / total))
        stats.seconds["integrate"] += time.perf_counter() - clock
        clock = time.perf_counter()
        rgb, alpha = shade_segments(tf, rgb, tau, grad_mid, d)
        first, last = int(ray[0]), int(ray[-1]) + 1      # a batch holds whole rays
        color[first:last], through[first:last] = composite_front_to_back(ray - first, last - first, rgb,
                                                                         1.0 - alpha)
        stats.seconds["composite"] += time.perf_counter() - clock
    report("composite", 1.0)
    image = np.concatenate([color, (1.0 - through)[:, None]], axis=1)
    image = image.reshape(camera.height, camera.width, 4).astype(np.float32)
    check_finite_image(image, "the CPU reference")
    return image


def threshold_depth(mesh: TetMesh, tf: TransferFunction, camera: Camera, threshold: float, *,
                    mode: str = "analytic", n_parts: int = 10, start=None, end=None,
                    iterations: int = 60) -> np.ndarray:
    """The first view depth along each pixel's ray where the composited opacity reaches `threshold`.

    The opacity accumulated from the eye to distance l is ``1 - T(l)``, T the
    product of ``1 - alpha_k`` over the ray's segments in front of l (the
    spec's front-to-back composite of the image's alpha), the segment that
    holds l cut there: its optical depth integrated exactly from its entry to
    l, its silhouette factor that of the whole segment. The crossing segment
    is found from the segments' composite, the point inside it by bisection
    on the cut segment's integral (`iterations` halvings of its length).

    Parameters
    ----------
    threshold : float in (0, 1)
    start, end : (n_rays,) distances along the rays, optional
        Where the rays begin and end (a camera's clip range, scene surfaces).

    Returns
    -------
    (height, width) float64 view depth (distance x the ray's cosine to the
    view axis), row 0 at the top; inf where the opacity never reaches the
    threshold.
    """
    if not 0.0 < threshold < 1.0:
        raise ValueError(f"the depth threshold must lie between 0 and 1 (exclusive), got {threshold}")
    check_image_cost(camera.width, camera.height, "cpu")
    keep = visible_cells(mesh, tf, mode)
    visible = replace(mesh, tets=mesh.tets[keep], degenerate=mesh.degenerate[keep])
    segments = trace_camera(visible, camera)
    origins, directions = camera.rays()
    ray, tet, l_in, l_out = segments.ray, segments.tet, segments.l_in, segments.l_out
    if start is not None:
        l_in = np.maximum(l_in, np.asarray(start, float)[ray])
    if end is not None:
        l_out = np.minimum(l_out, np.asarray(end, float)[ray])
    live = l_out > l_in
    ray, tet, l_in, l_out = ray[live], tet[live], l_in[live], l_out[live]
    o, d = origins[ray], directions[ray]
    fields = TetInterpolator(visible)
    s_f, g_f, _ = fields(tet, o + l_in[:, None] * d)
    s_b, g_b, _ = fields(tet, o + l_out[:, None] * d)
    _, _, grad = fields(tet, o + (0.5 * (l_in + l_out))[:, None] * d)
    tau, rgb = integrate_segments(tf, l_out - l_in, s_f, g_f, s_b, g_b, mode=mode, n_parts=n_parts)
    _, alpha = shade_segments(tf, rgb, tau, grad, d)
    _, silhouette = shade_segments(tf, rgb, np.full_like(tau, np.inf), grad, d)   # alpha of an opaque segment
    before = transmittance_in_front(ray, camera.n_rays, 1.0 - alpha)   # T in front of each segment
    after = before * (1.0 - alpha)
    limit = 1.0 - threshold
    crossing = (before > limit) & (after <= limit)
    depth = np.full(camera.n_rays, np.inf)
    index = np.flatnonzero(crossing)
    index = index[np.r_[True, ray[index][1:] != ray[index][:-1]]] if len(index) else index   # first per ray
    if len(index):
        k_ray, target = ray[index], 1.0 - limit / before[index]   # the cut segment's alpha at the crossing
        lo, hi = l_in[index].copy(), l_out[index].copy()
        entry, kt, ko, kd = l_in[index], tet[index], o[index], d[index]
        sf, gf, factor = s_f[index], g_f[index], silhouette[index]
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            s_m, g_m, _ = fields(kt, ko + mid[:, None] * kd)
            tau_m, _ = integrate_segments(tf, mid - entry, sf, gf, s_m, g_m, mode=mode,
                                          n_parts=n_parts)
            passed = factor * -np.expm1(-tau_m) >= target
            hi, lo = np.where(passed, mid, hi), np.where(passed, lo, mid)
        forward = camera.basis()[0]
        depth[k_ray] = 0.5 * (lo + hi) * (kd @ forward)
    return depth.reshape(camera.height, camera.width)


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
