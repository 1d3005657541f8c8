"""What a GPU frame will cost: per-frame features and a cost model fitted to frames timed on this machine.

The two paths spend their time on different things (docs/performance.md):

- projected tetrahedra: the vertex stage and rasterization of every drawn
  cell (``cells``), and one fragment per pixel a drawn cell covers
  (``fragments``), each integrating one segment (``units`` of work each);
- rays: the entry layers (the boundary ``faces`` rasterized: those that
  reach a pixel centre, `bivar.plan.RayPlan.faces`; the image's
  ``pixels`` copied, per layer), one step per cell a ray walks through
  (``visits``: every drawable cell it crosses, culled or not), and the
  drawn cells' segments integrated.

Fragments and visits are counted without drawing: by Cauchy's formula the
mean projected area of a convex cell over all directions is a quarter of its
surface ``S``, so an orthographic view sees it cover ``S / 4`` times the
pixels per unit area. A perspective view sees it as a sphere of that cross
section (radius ``r``, ``pi r^2 = S / 4``) at the centroid's distance ``d``: a
solid angle of ``2 pi (1 - sqrt(1 - r^2 / d^2))``, which is Cauchy's
``S / (4 d^2)`` far from the eye and at most a hemisphere next to it (the
whole image where ``d < r``); at most the image. ``units`` is the
integrator's work per segment (`bivar.core.limits.segment_costs`: pieces x
widgets, parts x widgets, knots), averaged over a sample of the drawn cells
with a typical segment through each (`typical_segments`).

`CostModel` is linear in these features, one set of coefficients per path
and mode, fitted (non-negative least squares, relative error) to frames timed
on the running machine (`bivar.gl.calibrate`); nothing here holds a timing.
What the features miss of a transfer function's cost (quadrature, the
widgets every fragment loops over) is learnt from its own first frame: each
frame drawn with the model is observed (`CostModel.observe`), and later frames of the same
mesh, transfer function, mode and path are scaled by how far that one was off. Where the other path
was predicted close to the drawn one, auto draws the next frame with it (`CostModel.untried`), so that
from the third frame on it goes by both paths' own times.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.integrate import approx_parts
from ..core.limits import segment_costs

#: Drawn cells whose value boxes give the mean work per segment.
UNIT_SAMPLE = 2048
#: The cells whose footprints estimate a frame's fragments and visits in a bigger mesh, the sums scaled to
#: all (`footprint_sample`): the whole Blunt Fin's took 35 ms a frame, which a viewport tile cannot spare.
FOOTPRINT_CELLS = 32768


def footprint_sample(cells) -> tuple:
    """(index, centroids, surfaces) of the cells whose footprints stand for all: one drawn at random (a fixed
    seed) from each of `FOOTPRINT_CELLS` equal runs of the cells, or all where there are fewer. Not every
    k-th cell: the LOx 616k grid's order made every 18th cell's footprints 8% more than all cells'. Measured
    at 1280x720, whole and in rows of 48, against all cells' sums: the Blunt Fin within 1% whole and 1-5%
    in rows, the LOx 616k 1.5% and 1.6-4%; 4-11 ms a frame instead of 40-80."""
    n = len(cells.surfaces)
    index = np.arange(n)
    if n > FOOTPRINT_CELLS:   # one cell at random from each of FOOTPRINT_CELLS equal runs of the cells
        edges = np.linspace(0, n, FOOTPRINT_CELLS + 1).astype(np.int64)
        index = edges[:-1] + (np.random.default_rng(0).random(FOOTPRINT_CELLS) * np.diff(edges)).astype(np.int64)
    return index, cells.centroids[index], cells.surfaces[index]
#: A frame is predicted no faster than this (ms): timers, the pass's fixed work, the read-back.
FLOOR_MS = 1.0
#: Auto draws a variant once on the path it has not drawn it with where the model puts that path within
#: this factor of the drawn one (a fit's error on one scene: 0.6-1.5x on the samples): a wrong pick by a
#: cold prediction is otherwise kept for every later frame, since one miss scales both paths alike.
TRY_WITHIN = 1.5
#: What a widget's profile costs the shader beside a linear one's (Gaussians: an erf, sine bands: sin and cos).
WIDGET_WEIGHTS = {"gaussian": 3.0, "sine_bands": 2.0}
#: A frame that takes more than this many times the cost model's prediction (or less than its inverse)
#: says so in ``stats.method_reason`` (the issue's bound on the estimates is 3x).
MISS_NOTED = 3.0


@dataclass
class FrameFeatures:
    """The counts a frame's cost follows (see the module docstring)."""

    cells: float          # drawn cells
    fragments: float      # pixels covered by drawn cells, summed over them
    visits: float         # pixels covered by drawable cells, summed over them (the walk's steps)
    pixels: float         # pixels of the drawn region the mesh's bounding box covers
    faces: float          # boundary faces the entry layers draw (`RayPlan.faces`)
    units: float          # mean integration work per segment

    def terms(self, method: str) -> np.ndarray:
        """The model's terms for `method` ("pt" or "rays"), in `CostModel` coefficient order."""
        if method == "pt":
            return np.array([1.0, self.cells, self.fragments, self.fragments * self.units])
        return np.array([1.0, self.faces + self.pixels, self.visits, self.fragments * self.units])


