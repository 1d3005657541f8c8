"""Build a gallery entry's scene in Blender, from the gallery's definition (``bivar/gallery.py``).

The scene is what ``bivar gallery`` renders: the entry's mesh imported with
File > Import > Tetrahedral Mesh (bivar), its ``bivar-tf/1`` file imported
into a new transfer-function tree, its mode and segments, a scene camera
placed as its ``bivar-camera/1`` says, the *bivar* render engine at the
camera's resolution, the World colour set to the gallery's background, and
the Standard view transform, so that F12 gives the gallery's picture.

    # with bpy as a module (the checkout's add-on is registered for the run):
    .venv/bin/python scripts/gallery_scene.py bluntfin_2d --blend bluntfin_2d.blend [--render out.png]
    # inside Blender, with the extension installed:
    blender -b -P scripts/gallery_scene.py -- bluntfin_2d --blend bluntfin_2d.blend
    # then, anywhere the extension is installed:
    blender -b bluntfin_2d.blend -f 1            # writes the frame to the scene's output path
    .venv/bin/python scripts/gallery_scene.py --all --blend-dir scenes/   # one .blend per entry

``build_scene(package, name, samples)`` is the function the headless test
calls with the installed extension's package.
"""
from __future__ import annotations

import argparse
import atexit
import importlib
import math
import os
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXTENSION = "bl_ext.user_default.bivar"


def bivar_package():
    """The installed extension if Blender has it enabled, else the checkout's add-on, registered."""
    try:
        return importlib.import_module(EXTENSION)
    except ImportError:
        pass
    if "BLENDER_USER_RESOURCES" not in os.environ:   # a folder of this run's, removed when it ends
        folder = tempfile.mkdtemp(prefix="bivar_gallery_")
        atexit.register(shutil.rmtree, folder, True)
        os.environ["BLENDER_USER_RESOURCES"] = folder
    sys.path.insert(0, str(ROOT))
    import bivar

    bivar.register()
    return bivar


def place_camera(cam_obj, camera) -> None:
    """Point a Blender camera like a `bivar.core.camera.Camera` (perspective, vertical field of view)."""
    import mathutils

    if camera.is_ortho:
        cam_obj.data.type = "ORTHO"
        cam_obj.data.sensor_fit = "VERTICAL"
        cam_obj.data.ortho_scale = camera.ortho_height
    else:
        cam_obj.data.type = "PERSP"
        cam_obj.data.sensor_fit = "VERTICAL"
        cam_obj.data.angle_y = math.radians(camera.fov_y)
    forward, right, up = camera.basis()
    # Blender's camera looks down its local -Z with +Y up: the columns are right, up, -forward.
    basis = mathutils.Matrix([[right[i], up[i], -forward[i]] for i in range(3)])
    cam_obj.matrix_world = mathutils.Matrix.Translation(mathutils.Vector(camera.position)) @ basis.to_4x4()
    distance = float(((camera.target - camera.position) ** 2).sum() ** 0.5)
    cam_obj.data.clip_start, cam_obj.data.clip_end = 1e-3 * distance, 1e3 * distance


def _clear(package) -> None:
    """Empty the file of objects and of what earlier builds left (trees, meshes, cameras, histograms)."""
    import bpy

    tree_type = importlib.import_module(f"{package.__name__}.blender.nodes.base").TREE_IDNAME
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    for tree in [t for t in bpy.data.node_groups if t.bl_idname == tree_type]:
        bpy.data.node_groups.remove(tree)
    for image in [i for i in bpy.data.images if i.name.startswith("bivar histogram")]:
        bpy.data.images.remove(image)
    bpy.data.orphans_purge(do_recursive=True)


