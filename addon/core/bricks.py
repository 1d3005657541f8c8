"""Sort-last bricks: a k-d partition of a mesh, each brick's share of every ray, and the
front-to-back composite of the brick images.

Ownership, not clipping
-----------------------
Each brick renders the cells that overlap its box, but of the segments those cells give
it keeps only the ones whose *midpoint* lies in its box (half-open: ``lo <= x < hi``,
the outer faces at infinity, so every point of space is in exactly one brick). A cell
that crosses a brick face therefore appears in both bricks, and each of its segments is
counted by exactly one of them, whole. Clipping the segments at the brick faces instead
would be exact for the integral of a linear segment, but not for what the renderer does
with a segment as a unit: the shading and silhouette terms use the gradient at the
segment's midpoint, ``approx`` mode cuts each segment into N parts and ``1d`` reads a
pre-integrated table, so a segment cut in two would shade and integrate differently.
Whole segments give the single-machine image but for the order of the sums:

- a brick traces and integrates its segments bit for bit as the whole mesh does (its
  points keep their global order, so every canonical face plane is the same);
- the midpoint is computed as the reference computes it, ``o + 0.5 (l_in + l_out) d``,
  which is monotone in ``l`` along a ray, so along every ray the owned segments come
  brick by brick in the k-d order from the camera (`KdPartition.order`);
- the only difference is that the brick images are composited ("over") from float32
  images instead of one float64 running product per ray: a few float32 roundings per
  pixel per brick, below :data:`BRICK_TOLERANCE`.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .mesh import TetMesh

#: Max abs difference allowed between the composite of the bricks and the one-process
#: image, per channel. Each brick image is rounded to float32 once (half an ulp, 6e-8 of
#: a value <= 1) and each "over" adds a few more such roundings: k = 8 bricks stay below
#: 1e-6; 1e-5 (the issue's bound) leaves a factor 10.
BRICK_TOLERANCE = 1e-5

# Cells within this fraction of the mesh's size of a brick's box count as overlapping it:
# a segment lying in a face plane at a brick face has its midpoint rounded to either side, and
# the GL walk computes midpoints in float32 (cell frame, a few ulps of the mesh's size: 2e-7).
_OVERLAP_MARGIN = 1e-6


@dataclass(frozen=True)
class Brick:
    """One k-d leaf: its half-open box (outer faces at +-inf) and the mesh cells overlapping it."""

    index: int
    lo: np.ndarray
    hi: np.ndarray
    cells: np.ndarray

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(k,) bool: the points of (k, 3) ``points`` in this brick (``lo <= x < hi``)."""
        return np.all((points >= self.lo) & (points < self.hi), axis=1)


@dataclass(frozen=True)
class KdPartition:
    """The bricks and the tree that orders them: ``nodes[i] = (axis, split, left, right)``,
    a child ``>= 0`` a node index, ``< 0`` the brick ``-1 - child``; the root is node 0
    (or, with one brick, no nodes)."""

    bricks: tuple
    nodes: tuple

    def order(self, camera) -> list:
        """Brick indices front to back along every ray of ``camera``."""
        if not self.nodes:
            return [0]
        eye, forward = np.asarray(camera.position, float), camera.basis()[0]
        order = []

        def visit(child):
            if child < 0:
                order.append(-1 - child)
                return
            axis, split, left, right = self.nodes[child]
            # Perspective: the side the eye is on comes first (a ray from the eye may cross
            # the plane once, from there). Orthographic: the side the rays come from.
            near_left = forward[axis] > 0 if camera.is_ortho else eye[axis] < split
            for part in ((left, right) if near_left else (right, left)):
                visit(part)
        visit(0)
        return order


def kd_tree(centroid: np.ndarray, extent_lo: np.ndarray, extent_hi: np.ndarray, k: int) -> tuple:
    """``(nodes, leaves)`` of a k-d tree of ``k`` leaves over the points ``centroid`` (n, 3): each
    cut at the quantile of the points along the widest axis of its box that gives each side its
    share of the leaves (the box's infinite faces taken at the extent of (n, 3) ``extent_lo`` /
    ``extent_hi``, the cells' boxes). ``nodes`` as `KdPartition.nodes`, ``leaves`` the (lo, hi) boxes."""
    if not 1 <= int(k) <= 4096:
        raise ValueError(f"bricks {k!r}: give a whole number from 1 to 4,096")
    nodes, leaves = [], []

    def build(cells, lo, hi, count):
        if count == 1:
            leaves.append((np.asarray(lo), np.asarray(hi)))
            return -len(leaves)
        finite_lo = np.where(np.isfinite(lo), lo, extent_lo[cells].min(axis=0) if len(cells) else 0.0)
        finite_hi = np.where(np.isfinite(hi), hi, extent_hi[cells].max(axis=0) if len(cells) else 0.0)
        axis = int(np.argmax(finite_hi - finite_lo))
        left_count = count // 2
        values = centroid[cells, axis]
        split = float(np.quantile(values, left_count / count)) if len(values) else float(
            0.5 * (finite_lo[axis] + finite_hi[axis]))
        node = len(nodes)
        nodes.append(None)
        left_hi, right_lo = hi.copy(), lo.copy()
        left_hi[axis], right_lo[axis] = split, split
        on_left = values < split
        left = build(cells[on_left], lo, left_hi, left_count)
        right = build(cells[~on_left], right_lo, hi, count - left_count)
        nodes[node] = (axis, split, left, right)
        return node

    build(np.arange(len(centroid)), np.full(3, -np.inf), np.full(3, np.inf), int(k))
    return tuple(nodes), leaves