def covered_fragments(planner, view, A, t, keep) -> tuple:
    """(fragments of the `keep` cells, fragments of every drawable cell): Cauchy's estimate (the module
    docstring), summed over `footprint_sample`'s cells and scaled to all. Near an eye inside the
    mesh ``S / (4 d^2)`` counts each cell as covering the whole image: on 6^3 and 8^3 grids at 128-157
    pixels it counted 2.7-2.8x the cells the walk visited, the solid angle 1.3x (cameras outside: 0.85x
    and 0.84x)."""
    cells = planner.cells
    index, centroids, area = planner.footprint_sample()   # mesh frame, from the cell pass
    keep, drawable = keep[index], cells.drawable[index]
    forward, right, up = (np.asarray(v, float) for v in view.basis())
    A = np.asarray(A, float)
    world = centroids @ A.T + (t - np.asarray(view.position, float))
    depth, x, y = world @ forward, world @ right, world @ up
    sx, sy = view.proj
    x0, y0, w, h = view.rect
    scale = abs(float(np.linalg.det(A))) ** (2.0 / 3.0)   # areas in world units
    density = (0.5 * sx * view.width) * (0.5 * sy * view.height)   # pixels per unit area at depth 1
    if view.is_ortho:
        pixels = 0.25 * scale * area * density
        ndc_x, ndc_y = x * sx, y * sy
        seen = np.ones(len(depth), bool)
    else:
        near = 1e-6 * planner.cells.diagonal * float(np.linalg.norm(A, 2))
        seen = depth > near
        safe = np.where(seen, depth, 1.0)
        ndc_x, ndc_y = x * sx / safe, y * sy / safe
        r2 = 0.25 * scale * area / np.pi                       # the sphere of the same mean cross section
        d2 = np.einsum("ij,ij->i", world, world)
        with np.errstate(divide="ignore", invalid="ignore"):
            solid = 2.0 * np.pi * (1.0 - np.sqrt(np.clip(1.0 - r2 / d2, 0.0, 1.0)))
        pixels = np.where(d2 > r2, solid * density, np.inf)   # density: pixels per steradian at the centre
    cx, cy = view.ndc_shift
    px = (ndc_x - cx + 1.0) * 0.5 * view.width
    py = (ndc_y - cy + 1.0) * 0.5 * view.height
    # A cell's outline reaches about sqrt(pixels) / 2 from its centroid: those near the region count.
    pixels = np.minimum(pixels, float(w * h))
    reach = np.sqrt(pixels)
    seen &= (px + reach >= x0) & (px - reach <= x0 + w) & (py + reach >= y0) & (py - reach <= y0 + h)
    pixels = np.where(seen, pixels, 0.0)
    share = len(cells.surfaces) / max(len(area), 1)
    return share * float(pixels[keep].sum()), share * float(pixels[drawable].sum())


def typical_segments(cells, index) -> tuple:
    """(s_front, s_back, g_front, g_back) of a typical segment through each of the cells `index`: across the
    middle of its value box, each field changing by its gradient times a ray's mean chord through the cell
    (Cauchy: 4 V / S), at most the box.

    The box's own diagonal is the longest segment a cell can have: with it, approx mode's error bound
    was predicted 3.5-5.8x the time its first frames took, in frames with dense bands
    (benchmarks/bench_cost_model.py, docs/performance.md). Half the chord's change (a mean |cos| over
    directions) predicted others 0.2-0.3x."""
    rec = cells.records[index]
    p = rec[:, :12].reshape(-1, 4, 3).astype(float)
    e1, e2, e3 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]
    volume = np.abs(np.einsum("ij,ij->i", e1, np.cross(e2, e3))) / 6.0
    chord = 4.0 * volume / np.maximum(cells.surfaces[index], 1e-300)
    out = []
    for k, (lo, hi) in ((28, cells.boxes[:2]), (32, cells.boxes[2:])):
        lo, hi = np.asarray(lo, float)[index], np.asarray(hi, float)[index]
        span = np.minimum(chord * np.linalg.norm(rec[:, k:k + 3].astype(float), axis=1), hi - lo)
        middle = 0.5 * (lo + hi)
        out += [middle - 0.5 * span, middle + 0.5 * span]
    return tuple(out)


def segment_units(planner, tf, mode: str, n_parts: int, approx_error, keep) -> float:
    """Mean integration work of a typical segment (`typical_segments`) through the drawn cells (pieces, parts
    or knots x widgets)."""
    index = np.flatnonzero(keep)
    if len(index) == 0:
        return 0.0
    if len(index) > UNIT_SAMPLE:
        index = index[np.linspace(0, len(index) - 1, UNIT_SAMPLE).astype(np.int64)]
    s_min, s_max, g_min, g_max = typical_segments(planner.cells, index)
    parts = n_parts
    if mode == "approx" and approx_error is not None:
        parts = approx_parts(tf, s_min, g_min, s_max, g_max, approx_error,
                             planner.cells.diagonal)[0]
    # Every fragment also loops over the widgets (the shader's widget_on tests and breakpoints).
    loops = len(tf.widgets) if mode != "1d" else 0
    units = float(np.mean(segment_costs(tf, mode, parts, s_min, s_max, g_min, g_max)))
    lit = [w for w in tf.widgets if w.opacity > 0]
    if mode != "1d" and lit:
        units *= sum(WIDGET_WEIGHTS.get(w.kind, 1.0) for w in lit) / len(lit)
    return units + loops