def build_scene(package, name: str, samples, *, width=None, height=None, transparent: bool = False):
    """Make the current scene entry ``name``'s scene; returns (volume object, camera object)."""
    import bpy

    gallery = importlib.import_module(f"{package.__name__}.gallery")
    load_camera = importlib.import_module(f"{package.__name__}.io.documents").load_camera
    engine = importlib.import_module(f"{package.__name__}.blender.engine")
    item = gallery.entry(name)
    samples = Path(samples)
    source = gallery.MESHES[item.mesh]
    _clear(package)
    scene = bpy.context.scene
    files = [str(samples / f) for f in source.files]
    options = {"q_filepath": files[1]} if len(files) == 2 else {}
    result = bpy.ops.import_mesh.bivar_tets(filepath=files[0], scalar=source.scalar, new_tree=False, **options)
    assert result == {"FINISHED"}, f"import of {files[0]} failed"
    obj = bpy.context.active_object
    obj.name = item.name
    result = bpy.ops.bivar.tf_import(filepath=str(item.tf_path(samples)), new_tree=True)
    assert result == {"FINISHED"}, f"import of {item.tf_path(samples)} failed"
    obj.bivar.tree.name = f"{item.tf_name} TF"
    obj.bivar.mode = item.mode
    obj.bivar.segments = item.segments

    camera = load_camera(item.camera_path(samples))
    cam = bpy.data.objects.new(f"{item.camera} camera", bpy.data.cameras.new(f"{item.camera} camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    place_camera(cam, camera)

    render = scene.render
    render.engine = engine.ENGINE_ID
    render.resolution_x, render.resolution_y = width or camera.width, height or camera.height
    render.resolution_percentage = 100
    render.film_transparent = transparent
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    # Without Film > Transparent the engine composites over the World's background: its Background
    # node's colour where the World uses nodes, else the World colour. Set both.
    world.color = gallery.BACKGROUND
    tree = world.node_tree if getattr(world, "use_nodes", True) else None
    for node in (tree.nodes if tree is not None else ()):
        if node.bl_idname == "ShaderNodeBackground":
            node.inputs["Color"].default_value = (*gallery.BACKGROUND, 1.0)
            node.inputs["Strength"].default_value = 1.0
    scene.view_settings.view_transform = "Standard"   # sRGB in the saved picture, as the CLI's PNG
    scene.view_settings.look = "None"
    scene.view_settings.exposure, scene.view_settings.gamma = 0.0, 1.0
    render.image_settings.file_format = "PNG"
    render.image_settings.color_mode = "RGBA" if transparent else "RGB"
    render.filepath = f"//{item.name}_"
    scene.frame_start = scene.frame_end = 1
    bpy.context.view_layer.update()
    return obj, cam


def main(argv=None) -> int:
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else (argv or sys.argv[1:])
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("entry", nargs="?", help="gallery entry (bivar gallery's picture names)")
    parser.add_argument("--all", action="store_true", help="every entry, one .blend each in --blend-dir")
    parser.add_argument("--samples", default=str(ROOT / "samples"))
    parser.add_argument("--blend", help="save the scene as this .blend")
    parser.add_argument("--blend-dir", help="with --all: the folder for the .blend files")
    parser.add_argument("--render", help="render it (F12) and save the picture here")
    parser.add_argument("--width", type=int)
    parser.add_argument("--height", type=int)
    args = parser.parse_args(argv)
    import bpy

    package = bivar_package()
    gallery = importlib.import_module(f"{package.__name__}.gallery")
    names = [e.name for e in gallery.GALLERY] if args.all else [args.entry]
    if not names[0]:
        parser.error("name an entry or give --all")
    for name in names:
        build_scene(package, name, args.samples, width=args.width, height=args.height)
        blend = Path(args.blend_dir) / f"{name}.blend" if args.all and args.blend_dir else args.blend
        if blend:
            bpy.ops.wm.save_as_mainfile(filepath=str(Path(blend).resolve()))
            print(f"wrote {blend}")
        if args.render:
            bpy.context.scene.render.filepath = str(Path(args.render).resolve())
            assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
            print(f"wrote {args.render}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
