"""The gallery: the paper's Section 6 figures, made our way on the three sample meshes.

``GALLERY`` is the one definition of every picture: which mesh, which
``bivar-tf/1`` file and ``bivar-camera/1`` file in ``samples/gallery/``, which
mode, and which figure of Song et al. it stands in for. Everything else is
derived from it:

- ``bivar gallery docs/`` renders every entry as its ``bivar render`` command
  line would (printed as it runs), labels each picture with its transfer
  function over the (s, g) histogram, measures each caption's claim
  (``Claim``), adds the parameter strips, the front page's turntable, the
  time series' animation and the Blender scene, and writes the record (``docs/gallery/gallery.json``) and
  from it ``docs/gallery.md``, the pictures with their captions and commands;
- ``scripts/fit_gallery_cameras.py`` re-makes the cameras so that each
  picture's subject fills its frame;
- ``scripts/gallery_scene.py`` builds the same scenes in Blender (import,
  transfer function, camera, render settings).

The paper's own data sets (Heatsink, Cylinder, M6 Wing, X38, Delta Wing) are
not public; each entry says which sample stands in for which figure. No
bpy, GL or VTK at module level: the Blender extension ships this module.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

from .core.errors import BivarError
from .io.output import check_output, write_output

GALLERY_DIR = "gallery"   # under samples/ (inputs) and under the output folder (pictures)


@dataclass(frozen=True)
class MeshSource:
    """Where a sample mesh lives under ``samples/`` and which point array is the scalar s."""

    files: tuple          # one mesh file, or the PLOT3D (xyz, q) pair
    scalar: str

    def cli_arguments(self, samples: Path) -> list:
        if len(self.files) == 2:
            return ["--xyz", str(samples / self.files[0]), "--q", str(samples / self.files[1]),
                    "--scalar", self.scalar]
        return [str(samples / self.files[0]), "--scalar", self.scalar]


MESHES = {
    "bluntfin": MeshSource(("bluntfin/bluntfinxyz.bin", "bluntfin/bluntfinq.bin"), "Density"),
    "lox": MeshSource(("lox_post/post_tets.vtu",), "Pressure"),
    "notch": MeshSource(("notch_stress/notch_stress_fixed.vtk",), "Nodal Stress-normed"),
}


@dataclass(frozen=True)
class Claim:
    """A caption's claim about a measurement: this entry's picture lies within ``max_abs`` (max abs over
    premultiplied RGBA) of entry ``against``'s. The gallery measures it on every run, the caption
    quotes the claim and the measurement, and the tests fail when they disagree."""

    against: str
    max_abs: float


@dataclass(frozen=True)
class Entry:
    """One picture of the gallery."""

    name: str             # file stem of the picture and of its transfer function
    figure: str           # the paper's figure it stands in for, and on which data set
    mesh: str             # key of MESHES
    camera: str           # file stem of the camera in samples/gallery/
    mode: str = "analytic"
    segments: int = 10    # parts per segment in approx mode
    tf: str = ""          # file stem of the transfer function (default: the entry's name)
    caption: str = ""     # one line: what to look at; {max_abs}, {rmse} and {bound} quote the claim
    title: str = ""       # the label drawn on the picture (default: the figure up to its first comma)
    light: bool = False   # also a variant over the light background (NAME_light.png)
    claim: Claim | None = None

    @property
    def tf_name(self) -> str:
        return self.tf or self.name

    @property
    def label(self) -> str:
        return self.title or self.figure.split(",")[0]

    def tf_path(self, samples: Path) -> Path:
        return samples / GALLERY_DIR / f"{self.tf_name}_tf.json"

    def camera_path(self, samples: Path) -> Path:
        return samples / GALLERY_DIR / f"{self.camera}_camera.json"


BACKGROUND = (0.004, 0.005, 0.009)        # linear RGB under the dark pictures (and the Blender scenes)
LIGHT_BACKGROUND = (0.86, 0.86, 0.83)     # linear RGB under the light variants

GALLERY = (
    Entry("bluntfin_1d", "Figure 2 (a), Blunt Fin: a banded 1D transfer function", "bluntfin", "bluntfin",
          mode="1d", tf="bluntfin_bands", title="Figure 2 (a): 1D bands",
          caption="1D bands in density: the free stream and the plate's boundary layer fill the view"),
    Entry("bluntfin_2d", "Figure 2 (b), Blunt Fin: the same bands, limited to high gradient magnitude",
          "bluntfin", "bluntfin_fin", tf="bluntfin_bands", title="Figure 2 (b): the same bands where |grad| > 3",
          caption="the same bands only where |grad| > 3: the homogeneous flow goes transparent and the "
                  "bow shock around the fin's nose and the layers at its root stand out"),
    Entry("lox_box", "Figure 5 (a), uniform 2D widget (M6 Wing in the paper): LOx post", "lox", "lox_post",
          title="Figure 5 (a): one box widget",
          caption="one box over (pressure, |grad|): only the steep pressure layer around the post shows"),
    Entry("bluntfin_gaussian", "Figure 5 (b), 2D Gaussian widget (X38 in the paper): Blunt Fin",
          "bluntfin", "bluntfin_fin", title="Figure 5 (b): two Gaussian widgets",
          caption="a Gaussian on the shock's (density, |grad|) peak (blue) and one on the compressed air "
                  "behind it (orange): the bow shock as a thin curved sheet before the fin's nose"),
    Entry("notch_triangle", "Figure 6 (a), triangle bands without lighting (Heatsink in the paper): "
          "notched plate", "notch", "notch_bands", title="Figure 6 (a): triangle bands, unlit",
          caption="stress contours as flat triangle-wave bands, crowding at the notch root"),
    Entry("notch_sine", "Figure 6 (b), sine bands with diffuse lighting (Heatsink in the paper): "
          "notched plate", "notch", "notch", title="Figure 6 (b): sine bands, lit", light=True,
          caption="raised-cosine bands shaded by the stress gradient: the bands read as curved sheets"),
    Entry("bluntfin_gaussian_analytic", "Figure 7 (left), analytic pre-integration, Gaussian widget "
          "(X38 in the paper): Blunt Fin", "bluntfin", "bluntfin_nose", tf="bluntfin_gaussian",
          title="Figure 7 (left): analytic",
          caption="the Figure 5 (b) Gaussians seen close to the fin's nose, integrated exactly along each ray"),
    Entry("bluntfin_gaussian_approx", "Figure 7 (right), approximated pre-integration, N = 10, same "
          "Gaussian: Blunt Fin", "bluntfin", "bluntfin_nose", mode="approx", segments=10,
          tf="bluntfin_gaussian", title="Figure 7 (right): approximated, N = 10",
          claim=Claim("bluntfin_gaussian_analytic", 2e-3),
          caption="10 linear parts per cell crossing: the same picture, within {bound:g} of the exact one "
                  "(measured: max abs {max_abs:.1e}, RMSE {rmse:.1e} over premultiplied RGBA)"),
    Entry("bluntfin_sine_1d", "Figure 8 (a), 1D bands with gradient shading (Cylinder in the paper): "
          "Blunt Fin", "bluntfin", "bluntfin", mode="1d", tf="bluntfin_sine",
          title="Figure 8 (a): 1D bands, gradient shading",
          caption="the banded 1D function shaded by the density gradient, as [SET*06] does: every band "
                  "fills the whole domain, the bands in the free stream hide the structures inside"),
    Entry("bluntfin_sine_2d", "Figure 8 (b), bivariate sine bands (Cylinder in the paper): Blunt Fin",
          "bluntfin", "bluntfin", tf="bluntfin_sine", title="Figure 8 (b): bivariate sine bands",
          caption="the same bands as sine-band widgets over (density, |grad| > 3), same shading: the "
                  "same structures with sharper boundaries, and the homogeneous flow left out"),
    Entry("lox_layers", "Figure 9 (top), semi-transparent iso-layers from narrow bands (Delta Wing in the "
          "paper): LOx post", "lox", "lox", title="Figure 9 (top): see-through iso-layers",
          caption="narrow triangle bands give nested, see-through pressure iso-layers"),
    Entry("lox_silhouette", "Figure 9 (bottom), silhouette enhancement of bivariate bands (Delta Wing in "
          "the paper): LOx post", "lox", "lox", title="Figure 9 (bottom): silhouette enhancement",
          caption="the silhouette term keeps each layer's edges seen side on and fades the faces seen head on"),
)

#: The front page's animation: one entry turned a full circle.
TURNTABLE = {"entry": "notch_triangle", "frames": 24, "size": (320, 240), "milliseconds": 120}
#: The animated time series: `bivar.series_cli.write_sample_series`' steps (written into the work folder),
#: one frame a step, with this transfer function and camera of samples/gallery/ (the camera's size).
SERIES = {"steps": 24, "tf": "wave_tf", "camera": "wave_camera", "milliseconds": 100}
#: The Blender showcase: ``scripts/scene_renders.py``'s pictures (the bivar engine, and its volume in
#: Cycles' render of the surfaces), remade at this size when bpy can be imported.
SCENE_SIZE = (1024, 576)
SCENE_PICTURES = ("scene_cycles.png", "scene_bivar.png")
#: Entries whose (s, g) histogram is also drawn large, for the user guide (``{tf}_histogram.png``).
GUIDE_HISTOGRAMS = ("bluntfin_2d",)


@dataclass(frozen=True)
class Strip:
    """One parameter of one entry, varied over ``values``: a row of small pictures for the user guide.

    ``path`` names the transfer-function field (``widgets.*.half_width``: in
    every widget; ``shading``: the whole shading block), or ``segments`` for
    the approx mode's parts (``0`` meaning the analytic mode).
    """

    name: str
    entry: str
    path: str
    values: tuple
    caption: str
    compare: bool = False   # report each picture's difference from the first (for modes)


STRIP_SIZE = (256, 192)

STRIPS = (
    Strip("strip_g_range", "bluntfin_2d", "widgets.*.g.0", (0.0, 1.0, 3.0, 10.0),
          "the bands' lower gradient bound g_min = 0, 1, 3, 10: raising it removes the homogeneous flow"),
    Strip("strip_half_width", "lox_layers", "widgets.*.half_width", (0.004, 0.012, 0.03, 0.06),
          "triangle bands' half width h = 0.004, 0.012, 0.03, 0.06: thin see-through layers to thick shells"),
    Strip("strip_opacity", "lox_box", "widgets.*.opacity", (0.5, 1.5, 3.0, 10.0),
          "a box's opacity (extinction per unit distance) 0.5, 1.5, 3, 10: from haze to an opaque skin"),
    Strip("strip_shading", "notch_sine", "shading", ({"ambient": 1.0, "diffuse": 0.0},
                                                     {"ambient": 0.6, "diffuse": 0.4},
                                                     {"ambient": 0.25, "diffuse": 0.75},
                                                     {"ambient": 0.0, "diffuse": 1.0}),
          "ambient / diffuse 1 / 0, 0.6 / 0.4, 0.25 / 0.75, 0 / 1: the headlight shows the bands' shape"),
    Strip("strip_silhouette", "lox_silhouette", "silhouette.power", (0.0, 1.0, 2.0, 4.0),
          "silhouette power p = 0, 1, 2, 4: faces seen head on fade, edges seen side on stay"),
    Strip("strip_segments", "bluntfin_gaussian", "segments", (0, 10, 4, 1),
          "analytic, then approx with N = 10, 4, 1 parts per segment", compare=True),
)


def _set_field(tf: dict, path: str, value) -> None:
    """Set ``path`` (dot-separated, ``*`` for every item of a list) in a transfer-function dict."""
    keys = path.split(".")
    targets = [tf]
    for key in keys[:-1]:
        step = []
        for target in targets:
            if key == "*":
                step.extend(target)
            else:
                if isinstance(target, dict):
                    target.setdefault(key, {})
                step.append(target[int(key)] if isinstance(target, list) else target[key])
        targets = step
    for target in targets:
        if isinstance(target, list):
            target[int(keys[-1])] = value
        else:
            target[keys[-1]] = value


def entry(name: str) -> Entry:
    for item in GALLERY:
        if item.name == name:
            return item
    raise BivarError(f"no gallery entry {name!r}; there are: {', '.join(e.name for e in GALLERY)}")


def render_arguments(item: Entry, samples: Path, out: Path, *, backend: str = "gl",
                     width: int | None = None, height: int | None = None, tf_path=None, camera_path=None) -> list:
    """The ``bivar render`` arguments that make ``item``'s picture at ``out`` (.png or .npy);
    ``tf_path`` and ``camera_path`` replace the entry's files."""
    argv = ["render", *MESHES[item.mesh].cli_arguments(samples), "--tf", str(tf_path or item.tf_path(samples)),
            "--camera", str(camera_path or item.camera_path(samples)), "--mode", item.mode, "--backend", backend,
            "--out", str(out)]
    if item.mode == "approx":
        argv += ["--segments", str(item.segments)]
    if width:
        argv += ["--width", str(width)]
    if height:
        argv += ["--height", str(height)]
    if Path(out).suffix.lower() == ".png":
        argv += ["--background", ",".join(f"{c:g}" for c in BACKGROUND)]
    return argv


