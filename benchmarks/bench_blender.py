"""Frame times of the Blender engine and viewport pass against the moderngl pass, same process, same camera.

    .venv/bin/python benchmarks/bench_blender.py [--size 512] [--repeat 3] [--sample bluntfin]

Runs bpy in module mode (headless; ``BLENDER_USER_RESOURCES`` in a temporary
folder), registers the repository's add-on, imports the sample through the
importer, points a Blender camera like the sample's ``bivar-camera/1`` and
renders with the bivar engine (``bpy.ops.render.render``: the whole engine
frame, result writing included), then the viewport's drawing function on a
512x512 offscreen (unchanged view, then a new view: the re-sort), then
``bivar.gl.render_gl`` for the same camera; the engine's F12 also with the
Volume Depth pass on (its search's extra draws). Prints the median frame times
and the difference between the two images.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time


from blender_scene import SAMPLES, sample_scene


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--sample", choices=sorted(SAMPLES), default="bluntfin")
    parser.add_argument("--mode", default="analytic", choices=("analytic", "approx", "1d"))
    args = parser.parse_args(argv)
    obj, cam, target = sample_scene(args.sample)
    obj.bivar.mode = args.mode
    import bpy
    import gpu
    import mathutils

    from bivar.blender import engine, storage, viewport
    from bivar.core.render import image_error
    from bivar.gl import GLStats, render_gl

    scene = bpy.context.scene
    scene.render.resolution_x = scene.render.resolution_y = args.size
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    bpy.context.view_layer.update()
    n_tets = storage.load_object(obj).n_tets

    times = []
    for _ in range(args.repeat + 1):
        clock = time.perf_counter()
        bpy.ops.render.render()
        times.append(time.perf_counter() - clock)
    # The same F12 with the Volume Depth pass (threshold 0.5): the search's extra rounds.
    layer = bpy.context.view_layer
    layer.bivar.volume_depth = True
    layer.update_render_passes()
    depth_times = []
    for _ in range(args.repeat):
        clock = time.perf_counter()
        bpy.ops.render.render()
        depth_times.append(time.perf_counter() - clock)
    layer.bivar.volume_depth = False
    layer.update_render_passes()
    dg = bpy.context.evaluated_depsgraph_get()
    view = engine.camera_view(cam.evaluated_get(dg), dg, args.size, args.size)
    camera = view.to_camera()
    from bivar.blender import volumes
    live = volumes.STATS[obj.name_full]

    # The engine's image (the pass's render, as the engine calls it) for the comparison.
    from bivar.blender import handlers
    tf = handlers.transfer_function(obj.bivar.tree)
    drawer = volumes.get_pass(obj, storage.load_object(obj))
    blender_image = drawer.render(tf, view, mode=args.mode, n_parts=obj.bivar.segments)

    # Viewport drawing function, offscreen, unchanged view and a turned view.
    V = cam.matrix_world.normalized().inverted()
    P = cam.evaluated_get(dg).calc_matrix_camera(dg, x=args.size, y=args.size)
    offscreen = gpu.types.GPUOffScreen(args.size, args.size, format="RGBA32F")
    vp_same, vp_turn = [], []
    for k in range(args.repeat):
        for turned, bucket in ((False, vp_same), (True, vp_turn)):
            Vk = (mathutils.Matrix.Rotation(0.05 * (k + 1), 4, "Z") @ V) if turned else V
            with offscreen.bind():
                fb = gpu.state.active_framebuffer_get()
                fb.clear(color=(0, 0, 0, 0), depth=1.0)
                clock = time.perf_counter()
                viewport.draw_view(dg, Vk, P, args.size, args.size, depth=True)
                fb.read_color(0, 0, 1, 1, 4, 0, "FLOAT")   # wait for the GPU
                bucket.append(time.perf_counter() - clock)
            if not turned:
                continue
            with offscreen.bind():  # back to the camera's view for the next "same view" frame
                viewport.draw_view(dg, V, P, args.size, args.size, depth=True)
    offscreen.free()

    # moderngl, same process, same camera.
    gl_times, gl_stats = [], GLStats()
    for _ in range(args.repeat + 1):
        clock = time.perf_counter()
        gl_image = render_gl(storage.load_object(obj), tf, camera, mode=args.mode, stats=gl_stats)
        gl_times.append(time.perf_counter() - clock)

    err = image_error(blender_image, gl_image)
    print(f"{args.sample}: {n_tets:,} tets, {live['cells_drawn']:,} drawn, mode {args.mode}, "
          f"{args.size}x{args.size}, {gpu.platform.renderer_get()}")
    print(f"{'what':46s} {'first s':>8s} {'median s':>9s}")
    print(f"{'Blender engine, bpy.ops.render.render':46s} {times[0]:8.3f} {statistics.median(times[1:]):9.3f}")
    print(f"{'Blender engine with the Volume Depth pass':46s} {'':8s} {statistics.median(depth_times):9.3f}")
    print(f"{'Blender viewport draw_view, same view':46s} {'':8s} {statistics.median(vp_same):9.3f}")
    print(f"{'Blender viewport draw_view, new view (re-sort)':46s} {'':8s} {statistics.median(vp_turn):9.3f}")
    print(f"{'moderngl render_gl (same view)':46s} {gl_times[0]:8.3f} {statistics.median(gl_times[1:]):9.3f}")
    print(f"Blender pass vs moderngl image: rmse {err['rmse']:.2e}, max {err['max_abs']:.2e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
