"""Fitting the cost model (`bivar.plan.cost`) to frames timed on this machine, for either GPU backend.

`calibrate` times a small set of scenes on both paths, in every mode, with
any renderer that draws a frame into `FrameStats` (`bivar.gl.GLRenderer`,
`bivar.blender.gpu_pass.GPUPass`): Freudenthal grids of 1.3k and 16k cells,
48x48 and 128x128 images, a cheap transfer function (one wide box) and a
dear one (a Gaussian, dense bands and a trapezoid, with a 1D table), cameras
outside and inside the mesh; a 48k-cell grid at 64x64, whose cells cover a
pixel or two (without it the fit put projected tetrahedra's fragments on
their cells, and predicted the Blunt Fin's first PT frames in Blender at
1.7-2.7x their time, now 1.4-1.9x; on moderngl its rays at 0.52-0.65x, now
0.88-1.36x, at 256x256 and 512x512); and, for the ray path only, a 162k-cell grid at
192x192 with each transfer function, whose tables outgrow the caches as real
meshes' do (its PT frames would cost seconds; the small scenes fit PT within
2x). Without the cheap one there, the fit put the dear one's integration on
the walk's visits, and predicted the ray path of the samples' cheaper
transfer functions 1.3-1.8x too slow (auto then took PT where rays was
1.2-1.7x faster: the Blunt Fin and LOx 616k, analytic). Each frame's measured
time and features make one row of the least-squares fit; a ray frame's row
counts the cells its rays did visit (the walk's report), not the estimate,
which is near for cameras outside the mesh and 1.3x for an eye inside it
(Cauchy's formula alone counted 2.8x there; fitted to that, the walk's cost
went onto the pixels, and the samples' 512x512 frames were predicted 3x too
fast). Frames of other sizes, meshes and transfer functions are then
predicted from the same features (tests/gl/test_gl_cost_model.py and
tests/blender/test_blender_cost_model.py check them within 3x).

A fitted model is kept in the user's cache folder (`cache_folder`: ``$BIVAR_CACHE_DIR``,
``$XDG_CACHE_HOME/bivar`` or ``~/.cache/bivar``) under a name made from what it was fitted on (the backend
and its GPU, passed in by the backend: `model_path`), the scenes and
`MODEL_VERSION`, so later processes on this machine skip the timing.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path

import numpy as np

from ..core.camera import Camera, orbit_camera
from ..core.integrate import MODES
from ..core.mesh import build_mesh
from ..core.tetrahedralize import freudenthal_structured
from ..core.transfer import parse_transfer_function
from .cost import CostModel
from .planner import FrameStats
from .view import View

#: Bumped when the features or the fit change (a kept model of another version is timed again).
MODEL_VERSION = 10
#: (grid cells per side, image side, transfer function, camera, paths) of the timed scenes.
BOTH, RAYS = ("pt", "rays"), ("rays",)
SCENES = ((6, 48, "cheap", "outside", BOTH), (6, 128, "dear", "inside", BOTH), (14, 48, "dear", "outside", BOTH),
          (14, 128, "cheap", "outside", BOTH), (20, 64, "cheap", "outside", BOTH), (30, 192, "dear", "outside", RAYS),
          (30, 192, "cheap", "outside", RAYS))
_T1D = {"s": [0.0, 0.3, 0.5, 0.8, 1.2], "rgba": [[0, 0, 0, 0], [1, 0.4, 0, 3], [0.2, 0.5, 1, 1],
                                                  [1, 1, 1, 4], [0, 0, 0, 0]]}
_TFS = {
    "cheap": [{"type": "box", "s": [-1.0, 3.0], "g": [0.0, 9.0], "color": [1, 0.5, 0.1], "opacity": 1.0}],
    "dear": [{"type": "gaussian", "center": [0.6, 1.3], "sigma": [0.1, 0.3], "color": [0.2, 0.6, 1], "opacity": 8.0},
             {"type": "triangle_bands", "s": [0.0, 1.5], "g": [0.0, 9.0], "period": 0.1, "phase": 0.05,
              "half_width": 0.02, "color": [1, 1, 1], "opacity": 20.0},
             {"type": "trapezoid", "s": [0.1, 1.2], "top": [0.45, 0.6], "g": [0.0, 9.0], "color": [0.3, 1, 0.4],
              "opacity": 4.0}],
}


def grid(n: int):
    """The unit cube as an n^3 Freudenthal grid with a curved field (value, gradient and its
    magnitude all vary)."""
    axis = np.linspace(0.0, 1.0, n + 1)
    k, j, i = np.meshgrid(axis, axis, axis, indexing="ij")
    points = np.stack([i.ravel(), j.ravel(), k.ravel()], axis=1)
    field = points[:, 0] + 0.5 * points[:, 1] * points[:, 2] + 0.3 * np.sin(3 * points[:, 2])
    return build_mesh(points, freudenthal_structured((n + 1,) * 3, points), field, scalar_name="f")


def scene_camera(where: str, size: int) -> Camera:
    if where == "inside":
        return Camera([0.45, 0.4, 0.42], [1.0, 0.9, 0.6], [0, 0, 1], fov_y=70.0, width=size, height=size)
    return Camera([2.5, -1.7, 1.9], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=35.0, width=size, height=size)


def timed(renderer, tf, camera, *, method: str, mode: str, repeats: int = 1, **options) -> tuple:
    """(features, the fastest of `repeats` frames' ms) after one untimed frame (compilation), each timed
    frame at a new view (the camera turned a degree more: projected tetrahedra sort and pack again, as
    for any new view; at the same view they would reuse the order); a ray frame's features with the
    visits its walk reported."""
    renderer.render(tf, View.from_camera(camera), method=method, mode=mode, **options)
    best, features = np.inf, None
    for turn in range(repeats):
        stats = FrameStats()
        renderer.render(tf, View.from_camera(orbit_camera(camera, 1.0 + turn)), method=method, mode=mode,
                        stats=stats, **options)
        best, features = min(best, 1e3 * stats.frame), stats.features
        if stats.method == "rays":
            features = dataclasses.replace(features, visits=float(stats.cells_visited))
    return features, best


def frames(rays_available: bool = True) -> int:
    """How many frames `calibrate` times (for a progress bar)."""
    return len(MODES) * sum(len(paths) if rays_available else paths.count("pt") for *_, paths in SCENES)


def calibrate(make_renderer, rays_available: bool, repeats: int = 1, progress=None) -> CostModel:
    """Time `SCENES` on their paths (the ray path where `rays_available`) in every mode, each drawn by
    ``make_renderer(mesh)``: a renderer with ``cost_model`` (set to an empty `CostModel` here, so that the
    planner counts each frame's features), ``render(tf, view, method=, mode=, stats=)`` and ``release()``.
    ``progress(done, total)`` is called after each scene's frame."""
    samples = []
    renderers = {n: make_renderer(grid(n)) for n in sorted({s[0] for s in SCENES})}
    try:
        for renderer in renderers.values():
            renderer.cost_model = CostModel()   # the features are counted, no prediction is made
        for n, size, which, where, paths in SCENES:
            tf = parse_transfer_function({"format": "bivar-tf/1", "widgets": _TFS[which], "transfer1d": _T1D})
            for mode in MODES:
                for method in paths if rays_available else [p for p in paths if p == "pt"]:
                    features, ms = timed(renderers[n], tf, scene_camera(where, size), method=method, mode=mode,
                                         repeats=repeats)
                    samples.append((f"{method}/{mode}", features, ms))
                    if progress is not None:
                        progress(len(samples), frames(rays_available))
    finally:
        for renderer in renderers.values():
            renderer.release()
    return CostModel.fit(samples)


def model_path(fitted_on) -> Path:
    """Where a model fitted on `fitted_on` (a JSON-able description of the backend and its GPU) is kept."""
    name = json.dumps([MODEL_VERSION, *fitted_on, SCENES, _TFS, _T1D])
    return cache_folder() / f"gl_cost_{hashlib.sha1(name.encode()).hexdigest()[:16]}.json"


def kept_model(fitted_on) -> CostModel | None:
    """The model kept for `fitted_on` (`model_path`), None where none is (or it cannot be read)."""
    try:
        return CostModel(json.loads(model_path(fitted_on).read_text())["coefficients"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def keep_model(fitted_on, model: CostModel) -> None:
    """Keep `model` for later processes on this machine, replacing a kept one (written whole, then
    renamed: a process reading it meanwhile sees the old one or the new one)."""
    path = model_path(fitted_on)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        part = path.with_name(f"{path.name}.{os.getpid()}.part")
        part.write_text(json.dumps({"gl": list(fitted_on), "coefficients": {
            k: list(map(float, c)) for k, c in model.coefficients.items()}}))
        os.replace(part, path)
    except OSError:
        pass   # a read-only home: the model lives for this process only


def cache_folder() -> Path:
    """``$BIVAR_CACHE_DIR``, else ``$XDG_CACHE_HOME/bivar``, else ``~/.cache/bivar``."""
    if os.environ.get("BIVAR_CACHE_DIR"):
        return Path(os.environ["BIVAR_CACHE_DIR"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "bivar"
