"""bivar's Python API: the one door to a render that every front end goes through.

    >>> import bivar
    >>> mesh = bivar.read("samples/lox_post/post_tets.vtu", scalar="Pressure")   # doctest: +SKIP
    >>> image = bivar.render(mesh, backend="cpu", size=(320, 240))               # doctest: +SKIP
    >>> image.save("lox.png")                                                    # doctest: +SKIP

`read` turns a file, a pyvista dataset or a meshio mesh into a `TetMesh`;
the widget classes (`Box`, `Gaussian`, `TriangleBands`, `SineBands`) and
`TransferFunction` check their values
when they are made and name the bad field; `Camera.fit` frames a mesh;
`render` draws one image with the CPU reference or the GL pass and returns an
`Image` (the pixels, `Image.save` to .png, 16-bit .png, .exr or .npy,
``_repr_png_`` for Jupyter, and `Image.stats`, the record that
``bivar render --stats-json`` writes for each frame); `Renderer` keeps one mesh
ready for many frames; `histogram` draws the (s, g) histogram as a matplotlib
figure. The command line, the gallery and the doctor render through here.

This module is the layer between the front ends (``cli``, ``gallery``,
``doctor``, ``blender``) and the machinery under them (``core``: the data
model and the exact CPU reference; ``plan``: what the GPU draws; ``gl``: the
moderngl backend; ``io``: files). It imports numpy and the core only; GL,
VTK and matplotlib are imported when a call needs them.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import __version__
from .core.camera import Camera
from .core.errors import BivarError
from .core.mesh import TetMesh
from .core.transfer import (BoxWidget, GaussianWidget, Shading, SineBandsWidget, Transfer1D, TransferFunction,
                            TriangleBandsWidget)

__all__ = ["BACKENDS", "MODES", "METHODS", "read", "read_series", "TransferFunction", "Box", "Gaussian",
           "TriangleBands", "SineBands", "Shading", "Transfer1D", "Camera", "starter_tf", "load_tf", "save_tf",
           "load_camera", "save_camera", "render", "Renderer", "Image", "histogram", "BandWarning"]

BACKENDS = ("gl", "cpu")
MODES = ("analytic", "approx", "1d")
METHODS = ("pt", "rays", "auto")
#: The size of a camera fitted to the mesh when none is given.
DEFAULT_SIZE = (1024, 768)
#: Linear RGB under an `Image`'s picture in Jupyter (``_repr_png_``): the gallery's dark grey.
DISPLAY_BACKGROUND = (0.02, 0.02, 0.03)

# The widget classes under short names: bivar.Gaussian(center=..., sigma=..., color=..., opacity=...).
Box = BoxWidget
Gaussian = GaussianWidget
TriangleBands = TriangleBandsWidget
SineBands = SineBandsWidget


class BandWarning(UserWarning):
    """A banded widget's period is finer than the mesh's cells resolve (`bivar.core.analysis.band_warnings`)."""


def read(source, *, scalar: str | None = None, gmag: str | None = None, drop_nonfinite: bool = False,
         hex_tets: int = 6, blocks=None, step: int | None = None, time: float | None = None) -> TetMesh:
    """A `TetMesh` from a mesh file, a pyvista dataset, a meshio mesh (or a `TetMesh`, returned as is).

    Files go through `bivar.io.readers.read_mesh` (bivar's own reader, else
    VTK in a child process); in-memory objects through the same conversion
    (`bivar.io.grid.grid_to_mesh`): 3D cells split into tetrahedra, cell data
    averaged to the points, the default scalar chosen the same way (the
    active scalars, then physical fields; the mesh's ``notes`` say what was
    picked). `scalar`, `gmag`, `drop_nonfinite` and `hex_tets` are those of
    `grid_to_mesh`. A file may be a collection (.pvtu, .pvts, a .vtm whose
    `blocks` are picked by name) or, with `step` (0-based) or `time` (the
    nearest step), one step of a time series (`read_series`).
    """
    if step is not None or time is not None:
        if step is not None and time is not None:
            raise BivarError("read: step and time both pick the step: give one of them")
        series = read_series(source, scalar=scalar, gmag=gmag, drop_nonfinite=drop_nonfinite, hex_tets=hex_tets,
                             blocks=blocks)
        return series.mesh(series.check_step(step) if step is not None else series.step_at(time))
    if isinstance(source, TetMesh):
        if scalar is not None and scalar != source.scalar_name:
            raise BivarError(f"read: the mesh already holds {source.scalar_name!r} as its scalar; read the file "
                             f"again with scalar={scalar!r}")
        return source
    from .io import objects
    from .io.grid import grid_to_mesh

    options = dict(scalar=scalar, gmag=gmag, drop_nonfinite=drop_nonfinite, hex_tets=hex_tets)
    if objects.is_pyvista(source):
        return grid_to_mesh(objects.pyvista_grid(source), source=f"pyvista {type(source).__name__}", **options)
    if objects.is_meshio(source):
        return grid_to_mesh(objects.meshio_grid(source), source="meshio mesh", **options)
    if isinstance(source, (str, bytes)) or hasattr(source, "__fspath__"):
        from .io.readers import read_mesh
        return read_mesh(source, blocks=blocks, **options)
    raise BivarError(f"read: give a mesh file's path, a pyvista dataset or a meshio mesh, not a "
                     f"{type(source).__name__}")


def read_series(source, *, scalar: str | None = None, gmag: str | None = None, drop_nonfinite: bool = False,
                hex_tets: int = 6, blocks=None, cache_size: int = 3):
    """A time series (`bivar.core.series.TimeSeries`): a .pvd, a numbered sequence (``"flow_*.vtu"``,
    ``"flow_%04d.vtu"``), an Exodus file's time steps, or one mesh file as one step.

    Only the list of steps is read here; ``series.mesh(k)`` reads step k (the
    last `cache_size` are kept), ``series.step_at(t)`` is the step nearest
    time t, ``series.ranges`` the s and g ranges over all steps. The options
    apply to every step, as in `read`.
    """
    if not (isinstance(source, (str, bytes)) or hasattr(source, "__fspath__")):
        raise BivarError(f"read_series: give a file's path or a pattern, not a {type(source).__name__}")
    from .io.readers import read_series as open_series
    return open_series(source, scalar=scalar, gmag=gmag, drop_nonfinite=drop_nonfinite, hex_tets=hex_tets,
                       blocks=blocks, cache_size=cache_size)


def starter_tf(mesh: TetMesh) -> TransferFunction:
    """A transfer function read off `mesh`'s (s, g) histogram (`bivar.core.starter`): a picture at once."""
    from .core.starter import starter_transfer_function
    from .core.transfer import parse_transfer_function
    return parse_transfer_function(starter_transfer_function(mesh))