def render_entry(item: Entry, samples: Path, *, backend: str = "gl", width: int | None = None,
                 height: int | None = None, tf=None, frames: int = 1, degrees: float = 0.0, mesh=None) -> list:
    """``item``'s picture(s) through the Python API (`bivar.api.Renderer`), as the ``bivar render`` command of
    `render_arguments` makes them: premultiplied RGBA arrays, one per frame of a ``degrees`` turn.

    ``tf`` (a path or dict) replaces the entry's transfer function; ``mesh`` its mesh, already read.
    """
    from dataclasses import replace

    from .api import Renderer
    from .core.camera import orbit_camera
    from .io.documents import load_camera, load_transfer_function

    camera = load_camera(item.camera_path(samples))
    camera = replace(camera, width=width or camera.width, height=height or camera.height)
    tf = load_transfer_function(item.tf_path(samples) if tf is None else tf)
    with Renderer(_load_mesh(item, samples) if mesh is None else mesh, backend=backend) as renderer:
        return [renderer.render(tf, orbit_camera(camera, k * degrees / frames), mode=item.mode,
                                segments=item.segments).pixels for k in range(frames)]


def render_strip(strip: Strip, samples: Path, out: Path, work: Path) -> dict:
    """Render ``strip``'s pictures side by side into ``out`` (PNG), through ``bivar render``.

    Returns each picture's max abs difference (premultiplied RGBA) from the first one.
    """
    import numpy as np

    from .core.image import premultiplied_to_png_rgba
    from .io.images import write_png

    item = entry(strip.entry)
    base = json.loads(item.tf_path(samples).read_text(encoding="utf-8"))
    images = []
    for k, value in enumerate(strip.values):
        tf, variant = json.loads(json.dumps(base)), item
        if strip.path == "segments":
            variant = Entry(**{**item.__dict__, "mode": "approx" if value else "analytic", "segments": value or 10})
        else:
            _set_field(tf, strip.path, value)
        tf_path = work / f"{strip.name}_{k}_tf.json"   # kept beside the work, to reproduce one picture
        write_output(tf_path, json.dumps(tf))
        images += render_entry(variant, samples, width=STRIP_SIZE[0], height=STRIP_SIZE[1], tf=tf_path)
    gap = np.zeros((STRIP_SIZE[1], 4, 4), np.float32)
    row = np.concatenate([part for image in images for part in (image, gap)][:-1], axis=1)
    write_png(out, premultiplied_to_png_rgba(row, BACKGROUND))
    return {"max_abs": [float(np.abs(image - images[0]).max()) for image in images]}