class CostModel:
    """Milliseconds of a frame from its `FrameFeatures`, per path; `fit` it to timed frames."""

    def __init__(self, coefficients: dict | None = None):
        self.coefficients = {m: np.asarray(c, float) for m, c in (coefficients or {}).items()}
        self._scale = {}   # variant key -> measured / predicted of its last frame

    def _raw(self, features: FrameFeatures, method: str, mode: str) -> float:
        return max(FLOOR_MS, float(features.terms(method) @ self.coefficients[f"{method}/{mode}"]))

    def predict(self, features: FrameFeatures, method: str, mode: str, variant=None) -> float:
        """Predicted ms of a frame on `method` ("pt", "rays") in `mode`; `variant` (a hashable key of
        the mesh, transfer function and settings) applies what its earlier frames taught."""
        scale = self._scale.get((variant, method, mode))
        if scale is None:
            # Not drawn on this path yet: the other path's miss, which is mostly the machine's (its load, a
            # model fitted on a quieter day). Scaling one path alone made auto leave a path 4x slower than
            # predicted for one that was as slow (PT 5.3 s after rays 3.6 s, predicted 0.84 s).
            scale = next((v for (var, _, md), v in self._scale.items() if var == variant and md == mode), 1.0)
        return self._raw(features, method, mode) * scale

    def observe(self, features: FrameFeatures, method: str, mode: str, variant, measured_ms: float) -> None:
        """Learn from a frame drawn: later frames of `variant` on `method` (and on the other path, until it
        is drawn) are scaled by its miss."""
        if self.knows(method, mode) and measured_ms > 0:
            self._scale[(variant, method, mode)] = measured_ms / self._raw(features, method, mode)

    def untried(self, variant, mode: str, predicted: dict) -> str | None:
        """The path to draw `variant` with next to learn its cost: the one no frame of it was drawn with,
        where the other was and `predicted` puts it within TRY_WITHIN of that one; else None."""
        drawn = {m for (v, m, md) in self._scale if v == variant and md == mode}
        if variant is None or len(drawn) != 1 or not {"pt", "rays"} <= set(predicted):
            return None
        other = "rays" if "pt" in drawn else "pt"
        return other if predicted[other] <= TRY_WITHIN * predicted[drawn.pop()] else None

    def observe_frame(self, stats, mode: str, variant, *, refit: str, learn: bool = True) -> None:
        """After a frame drawn with this model's prediction (``stats.features``, ``stats.predicted_ms``):
        `observe` what it took (with `learn`), and add to ``stats.method_reason`` how far it was off where
        that is more than MISS_NOTED (a model kept from a quieter day or another machine's load chooses
        from stale numbers), with `refit`, how to fit it again on this backend."""
        if stats.features is None:
            return
        measured = 1e3 * stats.frame
        if stats.predicted_ms > 0 and not 1.0 / MISS_NOTED <= measured / stats.predicted_ms <= MISS_NOTED:
            stats.method_reason += (f"; the frame took {measured / stats.predicted_ms:.1f}x the cost model's "
                                    f"{stats.predicted_ms:.0f} ms ({refit} refits it here)")
        if learn:
            self.observe(stats.features, stats.method, mode, variant, measured)

    def knows(self, method: str, mode: str) -> bool:
        return f"{method}/{mode}" in self.coefficients

    @classmethod
    def fit(cls, samples) -> "CostModel":
        """From ``[("method/mode", FrameFeatures, measured ms)]``: per path and mode the non-negative
        coefficients minimizing the squared relative error (every term costs time, none saves it)."""
        out = {}
        for key in sorted({k for k, _, _ in samples}):
            rows = [(f.terms(key.split("/")[0]), ms) for k, f, ms in samples if k == key]
            X = np.array([r for r, _ in rows])
            y = np.array([ms for _, ms in rows])
            out[key] = nonnegative_lstsq(X / y[:, None], np.ones(len(y)))
        return cls(out)


def nonnegative_lstsq(X, y, rounds: int = 20) -> np.ndarray:
    """Least squares ``X c ~ y`` with ``c >= 0``: terms whose coefficient comes out negative are
    dropped and the rest refitted (the models have 4 terms: a few rounds settle it)."""
    active = np.ones(X.shape[1], bool)
    coef = np.zeros(X.shape[1])
    for _ in range(rounds):
        coef[:] = 0.0
        coef[active] = np.linalg.lstsq(X[:, active], y, rcond=None)[0]
        if (coef >= 0).all():
            return coef
        active &= coef > 0
    return np.maximum(coef, 0.0)