def load_tf(source) -> TransferFunction:
    """A `bivar-tf/1` file (or its dict) as a `TransferFunction`; errors name the file and the field."""
    from .io.documents import load_transfer_function
    return load_transfer_function(source)


def save_tf(tf: TransferFunction, path) -> None:
    """Write `tf` as `bivar-tf/1` JSON (through `bivar.io.output`: checked, whole or not at all)."""
    from .io.documents import save_transfer_function
    save_transfer_function(tf, path)


def load_camera(source) -> Camera:
    """A `bivar-camera/1` file (or its dict) as a `Camera`."""
    from .io import documents
    return documents.load_camera(source)


def save_camera(camera: Camera, path) -> None:
    """Write `camera` as `bivar-camera/1` JSON (through `bivar.io.output`)."""
    from .io import documents
    documents.save_camera(camera, path)


@dataclass
class Image:
    """A rendered image: premultiplied linear RGBA pixels and what the render did.

    Attributes
    ----------
    pixels : (height, width, 4) float32
        Premultiplied linear RGBA, row 0 at the top (the spec's image).
    stats : dict
        The frame's record, as ``bivar render --stats-json`` writes it:
        ``backend``, ``mode``, ``method`` (and ``method_reason``; "exact" on
        the CPU; GL also ``order``, the projected tetrahedra's sort, and
        ``ray_layers``, the ray caster's entry layers), ``width``, ``height``, ``cells_total``, ``cells_drawn``,
        ``total_ms`` and the stage split ``cull_ms``, ``sort_ms``,
        ``upload_ms``, ``draw_ms``, ``readback_ms`` (the CPU reference has
        no sort, upload or readback: 0, and draw is its ``trace_ms`` +
        ``integrate_ms`` + ``composite_ms``, also given).
    """

    pixels: np.ndarray
    stats: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple:
        return self.pixels.shape

    def __array__(self, dtype=None, copy=None):
        return self.pixels if dtype is None else self.pixels.astype(dtype)

    def save(self, path, *, background=None, bit_depth: int = 8) -> None:
        """Write the image by its suffix: ``.png`` (sRGB, 8 or 16 bits; over ``background``, linear RGB,
        if given, else with alpha), ``.exr`` (32-bit float premultiplied RGBA) or ``.npy`` (float32)."""
        from .io.images import save_image
        save_image(path, self.pixels, background, bit_depth=bit_depth)

    def to_srgb8(self, background=DISPLAY_BACKGROUND) -> np.ndarray:
        """The picture as (height, width, 4) uint8 sRGB, over ``background`` (None: straight alpha)."""
        from .core.image import premultiplied_to_png_rgba
        return premultiplied_to_png_rgba(self.pixels, background)

    def _repr_png_(self) -> bytes:
        from .io.images import encode_png
        return encode_png(self.to_srgb8())

    def __repr__(self) -> str:
        height, width, _ = self.pixels.shape
        return (f"<bivar.Image {width}x{height}, {self.stats.get('backend', '?')} {self.stats.get('mode', '?')}, "
                f"{self.stats.get('total_ms', float('nan')):.0f} ms>")