def _shell(argv: list) -> str:
    return " ".join(f'"{a}"' if " " in a else a for a in ["bivar", *argv])


def _load_mesh(item: Entry, samples: Path):
    from .io.readers import read_mesh, read_plot3d

    source = MESHES[item.mesh]
    files = [samples / f for f in source.files]
    return read_plot3d(*files, scalar=source.scalar) if len(files) == 2 else read_mesh(files[0], scalar=source.scalar)


def inset_of(item: Entry, mesh, tf) -> tuple:
    """The (s, g) histogram and the footprints drawn in ``item``'s inset: its widgets, or in mode 1d
    the s intervals where the 1D function is opaque (over every g)."""
    from .core.analysis import histogram2d

    import numpy as np

    g_min, g_max = float(mesh.gmag.min()), float(np.percentile(mesh.gmag, 99.5))
    counts, s_edges, g_edges = histogram2d(mesh, bins=(160, 80), g_range=(g_min, g_max))
    s_lo, s_hi = float(s_edges[0]), float(s_edges[-1])
    if item.mode != "1d":
        return (counts, s_edges, g_edges), [w.footprint(k, s_lo, s_hi) for k, w in enumerate(tf.widgets)]
    footprints = []
    for k, (lo, hi) in enumerate(tf.transfer1d.support_intervals()):
        lo, hi = max(lo, s_lo), min(hi, s_hi)
        if hi > lo:
            inside = (tf.transfer1d.s >= lo) & (tf.transfer1d.s <= hi)
            rgba = tf.transfer1d.rgba[inside] if inside.any() else tf.transfer1d.sample([(lo + hi) / 2])
            color = rgba[int(np.argmax(rgba[:, 3])), :3]
            footprints.append({"label": f"1D band {k}", "kind": "box", "color": tuple(float(c) for c in color),
                               "box": (lo, hi, float(g_edges[0]), float(g_edges[-1]))})
    return (counts, s_edges, g_edges), footprints


