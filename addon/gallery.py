"""The gallery: the paper's Section 6 figures, made our way on the three sample meshes.

``GALLERY`` is the one definition of every picture: which mesh, which
``bivar-tf/1`` file and ``bivar-camera/1`` file in ``samples/gallery/``, which
mode, and which figure of Song et al. it stands in for. Everything else is
derived from it:

- ``bivar gallery docs/`` renders every entry through ``bivar render`` (the
  same command line a user would type, printed as it runs) and draws each
  entry's (s, g) histogram with the widgets' footprints, then writes
  ``docs/gallery.md``, an index with the pictures, the captions and the
  commands;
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
class Entry:
    """One picture of the gallery."""

    name: str             # file stem of the picture and of its transfer function
    figure: str           # the paper's figure it stands in for, and on which data set
    mesh: str             # key of MESHES
    camera: str           # file stem of the camera in samples/gallery/
    mode: str = "analytic"
    segments: int = 10    # parts per segment in approx mode
    tf: str = ""          # file stem of the transfer function (default: the entry's name)
    caption: str = ""     # one line: what to look at

    @property
    def tf_name(self) -> str:
        return self.tf or self.name

    def tf_path(self, samples: Path) -> Path:
        return samples / GALLERY_DIR / f"{self.tf_name}_tf.json"

    def camera_path(self, samples: Path) -> Path:
        return samples / GALLERY_DIR / f"{self.camera}_camera.json"


BACKGROUND = (0.02, 0.02, 0.03)   # linear RGB under the PNGs

GALLERY = (
    Entry("bluntfin_1d", "Figure 2 (a), Blunt Fin: a banded 1D transfer function", "bluntfin", "bluntfin",
          mode="1d", tf="bluntfin_bands",
          caption="1D bands in density: the free stream and the plate's boundary layer fill the view"),
    Entry("bluntfin_2d", "Figure 2 (b), Blunt Fin: the same bands, limited to high gradient magnitude",
          "bluntfin", "bluntfin", tf="bluntfin_bands",
          caption="the same bands only where |grad| > 3: the homogeneous flow goes transparent and the "
                  "bow shock around the fin's nose and the layers at its root stand out"),
    Entry("lox_box", "Figure 5 (a), uniform 2D widget (M6 Wing in the paper): LOx post", "lox", "lox",
          caption="one box over (pressure, |grad|): only the steep pressure layer around the post shows"),
    Entry("bluntfin_gaussian", "Figure 5 (b), 2D Gaussian widget (X38 in the paper): Blunt Fin",
          "bluntfin", "bluntfin",
          caption="a Gaussian on the shock's (density, |grad|) peak (blue) and one on the compressed air "
                  "behind it (orange): the bow shock as a thin curved sheet before the fin's nose"),
    Entry("notch_triangle", "Figure 6 (a), triangle bands without lighting (Heatsink in the paper): "
          "notched plate", "notch", "notch",
          caption="stress contours as flat triangle-wave bands, crowding at the notch root"),
    Entry("notch_sine", "Figure 6 (b), sine bands with diffuse lighting (Heatsink in the paper): "
          "notched plate", "notch", "notch",
          caption="raised-cosine bands shaded by the stress gradient: the bands read as curved sheets"),
    Entry("bluntfin_gaussian_analytic", "Figure 7 (left), analytic pre-integration, Gaussian widget "
          "(X38 in the paper): Blunt Fin", "bluntfin", "bluntfin_nose", tf="bluntfin_gaussian",
          caption="the Figure 5 (b) Gaussians seen close to the fin's nose, integrated exactly along each ray"),
    Entry("bluntfin_gaussian_approx", "Figure 7 (right), approximated pre-integration, N = 10, same "
          "Gaussian: Blunt Fin", "bluntfin", "bluntfin_nose", mode="approx", segments=10,
          tf="bluntfin_gaussian",
          caption="10 linear parts per cell crossing: the same picture, within 1e-3 of the exact one"),
    Entry("lox_layers", "Figure 9 (top), semi-transparent iso-layers from narrow bands (Delta Wing in the "
          "paper): LOx post", "lox", "lox",
          caption="narrow triangle bands give nested, see-through pressure iso-layers"),
    Entry("lox_silhouette", "Figure 9 (bottom), silhouette enhancement of bivariate bands (Delta Wing in "
          "the paper): LOx post", "lox", "lox",
          caption="the silhouette term keeps each layer's edges seen side on and fades the faces seen head on"),
)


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


def _load_mesh(item: Entry, samples: Path):
    from .io.readers import read_mesh, read_plot3d

    source = MESHES[item.mesh]
    files = [samples / f for f in source.files]
    return read_plot3d(*files, scalar=source.scalar) if len(files) == 2 else read_mesh(files[0], scalar=source.scalar)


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
        tf_path = work / f"{strip.name}_{k}_tf.json"
        write_output(tf_path, json.dumps(tf))
        images += render_entry(variant, samples, width=STRIP_SIZE[0], height=STRIP_SIZE[1], tf=tf_path)
    gap = np.zeros((STRIP_SIZE[1], 4, 4), np.float32)
    row = np.concatenate([part for image in images for part in (image, gap)][:-1], axis=1)
    write_png(out, premultiplied_to_png_rgba(row, BACKGROUND))
    return {"max_abs": [float(np.abs(image - images[0]).max()) for image in images]}


def histogram_arguments(item: Entry, samples: Path, out: Path) -> list:
    return ["histogram", *MESHES[item.mesh].cli_arguments(samples), "--tf", str(item.tf_path(samples)),
            "--out", str(out)]


def _shell(argv: list) -> str:
    return " ".join(f'"{a}"' if " " in a else a for a in ["bivar", *argv])


def render_gallery(out_dir, *, samples=None, backend: str = "gl", names=None, histograms: bool = True,
                   strips: bool = True, width: int | None = None, height: int | None = None) -> tuple:
    """Render the gallery (or the entries ``names``) into ``out_dir``.

    Each entry renders through the Python API (`render_entry`, `bivar.histogram`), as the
    ``bivar render`` (and ``bivar histogram``) command printed for it does; with
    ``strips``, the user guide's parameter strips (GL backend) follow.
    Returns (one record per entry, one per strip).
    """
    from .api import histogram as histogram_of
    from .io.documents import load_transfer_function
    from .io.images import save_image
    from .io.output import open_output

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
    # The files written at the end are checked before the first (slow) render, the pictures by bivar render.
    for path in (out_dir / "gallery.md", pictures / "timings.json"):
        check_output(path)
    records, meshes = [], {}
    for item in items:
        clock = time.perf_counter()
        argv = render_arguments(item, samples, pictures / f"{item.name}.png", backend=backend,
                                width=width, height=height)
        print(f"$ {_shell(argv)}", flush=True)
        if item.mesh not in meshes:   # each sample mesh is read once
            meshes[item.mesh] = _load_mesh(item, samples)
        save_image(pictures / f"{item.name}.png", render_entry(item, samples, backend=backend, width=width,
                                                             height=height, mesh=meshes[item.mesh])[0], BACKGROUND)
        record = {"name": item.name, "figure": item.figure, "caption": item.caption, "command": _shell(argv),
                  "picture": f"{GALLERY_DIR}/{item.name}.png"}
        if histograms:   # one per transfer function: entries that share one share its histogram
            histogram = f"{GALLERY_DIR}/{item.tf_name}_histogram.png"
            if not any(r.get("histogram") == histogram for r in records):
                mesh = meshes[item.mesh]
                figure = histogram_of(mesh, load_transfer_function(item.tf_path(samples)),
                                      title=f"{Path(MESHES[item.mesh].files[-1]).name}: {mesh.scalar_name} x |grad|")
                with open_output(out_dir / histogram) as handle:
                    figure.savefig(handle, format="png")
            record["histogram"] = histogram
        record["seconds"] = time.perf_counter() - clock
        records.append(record)
    strip_records = []
    if strips:
        import tempfile

        with tempfile.TemporaryDirectory(prefix="bivar_strips_") as work:
            for strip in STRIPS:
                clock = time.perf_counter()
                print(f"strip {strip.name}: {strip.entry}, {strip.path} = {strip.values}", flush=True)
                result = render_strip(strip, samples, pictures / f"{strip.name}.png", Path(work))
                strip_records.append({"name": strip.name, "entry": strip.entry, "caption": strip.caption,
                                      "compare": strip.compare,
                                      "picture": f"{GALLERY_DIR}/{strip.name}.png", **result,
                                      "seconds": time.perf_counter() - clock})
    return records, strip_records


def write_index(records: list, strip_records: list, path: Path) -> None:
    """``docs/gallery.md``: each picture with the figure it stands in for, what to look at, its command."""
    lines = ["# Gallery", "",
             "The paper's Section 6 figures, made with bivar on the sample meshes (the paper's own data "
             "sets are not public). Written by `bivar gallery docs/` from the gallery's definition "
             "(`addon/gallery.py`, the module `bivar.gallery`); each picture's transfer function and "
             "camera are in `samples/gallery/`, its Blender scene comes from `scripts/gallery_scene.py`. "
             "Pictures are "
             "opaque over a dark background; the histograms show log(1 + vertex count) over "
             "(s, |grad s|) with each widget's footprint.", ""]
    for record in records:
        lines += [f"## {record['name']}", "", f"*{record['figure']}.* {record['caption'][0].upper()}"
                  f"{record['caption'][1:]}.", ""]
        images = f"![{record['name']}]({record['picture']})"
        if "histogram" in record:
            images += f" ![{record['name']} histogram]({record['histogram']})"
        lines += [images, "", "```sh", record["command"].replace(str(Path.cwd()) + "/", ""), "```", ""]
    if strip_records:
        lines += ["## One parameter at a time", "",
                  f"Each row varies one field of a gallery entry's transfer function (or the mode), left to "
                  f"right, at {STRIP_SIZE[0]}x{STRIP_SIZE[1]}; the numbers are each picture's max abs "
                  "difference from the first (premultiplied RGBA).", ""]
        for record in strip_records:
            diffs = ", ".join(f"{d:.2g}" for d in record["max_abs"][1:])
            note = f" (max abs from the first: {diffs})" if record["compare"] else ""
            lines += [f"**{record['name']}** ({record['entry']}): {record['caption']}{note}.", "",
                      f"![{record['name']}]({record['picture']})", ""]
    write_output(path, "\n".join(lines))


def _default_samples() -> Path:
    """``samples/`` of the checkout this package is in (the gallery's inputs live there)."""
    return Path(__file__).resolve().parent.parent / "samples"


def cmd_gallery(args) -> int:
    clock = time.perf_counter()
    records, strip_records = render_gallery(
        args.out_dir, samples=args.samples, backend=args.backend, names=args.only,
        histograms=not args.no_histograms, strips=not (args.only or args.no_strips),
        width=args.width, height=args.height)
    seconds = time.perf_counter() - clock
    out_dir = Path(args.out_dir)
    if not args.only:
        write_index(records, strip_records, out_dir / "gallery.md")
        print(f"wrote {out_dir / 'gallery.md'}")
    write_output(out_dir / GALLERY_DIR / "timings.json", json.dumps(
        {"backend": args.backend, "total_seconds": seconds,
         "entries": {r["name"]: r["seconds"] for r in records + strip_records}}, indent=1) + "\n")
    print(f"gallery: {len(records)} pictures and {len(strip_records)} parameter strips in "
          f"{out_dir / GALLERY_DIR}, {seconds:.1f} s "
          f"(backend {args.backend})")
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
                         help="render only these entries (no index is written)")
    gallery.add_argument("--samples", help="the samples folder (default: the checkout's samples/)")
    gallery.add_argument("--width", type=int, help="override every camera's width")
    gallery.add_argument("--height", type=int, help="override every camera's height")
    gallery.add_argument("--no-histograms", action="store_true", help="skip the histogram pictures")
    gallery.add_argument("--no-strips", action="store_true", help="skip the user guide's parameter strips")
    gallery.set_defaults(run=cmd_gallery)