def kd_partition(mesh: TetMesh, k: int) -> KdPartition:
    """``k`` bricks, split at cell-centroid quantiles along the widest axis of each box, so
    each holds about ``1/k`` of the cells (plus those crossing its faces)."""
    points = np.asarray(mesh.points, dtype=np.float64)
    corners = points[np.asarray(mesh.tets, dtype=np.int64)]
    cell_lo, cell_hi = corners.min(axis=1), corners.max(axis=1)
    nodes, leaves = kd_tree(corners.mean(axis=1), cell_lo, cell_hi, k)
    margin = overlap_margin(points.min(axis=0), points.max(axis=0)) if len(points) else 0.0
    bricks = []
    for index, (lo, hi) in enumerate(leaves):
        overlap = np.all((cell_hi >= lo - margin) & (cell_lo <= hi + margin), axis=1)
        bricks.append(Brick(index, lo, hi, np.flatnonzero(overlap)))
    return KdPartition(tuple(bricks), nodes)


def overlap_margin(lo, hi) -> float:
    """How far outside a brick's box a cell may lie and still count as overlapping it (a
    fraction of the mesh's size: a segment in a face plane at a brick face rounds to either side)."""
    return _OVERLAP_MARGIN * float(np.max(np.asarray(hi, float) - np.asarray(lo, float), initial=0.0))


def brick_mesh(mesh: TetMesh, cells: np.ndarray) -> TetMesh:
    """The sub-mesh of ``cells``, with only the points they use, renumbered in their global
    order (so every face's sorted point indices, hence its canonical plane, are the same),
    in the whole mesh's frame (`keep_frame`)."""
    tets = np.asarray(mesh.tets, dtype=np.int64)[cells]
    used = np.unique(tets)                       # ascending: the renumbering keeps the order
    part = replace(mesh, points=np.ascontiguousarray(mesh.points[used]), tets=np.searchsorted(used, tets),
                   scalar=mesh.scalar[used], gradient=mesh.gradient[used], gmag=mesh.gmag[used],
                   degenerate=np.asarray(mesh.degenerate)[cells], notes=list(mesh.notes))
    points = np.asarray(mesh.points, np.float64)
    return keep_frame(part, points.min(axis=0), points.max(axis=0)) if len(points) else part


def keep_frame(part: TetMesh, lo, hi) -> TetMesh:
    """``part`` with two points no cell uses appended, at the corners ``lo`` and ``hi`` of the
    whole mesh's bounding box.

    Both renderers take their frame from the bounding box of a mesh's points: the GL
    planner puts its float32 cell frame's origin at the box's centre and scales its
    tolerances (the entry slack, exit ties, the near plane) by its diagonal, the CPU
    tracer its margins. With the whole box a brick's cells get the float32 records, and
    their segments the numbers, of the same cells in the whole mesh and in every other
    brick holding them: so each segment's midpoint, hence its owner, is one number for
    all of them. Appended last, the corners keep the cells' point order."""
    if len(part.points) == 0:
        return part
    corners = np.array([lo, hi], np.float64)
    first = [0, 0]
    return replace(part, points=np.concatenate([np.asarray(part.points, np.float64), corners]),
                   scalar=np.concatenate([part.scalar, part.scalar[first]]),
                   gradient=np.concatenate([part.gradient, part.gradient[first]]),
                   gmag=np.concatenate([part.gmag, part.gmag[first]]))


def owned_segments(segments, origins: np.ndarray, directions: np.ndarray, brick: Brick):
    """The segments whose midpoint (as the reference computes it) lies in ``brick``."""
    from .raycast import RaySegments

    middle = origins[segments.ray] + (0.5 * (segments.l_in + segments.l_out))[:, None] * directions[segments.ray]
    keep = brick.contains(middle)
    return RaySegments(segments.ray[keep], segments.tet[keep], segments.l_in[keep], segments.l_out[keep],
                       n_rays=segments.n_rays)


def composite_bricks(images: list) -> np.ndarray:
    """Front-to-back "over" of premultiplied RGBA images (the nearest first), as float32."""
    color = np.zeros(images[0].shape[:-1] + (3,), dtype=np.float64)
    through = np.ones(images[0].shape[:-1], dtype=np.float64)
    for image in images:
        image = np.asarray(image, dtype=np.float64)
        color += through[..., None] * image[..., :3]
        through *= 1.0 - image[..., 3]
    return np.concatenate([color, (1.0 - through)[..., None]], axis=-1).astype(np.float32)