def _caption(item: Entry, measurement: dict | None) -> str:
    """``item``'s caption with its claim and the measurement quoted."""
    text = item.caption
    if item.claim is not None:
        text = text.format(bound=item.claim.max_abs, **(measurement or {"max_abs": float("nan"),
                                                                        "rmse": float("nan")}))
    return text[0].upper() + text[1:]


def _turntable(samples: Path, pictures: Path, work: Path, backend: str) -> dict:
    """The front page's animated GIF: ``TURNTABLE``'s entry turned a full circle through ``bivar render``."""
    from .core.image import premultiplied_to_png_rgba
    from .extras import require
    from .io.output import open_output

    require("PIL", "the gallery's turntable")
    from PIL import Image

    item, (width, height) = entry(TURNTABLE["entry"]), TURNTABLE["size"]
    frames = TURNTABLE["frames"]
    argv = render_arguments(item, samples, Path("turntable_###.png"), backend=backend, width=width, height=height)
    argv += ["--frames", str(frames), "--orbit", "360"]
    print(f"$ {_shell(argv)}", flush=True)
    images = [Image.fromarray(premultiplied_to_png_rgba(pixels, BACKGROUND)[..., :3])
              for pixels in render_entry(item, samples, backend=backend, width=width, height=height,
                                         frames=frames, degrees=360.0)]
    data = _gif_bytes(images, TURNTABLE["milliseconds"])
    with open_output(pictures / "turntable.gif") as handle:
        handle.write(data)
    return {"name": "turntable", "picture": f"{GALLERY_DIR}/turntable.gif", "command": _relative(_shell(argv)),
            "bytes": len(data)}


