"""The README's scene pictures: a volume with an opaque box in front of it and one inside it.

    .venv/bin/python scripts/scene_renders.py [--size 640x360] [--samples 32] [--out docs]

bpy in module mode with the repository's add-on: the LOX sample and its
transfer function (`benchmarks/blender_scene.py`), a ground plane, a red box
between the camera and the volume, a white box inside it, a sun. Renders
``scene_bivar.png`` (the bivar engine alone: the boxes are not drawn but end
the rays, over the World's colour) and ``scene_cycles.png`` (Cycles with
*Composite Volumes*: the volume over Cycles' render of the surfaces), and
prints the times.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
from blender_scene import sample_scene  # noqa: E402


def material(bpy, name, rgb):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (*rgb, 1.0)
    mat.diffuse_color = (*rgb, 1.0)
    return mat


def showcase_scene(width: int, height: int):
    """The LOX sample with a ground plane, a red box in front of it, a white box inside it and a sun.

    Returns (volume object, camera, target, red box); the scene renders at width x height, the
    Standard view transform, over a dark World.
    """
    obj, cam, target = sample_scene("lox")
    import bpy
    import mathutils

    scene = bpy.context.scene
    render = scene.render
    render.resolution_x, render.resolution_y, render.resolution_percentage = width, height, 100
    render.image_settings.file_format = "PNG"
    scene.view_settings.view_transform = "Standard"
    cam.data.sensor_fit = "AUTO"
    cam.data.lens = 32.0
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.03, 0.035, 0.045, 1.0)

    eye = mathutils.Vector(cam.location)
    to_eye = (eye - target).normalized()
    side = to_eye.cross(mathutils.Vector((0.0, 0.0, 1.0))).normalized()
    bpy.ops.mesh.primitive_plane_add(size=30.0, location=(0.0, 0.0, -0.9))
    bpy.context.active_object.data.materials.append(material(bpy, "ground", (0.35, 0.33, 0.3)))
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=target + 3.2 * to_eye + 1.1 * side - mathutils.Vector((0, 0, 0.6)),
                                    rotation=(0.0, 0.0, 0.5))
    front = bpy.context.active_object
    front.data.materials.append(material(bpy, "front", (0.8, 0.12, 0.08)))
    bpy.ops.mesh.primitive_cube_add(size=1.6, location=target - 1.0 * side, rotation=(0.3, 0.4, 0.2))
    bpy.context.active_object.data.materials.append(material(bpy, "inside", (0.85, 0.85, 0.8)))
    bpy.ops.object.light_add(type="SUN", rotation=(0.7, 0.2, 0.9))
    bpy.context.active_object.data.energy = 3.0
    bpy.context.view_layer.objects.active = obj
    return obj, cam, target, front


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", default="640x360")
    parser.add_argument("--samples", type=int, default=32)
    parser.add_argument("--out", default=str(ROOT / "docs"))
    args = parser.parse_args(argv)
    width, height = map(int, args.size.lower().split("x"))
    obj, cam, target, _ = showcase_scene(width, height)
    import bpy

    scene = bpy.context.scene
    render = scene.render
    out = Path(args.out)
    clock = time.perf_counter()
    render.filepath = str(out / "scene_bivar.png")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    print(f"bivar engine: {time.perf_counter() - clock:.1f} s -> {render.filepath}")

    render.engine = "CYCLES"
    scene.cycles.samples = args.samples
    scene.cycles.device = "CPU"
    assert bpy.ops.bivar.composite_setup() == {"FINISHED"}
    clock = time.perf_counter()
    render.filepath = str(out / "scene_cycles.png")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    print(f"Cycles ({args.samples} samples) + bivar composite: {time.perf_counter() - clock:.1f} s -> {render.filepath}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