def _check_choice(name: str, value, choices) -> None:
    if value not in choices:
        raise BivarError(f"{name} {value!r}: expected one of {', '.join(choices)}")


def _cpu_split_ms(seconds: dict) -> dict:
    """The CPU reference's time split under the GL pass's stage names (see `Image.stats`)."""
    cpu = {k: 1e3 * seconds.get(k, 0.0) for k in ("trace", "integrate", "composite")}
    split = {"cull_ms": 1e3 * seconds.get("cull", 0.0), "sort_ms": 0.0, "upload_ms": 0.0,
             "draw_ms": sum(cpu.values()), "readback_ms": 0.0}
    split.update({f"{k}_ms": v for k, v in cpu.items()})
    return split


class Renderer:
    """One mesh, ready to render many frames (a turntable, an editing session).

    The GL backend uploads the mesh and builds its tables once, when the
    first frame needs them; `release` (or a ``with`` block) frees the GPU's
    copy. The CPU backend keeps nothing between frames. `cells`, a
    `bivar.plan.CellTable` of `mesh` prepared already (a time series' step
    from the step before, `bivar.io.series.prepare_for_rendering`), spares
    the GL backend preparing the mesh again.
    """

    def __init__(self, mesh: TetMesh, *, backend: str = "gl", cells=None):
        _check_choice("backend", backend, BACKENDS)
        self.mesh = read(mesh)
        self.backend = backend
        self.setup_seconds = 0.0
        self._gl = None
        self._cells = cells

    def _gl_renderer(self):
        if self._gl is None:
            from .gl import GLRenderer
            clock = time.perf_counter()
            self._gl = GLRenderer(self.mesh, cells=self._cells)
            # auto: the cost model kept on this machine (`bivar doctor --calibrate`), else the cells-per-pixel
            # rule; never ~10 s of timing inside a one-shot render, and the same choice in every process.
            self._gl.fit_cost_model = self._gl.learn_from_frames = False
            self.setup_seconds = time.perf_counter() - clock
        return self._gl

    def render(self, tf: TransferFunction | None = None, camera: Camera | None = None, *, size=None,
               mode: str = "analytic", method: str = "auto", segments: int = 10, approx_error: float | None = None,
               progress=None, warn_bands: bool = True) -> Image:
        """One frame; see `bivar.render` for the arguments."""
        _check_choice("mode", mode, MODES)
        _check_choice("method", method, METHODS)
        if tf is None:
            tf = starter_tf(self.mesh)
        elif not isinstance(tf, TransferFunction):
            tf = load_tf(tf)
        width, height = size if size is not None else (None, None)
        if camera is None:
            camera = Camera.fit(self.mesh, width or DEFAULT_SIZE[0], height or DEFAULT_SIZE[1])
        elif not isinstance(camera, Camera):
            camera = load_camera(camera)
        if size is not None and (camera.width, camera.height) != (width, height):
            from dataclasses import replace
            camera = replace(camera, width=width, height=height)
        if warn_bands:
            from .core.analysis import band_warnings
            for line in band_warnings(self.mesh, tf):
                warnings.warn(line, BandWarning, stacklevel=3)
        clock = time.perf_counter()
        if self.backend == "gl":
            from .gl import GLStats
            stats = GLStats()
            pixels = self._gl_renderer().render(tf, camera, mode=mode, n_parts=segments, stats=stats, method=method,
                                                approx_error=approx_error)
            split = stats.as_ms()
            del split["total_ms"]
            extra = {"method": stats.method, "method_reason": stats.method_reason, "order": stats.order,
                     "ray_layers": stats.ray_layers}
            if mode == "approx" and approx_error is not None:
                extra.update(approx_error=float(approx_error), approx_capped_cells=stats.approx_capped_cells)
        else:
            from .core.render import RenderStats, render_cpu
            stats = RenderStats()
            pixels = render_cpu(self.mesh, tf, camera, mode=mode, n_parts=segments, approx_error=approx_error,
                                stats=stats, progress=progress)
            split = _cpu_split_ms(stats.seconds)
            extra = {"method": "exact", "method_reason": "the CPU reference traces every pixel's ray",
                     "segments": stats.segments}
            if mode == "approx" and approx_error is not None:
                extra.update(approx_error=float(approx_error), approx_bound=stats.approx_bound,
                             approx_capped=stats.approx_capped, approx_parts=stats.approx_parts)
        seconds = time.perf_counter() - clock
        record = {"backend": self.backend, "mode": mode, **extra, "width": camera.width, "height": camera.height,
                  "cells_total": stats.cells_total, "cells_drawn": stats.cells_drawn, "total_ms": 1e3 * seconds,
                  **split}
        return Image(pixels, record)

    def release(self) -> None:
        if self._gl is not None:
            self._gl.release()
            self._gl = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