def _gif_bytes(images, milliseconds: int) -> bytes:
    """RGB PIL images as a looping GIF, on one 64-colour palette taken from the first."""
    import io

    from PIL import Image

    palette = images[0].quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    frames_p = [image.quantize(palette=palette, dither=Image.Dither.NONE) for image in images]
    buffer = io.BytesIO()
    frames_p[0].save(buffer, format="gif", save_all=True, append_images=frames_p[1:],
                     duration=milliseconds, loop=0, optimize=True)
    return buffer.getvalue()


def series_commands(samples: Path, folder: str, out: Path, *, backend: str = "gl", width: int | None = None,
                    height: int | None = None) -> tuple:
    """The commands that make the time series' frames: the sample series written into `folder`, then
    ``bivar render`` of it, one frame a step (`out` with a run of #). ``(python lines, render argv)``."""
    from .series_cli import EVERY_STEP, SAMPLE_PATTERN

    write = (f"python -c \"from bivar.series_cli import write_sample_series; "
             f"write_sample_series('{folder}', steps={SERIES['steps']})\"")
    argv = ["render", f"{folder}/{SAMPLE_PATTERN}", "--frames", EVERY_STEP,
            "--tf", str(samples / GALLERY_DIR / f"{SERIES['tf']}.json"),
            "--camera", str(samples / GALLERY_DIR / f"{SERIES['camera']}.json"), "--backend", backend, "--out", str(out)]
    argv += [*(["--width", str(width)] if width else []), *(["--height", str(height)] if height else [])]
    if Path(out).suffix.lower() == ".png":
        argv += ["--background", ",".join(f"{c:g}" for c in BACKGROUND)]
    return [write], argv


def series_frames(pattern, samples: Path, *, backend: str = "gl", width: int | None = None,
                  height: int | None = None) -> list:
    """The time series' frames (premultiplied RGBA), one a step, as `series_commands`' render makes them."""
    from dataclasses import replace

    from .api import Renderer
    from .io.documents import load_camera, load_transfer_function
    from .io.readers import read_series

    camera = load_camera(samples / GALLERY_DIR / f"{SERIES['camera']}.json")
    camera = replace(camera, width=width or camera.width, height=height or camera.height)
    tf = load_transfer_function(samples / GALLERY_DIR / f"{SERIES['tf']}.json")
    series = read_series(pattern, cache_size=1)
    frames = []
    for k in range(series.n_steps):
        with Renderer(series.mesh(k), backend=backend) as renderer:
            frames.append(renderer.render(tf, camera).pixels)
    return frames


def _series_animation(samples: Path, pictures: Path, work: Path, backend: str) -> dict:
    """The time-series GIF: `bivar.series_cli.write_sample_series` rendered a frame a step."""
    from .core.image import premultiplied_to_png_rgba
    from .extras import require
    from .io.output import open_output
    from .series_cli import write_sample_series

    require("PIL", "the gallery's time series")
    from PIL import Image

    lines, argv = series_commands(samples, "wave", Path("wave_##.png"), backend=backend)
    for line in lines:
        print(f"$ {line}", flush=True)
    print(f"$ {_shell(argv)}", flush=True)
    pattern = write_sample_series(work / "wave", steps=SERIES["steps"])
    images = [Image.fromarray(premultiplied_to_png_rgba(pixels, BACKGROUND)[..., :3])
              for pixels in series_frames(pattern, samples, backend=backend)]
    data = _gif_bytes(images, SERIES["milliseconds"])
    with open_output(pictures / "series.gif") as handle:
        handle.write(data)
    return {"name": "series", "picture": f"{GALLERY_DIR}/series.gif",
            "commands": [*lines, _relative(_shell(argv))], "bytes": len(data)}


def _guide_histogram(item: Entry, samples: Path, pictures: Path, meshes: dict) -> str:
    """``item``'s (s, g) histogram with its widgets, large (`bivar.histogram`), for the user guide."""
    from .api import histogram
    from .io.documents import load_transfer_function
    from .io.output import open_output
    from .plots import _png_bytes, compact_png

    if item.mesh not in meshes:
        meshes[item.mesh] = _load_mesh(item, samples)
    mesh = meshes[item.mesh]
    figure = histogram(mesh, load_transfer_function(item.tf_path(samples)),
                       title=f"{Path(MESHES[item.mesh].files[-1]).name}: {mesh.scalar_name} x |grad|")
    name = f"{item.tf_name}_histogram.png"
    with open_output(pictures / name) as handle:
        handle.write(compact_png(_png_bytes(figure)))
    return f"{GALLERY_DIR}/{name}"


