"""The Blender guide's pictures of passes and view layers (docs/blender_pictures/), made headless.

    .venv/bin/python scripts/blender_pictures.py [--size 320x180] [--samples 16] [--out docs/blender_pictures]

bpy in module mode with the repository's add-on: the README's scene (`scene_renders.showcase_scene`:
the LOX sample, a ground plane, a red box in front of the volume, a white one inside it, a sun), the
volume in a collection "Volumes", the red box in "Boxes". Writes

- ``layer_all.png``, ``layer_holdout.png``, ``layer_no_front_box.png``: Cycles with *Composite
  Volumes*, one view layer each (everything; the volume's collection held out; the red box's
  collection excluded, so the volume's rays pass where it was);
- ``pass_combined.png``, ``pass_depth.png``, ``pass_volume_depth.png``, ``pass_index.png``: the
  bivar engine's Combined, Depth (surfaces and volume together), Volume Depth (threshold 0.5) and
  IndexOB passes; depths as grey levels from near (white) to far (dark), black where nothing is
  (Volume Depth over its own range, which is shorter).

Prints the time of each render. Small PNGs (about 30-90 KB each).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
from scene_renders import showcase_scene  # noqa: E402


def read_exr(bpy, path):
    img = bpy.data.images.load(str(path), check_existing=False)
    img.alpha_mode = "PREMUL"
    pixels = np.empty(len(img.pixels), np.float32)
    img.pixels.foreach_get(pixels)
    width, height = img.size
    bpy.data.images.remove(img)
    return pixels.reshape(height, width, 4)[::-1].copy()


def depth_grey(depth, near, far):
    """View depths as grey levels: white at `near`, dark at `far`, black where nothing is (>= 1e9)."""
    seen = depth < 1e9
    level = np.clip((far - depth) / (far - near), 0.0, 1.0) * 0.85 + 0.15
    grey = np.where(seen, level, 0.0)
    return (np.repeat(grey[..., None], 3, axis=-1) * 255 + 0.5).astype(np.uint8)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", default="320x180")
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--out", default=str(ROOT / "docs" / "blender_pictures"))
    args = parser.parse_args(argv)
    width, height = map(int, args.size.lower().split("x"))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    obj, cam, target, front = showcase_scene(width, height)
    import bpy

    from bivar.blender import compositing
    from bivar.io.images import write_png

    scene = bpy.context.scene
    render = scene.render
    front.pass_index = 2
    obj.pass_index = 1
    for name, member in (("Volumes", obj), ("Boxes", front)):
        collection = bpy.data.collections.new(name)
        scene.collection.children.link(collection)
        for users in list(member.users_collection):
            users.objects.unlink(member)
        collection.objects.link(member)
    bpy.context.view_layer.objects.active = obj
    first = scene.view_layers[0]
    layers = {"all": first, "holdout": scene.view_layers.new("Volume held out"),
              "no_front_box": scene.view_layers.new("No front box")}
    layers["holdout"].layer_collection.children["Volumes"].holdout = True
    layers["no_front_box"].layer_collection.children["Boxes"].exclude = True

    tree, output = compositing._tree(scene)
    node = tree.nodes.new("CompositorNodeRLayers")
    node.scene = scene
    tree.links.new(node.outputs["Image"], output)
    render.use_compositing = True

    def shoot(path, what):
        clock = time.perf_counter()
        render.filepath = str(path)
        assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
        print(f"{what}: {time.perf_counter() - clock:.1f} s -> {path}", flush=True)

    # The passes, with the bivar engine (first layer only).
    for key, layer in layers.items():
        layer.use = key == "all"
    first.use_pass_z = first.use_pass_object_index = True
    first.bivar.volume_depth, first.bivar.depth_threshold = True, 0.5
    first.update_render_passes()
    render.image_settings.file_format = "PNG"
    shoot(out / "pass_combined.png", "bivar Combined")
    settings = render.image_settings
    settings.file_format, settings.color_depth, settings.color_mode = "OPEN_EXR", "32", "RGBA"
    values = {}
    scratch = out / "scratch.exr"
    for name in ("Depth", "VolumeDepth", "IndexOB"):
        tree.links.new(node.outputs[name], output)
        shoot(scratch, f"bivar {name}")
        values[name] = read_exr(bpy, scratch)[..., 0]
    scratch.unlink()
    seen = values["Depth"][values["Depth"] < 1e9]
    near, far = float(seen.min()), float(np.percentile(seen, 99))
    write_png(out / "pass_depth.png", depth_grey(values["Depth"], near, far))
    crossed = values["VolumeDepth"][values["VolumeDepth"] < 1e9]   # its own range: it spans less
    write_png(out / "pass_volume_depth.png", depth_grey(values["VolumeDepth"], float(crossed.min()),
                                                        float(crossed.max())))
    index = values["IndexOB"]
    palette = np.array([[0, 0, 0], [255, 190, 60]], np.uint8)
    write_png(out / "pass_index.png", palette[(index == 1).astype(int)])
    first.use_pass_z = first.use_pass_object_index = False
    first.bivar.volume_depth = False
    first.update_render_passes()

    # Cycles with Composite Volumes, one layer at a time.
    tree.links.new(node.outputs["Image"], output)
    settings.file_format, settings.color_depth, settings.color_mode = "PNG", "8", "RGB"
    render.engine = "CYCLES"
    scene.cycles.samples = args.samples
    scene.cycles.device = "CPU"
    for key, layer in layers.items():
        for other in layers.values():
            other.use = other is layer
        node.layer = layer.name
        assert bpy.ops.bivar.composite_setup() == {"FINISHED"}
        shoot(out / f"layer_{key}.png", f"Cycles ({args.samples} samples) + composite, layer {layer.name!r}")
    return 0


if __name__ == "__main__":
    status = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)   # Blender 5.0 crashed at interpreter exit after the Cycles renders (all files written)