# The last mesh `render` drew on the GL backend, kept ready: the next call on it skips the upload.
_LAST: dict = {}


def render(mesh, tf=None, camera=None, *, size=None, mode: str = "analytic", backend: str = "gl",
           method: str = "auto", segments: int = 10, approx_error: float | None = None, progress=None) -> Image:
    """Render `mesh` with `tf` seen by `camera`; returns an `Image`.

    Parameters
    ----------
    mesh : TetMesh, or anything `read` takes (a path, a pyvista dataset, a meshio mesh)
    tf : TransferFunction, a `bivar-tf/1` path or dict, optional
        Default: `starter_tf` (a starter read off the mesh's histogram).
    camera : Camera, a `bivar-camera/1` path or dict, optional
        Default: `Camera.fit` (the whole mesh in view).
    size : (width, height), optional
        The image size: the camera's own, else 1024x768 for a fitted camera.
    mode : {"analytic", "approx", "1d"}
    backend : {"gl", "cpu"}
        The GPU pass (OpenGL 3.3 on EGL, headless) or the exact CPU reference.
    method : {"auto", "pt", "rays"}
        GL only: the planner's choice (the default: from the cost model kept on this machine by
        ``bivar doctor --calibrate``, else rays where visible cells outnumber covered pixels by
        `bivar.plan.rays.RAYS_CELLS_PER_PIXEL`), projected tetrahedra (the paper's pass), or ray
        casting through the cells. Both are exact; the stats' ``method_reason`` says which ran and why.
    segments : int
        Parts per segment in ``approx`` mode.
    approx_error : float in (0, 1], optional
        ``approx`` mode: instead of `segments`, each segment takes the parts that keep every
        pixel within this error of the exact image (an a-priori bound, at most
        `bivar.core.integrate.APPROX_MAX_PARTS` parts; the stats say where that cap was
        reached: ``approx_capped`` segments on the CPU, ``approx_capped_cells`` that may be on the GL
        backend).
    progress : callable, optional
        CPU only: ``progress(stage, fraction)`` as the render goes.

    Warns
    -----
    BandWarning
        A banded widget's period is finer than the mesh resolves (the warning names the widget).
    """
    _check_choice("backend", backend, BACKENDS)
    mesh = read(mesh)
    if backend == "gl":
        renderer = _LAST.get("renderer")
        if renderer is None or renderer.mesh is not mesh:
            if renderer is not None:
                renderer.release()
            renderer = _LAST["renderer"] = Renderer(mesh, backend="gl")
    else:
        renderer = Renderer(mesh, backend="cpu")
    return renderer.render(tf, camera, size=size, mode=mode, method=method, segments=segments,
                           approx_error=approx_error, progress=progress)


def histogram(mesh, tf=None, *, bins: int = 256, g_max: float | None = None, title: str | None = None):
    """The (s, g) histogram of `mesh` as a matplotlib ``Figure``, with `tf`'s widget footprints over it.

    The g axis ends at the 99.5th percentile of g by default (gradient
    magnitudes have long tails); ``bins`` along s, half as many along g.
    Needs matplotlib (the ``plot`` extra).
    """
    from .core.analysis import histogram2d
    from .plots import histogram_figure

    mesh = read(mesh)
    if tf is not None and not isinstance(tf, TransferFunction):
        tf = load_tf(tf)
    g_min = float(mesh.gmag.min())
    g_top = float(np.percentile(mesh.gmag, 99.5)) if g_max is None else float(g_max)
    counts, s_edges, g_edges = histogram2d(mesh, bins=(bins, max(1, bins // 2)), g_range=(g_min, g_top))
    footprints = [] if tf is None else [w.footprint(k, float(s_edges[0]), float(s_edges[-1]))
                                        for k, w in enumerate(tf.widgets)]
    return histogram_figure(counts, s_edges, g_edges, footprints,
                            title=title or f"{mesh.scalar_name} x |grad|: (s, g) histogram")


def stats_document(records: list, *, import_seconds: float = 0.0, setup_seconds: float = 0.0,
                   orbit_degrees: float = 0.0) -> dict:
    """The ``--stats-json`` document: the run's settings and each frame's `Image.stats` record."""
    first = records[0] if records else {}
    return {"bivar_version": __version__, "backend": first.get("backend"), "mode": first.get("mode"),
            "width": first.get("width"), "height": first.get("height"), "orbit_degrees": orbit_degrees,
            "import_ms": 1e3 * import_seconds, "setup_ms": 1e3 * setup_seconds, "frames": records}