def _scene(pictures: Path, work: Path) -> dict | None:
    """The Blender showcase (``scripts/scene_renders.py`` in a child process), or None without bpy."""
    import importlib.util
    import subprocess
    import sys

    from .io.output import open_output
    from .plots import compact_png

    script = Path(__file__).resolve().parent.parent / "scripts" / "scene_renders.py"
    if importlib.util.find_spec("bpy") is None or not script.is_file():
        print("scene: skipped (no bpy here, or not a checkout); the committed pictures stay", flush=True)
        return None
    argv = [sys.executable, str(script), "--size", "x".join(map(str, SCENE_SIZE)), "--out", str(work)]
    print(f"$ {' '.join(argv[1:])}", flush=True)
    if subprocess.run(argv).returncode != 0:
        raise BivarError("the Blender scene: scripts/scene_renders.py failed")
    for name in SCENE_PICTURES:
        with open_output(pictures / name) as handle:
            handle.write(compact_png((work / name).read_bytes()))
    return {"pictures": [f"{GALLERY_DIR}/{name}" for name in SCENE_PICTURES],
            "command": f"python scripts/scene_renders.py --size {SCENE_SIZE[0]}x{SCENE_SIZE[1]}"}


def render_gallery(out_dir, *, samples=None, backend: str = "gl", names=None, insets: bool = True,
                   strips: bool = True, extras: bool = True, width: int | None = None,
                   height: int | None = None) -> dict:
    """Render the gallery (or the entries ``names``) into ``out_dir``/gallery.

    Each entry runs through ``bivar render`` in this process (the command is
    printed and recorded: without the label and inset its picture is what
    that command writes), then is labelled with its title and its transfer
    function over the (s, g) histogram (``insets``), over the dark
    background and, for ``light`` entries, the light one too. Each entry with
    a claim is measured against the entry it names, and a map of the
    difference is drawn. With ``strips``, the user guide's parameter strips
    follow; with ``extras``, the front page's turntable, the time series and the Blender scene.
    Returns the record ``write_index`` turns into ``gallery.md`` (what the
    pictures are, the commands, the measurements, the seconds each took).
    """
    import tempfile

    import numpy as np

    from .core.image import premultiplied_to_png_rgba
    from .core.render import image_error
    from .io.documents import load_transfer_function
    from .plots import difference_picture, gallery_picture

    samples = Path(samples) if samples else _default_samples()
    out_dir = Path(out_dir)
    if not out_dir.parent.is_dir():
        raise BivarError(f"{out_dir}: folder {out_dir.parent} does not exist")
    items = [entry(n) for n in names] if names else list(GALLERY)
    for item in items:   # every input is checked before the first (slow) render
        for path in (item.tf_path(samples), item.camera_path(samples),
                     *(samples / f for f in MESHES[item.mesh].files)):
            if not path.is_file():
                raise BivarError(f"gallery entry {item.name}: {path} not found")
    pictures = out_dir / GALLERY_DIR
    try:
        pictures.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BivarError(f"{pictures}: cannot make the folder ({error.strerror or error})") from None
    # The files written at the end are checked before the first (slow) render.
    for path in (out_dir / "gallery.md", pictures / "gallery.json", pictures / "timings.json"):
        check_output(path)
    record = {"backend": backend, "entries": [], "strips": [], "turntable": None, "series": None, "scene": None}
    meshes, images = {}, {}
    with tempfile.TemporaryDirectory(prefix="bivar_gallery_") as work:
        work = Path(work)
        for item in items:
            clock = time.perf_counter()
            shown = render_arguments(item, samples, pictures / f"{item.name}.png", backend=backend,
                                     width=width, height=height)
            print(f"$ {_shell(shown)}", flush=True)
            if item.mesh not in meshes:   # each sample mesh is read once
                meshes[item.mesh] = _load_mesh(item, samples)
            images[item.name] = image = render_entry(item, samples, backend=backend, width=width, height=height,
                                                     mesh=meshes[item.mesh])[0]
            histogram, footprints = None, ()
            if insets:
                if item.mesh not in meshes:
                    meshes[item.mesh] = _load_mesh(item, samples)
                histogram, footprints = inset_of(item, meshes[item.mesh],
                                                 load_transfer_function(item.tf_path(samples)))
            files = []
            for light in (False, True) if item.light else (False,):
                name = f"{item.name}_light.png" if light else f"{item.name}.png"
                pixels = premultiplied_to_png_rgba(image, LIGHT_BACKGROUND if light else BACKGROUND)[..., :3]
                gallery_picture(pixels, pictures / name, title=item.label, histogram=histogram,
                                footprints=footprints, light=light, note=item.figure.split(", ", 1)[-1],
                                background=pixels[0, 0] / 255.0)
                files.append(f"{GALLERY_DIR}/{name}")
            entry_record = {"name": item.name, "figure": item.figure, "command": _relative(_shell(shown)),
                            "pictures": files, "size": [int(image.shape[1]), int(image.shape[0])]}
            if item.claim is not None and item.claim.against in images:
                error = image_error(image, images[item.claim.against])
                entry_record["measurement"] = {"against": item.claim.against, "max_abs": error["max_abs"],
                                               "rmse": error["rmse"]}
                difference = np.abs(image - images[item.claim.against]).max(axis=2)
                name = f"{item.name}_difference.png"
                difference_picture(difference, pictures / name, vmax=max(error["max_abs"], 1e-12),
                                   title=f"{item.figure.split(' (')[0]}: |{item.name} - {item.claim.against}|, "
                                         f"max {error['max_abs']:.1e}")
                entry_record["difference"] = f"{GALLERY_DIR}/{name}"
            entry_record["caption"] = _caption(item, entry_record.get("measurement"))
            entry_record["seconds"] = time.perf_counter() - clock
            record["entries"].append(entry_record)
        if strips:
            for strip in STRIPS:
                clock = time.perf_counter()
                print(f"strip {strip.name}: {strip.entry}, {strip.path} = {strip.values}", flush=True)
                result = render_strip(strip, samples, pictures / f"{strip.name}.png", work)
                record["strips"].append({"name": strip.name, "entry": strip.entry, "caption": strip.caption,
                                         "compare": strip.compare, "picture": f"{GALLERY_DIR}/{strip.name}.png",
                                         **result, "seconds": time.perf_counter() - clock})
        if extras:
            record["histograms"] = [_guide_histogram(entry(name), samples, pictures, meshes)
                                    for name in GUIDE_HISTOGRAMS]
            clock = time.perf_counter()
            record["turntable"] = {**_turntable(samples, pictures, work, backend),
                                   "seconds": time.perf_counter() - clock}
            clock = time.perf_counter()
            record["series"] = {**_series_animation(samples, pictures, work, backend),
                                "seconds": time.perf_counter() - clock}
            clock = time.perf_counter()
            scene = _scene(pictures, work)
            if scene is not None:
                record["scene"] = {**scene, "seconds": time.perf_counter() - clock}
    return record


INTRO = ("The paper's Section 6 figures, made with bivar on the three sample meshes (the paper's own data "
         "sets, Heatsink, Cylinder, M6 Wing, X38 and Delta Wing, are not public: each caption says which "
         "sample stands in). Everything here, text and numbers included, is written by one command, "
         "`bivar gallery docs/`, from the gallery's definition (`addon/gallery.py`); the measurements "
         "quoted in the captions are in `docs/gallery/gallery.json` and the tests check each claim "
         "against them. Under each picture, its label and its transfer function drawn over the mesh's "
         "(s, |grad s|) histogram (log of the vertex count); the command under it writes the picture alone, "
         "1024x768. Its transfer function and camera are in "
         "`samples/gallery/`, its Blender scene comes from `scripts/gallery_scene.py`.")


# gallery.md's commands are run by `bivar gallery`, not by the docs' code-block test (tests/packaging/test_docs.py)
RUN_ELSEWHERE = ("<!-- not run: bivar gallery docs/ runs each command; tests/cli/test_gallery.py runs them at "
                 "a small size -->")


def index_text(record: dict) -> str:
    """``docs/gallery.md`` from ``render_gallery``'s record: the pictures, captions, commands, measurements."""
    lines = ["# Gallery", "", INTRO, ""]
    if record.get("turntable"):
        turn = record["turntable"]
        lines += ["![turntable](" + turn["picture"] + ")", "",
                  f"*The turntable* ({TURNTABLE['frames']} frames, GIF): `{_relative(turn['command'])}`", ""]
    if record.get("series"):
        animation = record["series"]
        lines += ["![time series](" + animation["picture"] + ")", "",
                  f"*A time series* ({SERIES['steps']} steps, a frame each, GIF): rings spreading from a point on "
                  "the floor of a box, one period over the steps, rendered with one transfer function at every "
                  "step (crests orange, troughs blue; [time series](series.md)). The series is generated, then "
                  "rendered:", "", RUN_ELSEWHERE, "```sh", *animation["commands"], "```", ""]
    for item in record["entries"]:
        lines += [f"## {item['name']}", "", f"*{item['figure']}.* {item['caption']}.", ""]
        lines += [" ".join(f"![{Path(p).stem}]({p})" for p in item["pictures"]), ""]
        if "difference" in item:
            m = item["measurement"]
            lines += [f"The difference from `{m['against']}`, pixel by pixel (max over RGBA; the scale ends at "
                      f"the largest, {m['max_abs']:.1e}):", "", f"![{item['name']} difference]({item['difference']})",
                      ""]
        lines += [RUN_ELSEWHERE, "```sh", _relative(item["command"]), "```", ""]
    if record.get("scene"):
        scene = record["scene"]
        lines += ["## In a Blender scene", "",
                  "The LOx post's volume in a scene with Cycles surfaces (`scripts/scene_renders.py`): a red box "
                  "in front of the volume, a white one inside it, a ground plane. First Cycles with *Composite "
                  "Volumes*: the volume composited into Cycles' render of the surfaces, each ray of the volume "
                  "ending at the first surface; then the bivar engine alone, where the surfaces draw nothing "
                  "but still end the rays.", "",
                  " ".join(f"![{Path(p).stem}]({p})" for p in scene["pictures"]), "",
                  "<!-- not run: needs Blender; tests/blender/ render these scenes' parts -->",
                  "```sh", scene["command"], "```", ""]
    if record.get("strips"):
        width, height = STRIP_SIZE
        lines += ["## One parameter at a time", "",
                  f"Each row varies one field of a gallery entry's transfer function (or the mode), left to "
                  f"right, at {width}x{height}; where given, the numbers are each picture's max abs "
                  "difference from the first (premultiplied RGBA).", ""]
        for strip in record["strips"]:
            diffs = ", ".join(f"{d:.2g}" for d in strip["max_abs"][1:])
            note = f" (max abs from the first: {diffs})" if strip["compare"] else ""
            lines += [f"**{strip['name']}** ({strip['entry']}): {strip['caption']}{note}.", "",
                      f"![{strip['name']}]({strip['picture']})", ""]
    return "\n".join(lines)


def _relative(command: str) -> str:
    """A recorded command with this checkout's absolute path taken out (it runs from the repository root)."""
    root = str(Path(__file__).resolve().parent.parent) + "/"
    return command.replace(root, "")


def write_index(record: dict, path: Path) -> None:
    write_output(path, index_text(record))


def _timings(record: dict) -> dict:
    named = [*record["entries"], *record["strips"]]
    named += [{"name": k, **record[k]} for k in ("turntable", "series", "scene") if record.get(k)]
    return {item["name"]: item["seconds"] for item in named}


def _default_samples() -> Path:
    """``samples/`` of the checkout this package is in (the gallery's inputs live there)."""
    return Path(__file__).resolve().parent.parent / "samples"


def cmd_gallery(args) -> int:
    clock = time.perf_counter()
    whole = not args.only
    record = render_gallery(args.out_dir, samples=args.samples, backend=args.backend, names=args.only,
                            insets=not args.no_insets, strips=whole and not args.no_strips,
                            extras=whole and not args.no_extras, width=args.width, height=args.height)
    seconds = time.perf_counter() - clock
    out_dir = Path(args.out_dir)
    pictures = out_dir / GALLERY_DIR
    # The record without the seconds (machine noise) is what gallery.md is made from: the timings go apart.
    timings = _timings(record)
    for item in [*record["entries"], *record["strips"], record.get("turntable") or {}, record.get("series") or {},
                 record.get("scene") or {}]:
        item.pop("seconds", None)
    if whole:
        write_output(pictures / "gallery.json", json.dumps(record, indent=1) + "\n")
        write_index(record, out_dir / "gallery.md")
        print(f"wrote {out_dir / 'gallery.md'} and {pictures / 'gallery.json'}")
    write_output(pictures / "timings.json", json.dumps(
        {"backend": args.backend, "total_seconds": seconds, "entries": timings}, indent=1) + "\n")
    print(f"gallery: {len(record['entries'])} pictures and {len(record['strips'])} parameter strips in "
          f"{pictures}, {seconds:.1f} s (backend {args.backend})")
    return 0


def add_gallery_parser(commands) -> None:
    """Register ``bivar gallery`` on the CLI's sub-command parsers."""
    from .api import BACKENDS

    gallery = commands.add_parser("gallery", help="render the gallery (the paper's figures, our way) into a folder")
    gallery.add_argument("out_dir", help="folder to write into: pictures go to OUT_DIR/gallery/, the index "
                                         "to OUT_DIR/gallery.md")
    gallery.add_argument("--backend", choices=BACKENDS, default="gl",
                         help="gl (default) or cpu: the exact reference (minutes per picture)")
    gallery.add_argument("--only", nargs="+", metavar="NAME", choices=[e.name for e in GALLERY],
                         help="render only these entries (no index, strips, turntable or scene)")
    gallery.add_argument("--samples", help="the samples folder (default: the checkout's samples/)")
    gallery.add_argument("--width", type=int, help="override every camera's width")
    gallery.add_argument("--height", type=int, help="override every camera's height")
    gallery.add_argument("--no-insets", action="store_true", help="no transfer-function inset on the pictures")
    gallery.add_argument("--no-strips", action="store_true", help="skip the user guide's parameter strips")
    gallery.add_argument("--no-extras", action="store_true",
                         help="skip the turntable, the time series and the Blender scene (which needs bpy)")
    gallery.set_defaults(run=cmd_gallery)
