"""Prototype: a compute-shader ray caster for bivar's exact image, timed against the PT raster pass.

    .venv/bin/python benchmarks/proto_compute_raycast.py [--samples lox synthetic1m bluntfin]
                         [--modes analytic 1d] [--frames 3] [--size 512x512] [--layers 8]
                         [--local 8x8] [--no-seams] [--no-ert-check]

Design (GLSL in benchmarks/proto_compute/, the integration math is the
project's addon/shaders/*.glsl, assembled with bivar.shaderlib):

- per mesh: `bivar.plan.prepare_cells` records split into two std430 buffers,
  ``geo`` (4 inward face planes + 4 neighbour ids, 80 B/cell: all the walk
  reads per visited cell) and ``fld`` (P0 + culling mask, the 5 linear fields,
  96 B/cell: read only for cells that integrate); the neighbour table comes
  from ``table.adjacency`` (face index per side by matching the shared
  plane); a face with more than one partner across a non-conforming seam is
  left at -1 (treated as boundary). The faces left at -1 form the "boundary".
- per frame, entry layers: the boundary faces are rasterized, each triangle
  grown by 1/32 pixel (so a pixel centre on an edge reaches both faces), and
  a fragment is kept only where the exact ray crosses its cell (the cell's
  4-plane interval, 1e-5 relative slack for cells crossed at a corner) and
  enters it by that face; the key is the cell's l_in. A depth peel (depth =
  l_in / l_max; layer k keeps the nearest entry beyond layer k-1, an exact
  comparison of the same float) runs up to ``--layers`` passes, stopping at
  the first empty layer (occlusion query); each layer is copied
  (glReadPixels into the buffer) into an SSBO.
- the compute pass, one invocation per pixel: start at layer 0's cell, in each
  cell clip the ray against the 4 planes exactly as pt_fragment.glsl's
  clip_plane, integrate (integrate_segment + shade_segment), composite front
  to back, step across the nearest exiting face; at a face without neighbour
  go on at the first later entry layer with l > l_exit - eps (re-entry of a
  non-convex mesh, seams, holes left by degenerate cells); stop at T < 1e-7.
  Where the ray misses the cell it stepped into (float32 near-tie of the
  previous cell's two nearest exits, at an edge) it takes the other exit.

Both passes render the same turning cameras interleaved (PT frame, then the
caster's, per camera), after one untimed frame each (compilation); errors are
taken at the first camera (the one the cached references were made with).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
PROTO = HERE / "proto_compute"
PREAMBLE = "#version 450 core"


# ---------------------------------------------------------------------------
# Per-mesh tables

def neighbour_table(table, seams: bool = True):
    """(m, 4) int32 neighbour across each local face (-1: boundary, or an ambiguous seam face)."""
    m = table.n_cells
    planes = table.records[:, 12:28].reshape(m, 4, 4).astype(np.float64)
    adj = table.adjacency
    a, b, normal = adj.a, adj.b, adj.normal   # normal points from a into b = b's inward normal
    ka = np.argmax(np.einsum("fkc,fc->fk", planes[a, :, :3], -normal), axis=1)
    kb = np.argmax(np.einsum("fkc,fc->fk", planes[b, :, :3], normal), axis=1)
    qa = np.einsum("fc,fc->f", planes[a, ka, :3], -normal)
    qb = np.einsum("fc,fc->f", planes[b, kb, :3], normal)
    good = (qa > 0.999) & (qb > 0.999)
    nb = np.full((m, 4), -1, np.int64)
    slot_a, slot_b = a * 4 + ka, b * 4 + kb
    slots = np.concatenate([slot_a[good], slot_b[good]])
    other = np.concatenate([b[good], a[good]])
    count = np.bincount(slots, minlength=4 * m)
    unique = count[slots] == 1
    flat = nb.reshape(-1)
    flat[slots[unique]] = other[unique]
    info = {"arcs": len(a), "unmatched": int((~good).sum()),
            "ambiguous_slots": int((count > 1).sum()), "boundary_slots": int((nb[table.drawable] < 0).sum())}
    if not seams:   # keep only conforming faces (the two cells share 3 points)
        conforming = _conforming(table, a, b)
        drop = ~conforming
        flat[slot_a[drop]] = -1
        flat[slot_b[drop]] = -1
        info["boundary_slots"] = int((nb[table.drawable] < 0).sum())
    return nb.astype(np.int32), info


_MESH_TETS = {}


def _conforming(table, a, b):
    tets = _MESH_TETS["tets"]
    ta, tb = np.sort(tets[a], axis=1), np.sort(tets[b], axis=1)
    shared = np.zeros(len(a), int)
    for k in range(4):
        shared += (ta[:, [k]] == tb).any(axis=1)
    return shared == 3


_OTHERS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


def boundary_faces(table, nb):
    """Vertex data of the faces without neighbour (3 per face: this corner, the other two, 4 cell + face), count."""
    m = table.n_cells
    pos = table.records[:, :12].reshape(m, 4, 3)
    cell, k = np.nonzero((nb < 0) & table.drawable[:, None])
    tri = pos[cell[:, None], _OTHERS[k]]                      # (f, 3, 3)
    data = np.empty((len(cell), 3), dtype=[("p", "f4", 3), ("q", "f4", 3), ("r", "f4", 3), ("id", "i4")])
    for corner in range(3):
        data["p"][:, corner] = tri[:, corner]
        data["q"][:, corner] = tri[:, (corner + 1) % 3]
        data["r"][:, corner] = tri[:, (corner + 2) % 3]
    data["id"] = (4 * cell + k).astype(np.int32)[:, None]
    return data.reshape(-1), len(cell)


# ---------------------------------------------------------------------------

class ComputeCaster:
    """The prototype: entry layers by a depth peel of the boundary faces, then one compute invocation per pixel."""

    def __init__(self, ctx, planner, *, max_layers=8, local=(8, 8), seams=True, max_steps=1 << 16):
        import moderngl

        self.mgl = moderngl
        self.ctx, self.planner = ctx, planner
        self.table = planner.cells
        self.max_layers, self.local, self.max_steps = max_layers, local, max_steps
        self.tie = 1e-6
        clock = time.perf_counter()
        rec = self.table.records
        m = self.table.n_cells
        nb, self.nb_info = neighbour_table(self.table, seams)
        geo = np.empty((m, 20), np.float32)
        geo[:, :16] = rec[:, 12:28]
        geo[:, 16:] = nb.view(np.float32)
        self._fld = np.empty((m, 24), np.float32)
        self._fld[:, :3] = rec[:, :3]
        self._fld[:, 3] = 0.0
        self._fld[:, 4:] = rec[:, 28:48]
        self.geo = ctx.buffer(geo.tobytes())
        self.fld = ctx.buffer(self._fld.tobytes())
        faces, self.n_faces = boundary_faces(self.table, nb)
        self.faces_vbo = ctx.buffer(faces.tobytes())
        self.setup_seconds = time.perf_counter() - clock
        self._mask_key = None
        self._programs = {}
        self._size = None
        self._fb_tex = None
        self._ubo = None
        self._shader_dir = tempfile.TemporaryDirectory(prefix="bivar_proto_")
        from bivar.shaderlib import shader_dir

        for f in shader_dir().glob("*.glsl"):
            os.symlink(f, Path(self._shader_dir.name) / f.name)
        for f in PROTO.iterdir():
            os.symlink(f, Path(self._shader_dir.name) / f.name)
        pts = np.asarray(planner.mesh.points, float) - self.table.origin
        self._corners = np.array([[x, y, z] for x in (pts[:, 0].min(), pts[:, 0].max())
                                  for y in (pts[:, 1].min(), pts[:, 1].max())
                                  for z in (pts[:, 2].min(), pts[:, 2].max())])

    # ------------------------------------------------------------------ programs
    def _declarations(self, defines):
        from bivar.plan import interface

        lines = [interface.struct_source(defines),
                 f"layout(std140, binding = 0) uniform BivarBlock {{ {interface.BLOCK_TYPE} {interface.BLOCK_NAME}; }};"]
        lines += [f"#define {k} {v}" for k, v in interface.NAMES.items()]
        if "NEEDS_FB_TABLE" in defines:
            lines.append("layout(binding = 1) uniform sampler2D fb_table;")
        return "\n".join(lines)

    def programs(self, defines, ert=True):
        import json

        from bivar.shaderlib import ShaderError, assemble

        key = json.dumps(defines, sort_keys=True) + str(ert)
        if key not in self._programs:
            folder = Path(self._shader_dir.name)
            cdef = dict(defines, LOCAL_X=self.local[0], LOCAL_Y=self.local[1], MAX_STEPS=self.max_steps)
            if not ert:
                cdef["NO_ERT"] = True
            comp = assemble("raycast.comp", preamble=PREAMBLE, defines=cdef,
                            declarations=self._declarations(defines), folder=folder)
            edef = {k: v for k, v in defines.items() if k in ("ORTHO",) or k.startswith("N_")}
            vert = assemble("entry.vert", preamble=PREAMBLE, defines=edef, declarations=self._declarations(edef),
                            folder=folder)
            frag = assemble("entry.frag", preamble=PREAMBLE, defines=edef, declarations=self._declarations(edef),
                            folder=folder)
            try:
                cs = self.ctx.compute_shader(comp.text)
            except Exception as error:
                raise ShaderError("compute shader: " + comp.explain(str(error))) from None
            try:
                prog = self.ctx.program(vertex_shader=vert.text, fragment_shader=frag.text)
            except Exception as error:
                raise ShaderError("entry program: " + frag.explain(vert.explain(str(error)))) from None
            vao = self.ctx.vertex_array(prog, [(self.faces_vbo, "3f 3f 3f 1i", "in_pos", "in_q", "in_r", "in_face")])
            self._programs[key] = (cs, prog, vao, edef)
        return self._programs[key]

    def _targets(self, width, height):
        if self._size == (width, height):
            return
        ctx = self.ctx
        self.color = ctx.texture((width, height), 4, dtype="f4")
        self.stats_img = ctx.texture((width, height), 4, dtype="f4")
        self.layer_tex = [ctx.texture((width, height), 2, dtype="f4") for _ in range(2)]
        for t in self.layer_tex:
            t.filter = (self.mgl.NEAREST, self.mgl.NEAREST)
        self.depth = ctx.depth_renderbuffer((width, height))
        self.layer_fbo = [ctx.framebuffer(color_attachments=[t], depth_attachment=self.depth) for t in self.layer_tex]
        self.entry = ctx.buffer(reserve=self.max_layers * width * height * 8)
        self.query = ctx.query(samples=True)
        self._size = (width, height)

    def _fb_table(self):
        if self._fb_tex is None:
            from bivar.core import tables

            table = tables.load_table(tables.RAMP)
            n = table.shape[0]
            self._fb_tex = self.ctx.texture((n, n), 2, table.tobytes(), dtype="f4")
            self._fb_tex.filter = (self.mgl.LINEAR, self.mgl.LINEAR)
            self._fb_tex.repeat_x = self._fb_tex.repeat_y = False
        return self._fb_tex

    # ------------------------------------------------------------------ frame
    def render(self, tf, camera, mode="analytic", *, ert=True, info=None, n_parts=10):
        """(height, width, 4) premultiplied RGBA, row 0 at the top; `info` gets the time split and counts."""
        from bivar.plan import FrameStats, View
        from bivar.plan.planner import program_defines

        mgl, ctx, planner = self.mgl, self.ctx, self.planner
        clock = time.perf_counter()
        info = info if info is not None else {}
        view = View.from_camera(camera)
        stats = FrameStats()
        cull_key = planner._cull(tf, mode, stats)          # the PT pass's culling (once per TF)
        defines = program_defines(tf, mode, view, max_pieces=planner._pieces, n_parts=n_parts)
        if cull_key != self._mask_key:                     # per-cell culling mask, only when the TF changes
            keep = planner._keep
            if "WIDGET_MASK" in defines:
                mask = planner._masks(tf, np.arange(self.table.n_cells)) * keep
            else:
                mask = keep.astype(np.int64)
            self._fld[:, 3] = mask.astype(np.float32)
            self.fld.write(self._fld.tobytes())
            self._mask_key = cull_key
        A, t, to_local = np.eye(3), np.zeros(3), np.eye(3)
        uniforms = planner._uniforms(tf, view, mode, n_parts, defines, A, t, to_local)
        width, height = view.width, view.height
        cs, prog, vao, edef = self.programs(defines, ert)
        self._targets(width, height)
        data = uniforms.tobytes()
        if self._ubo is None or self._ubo.size != len(data):
            self._ubo = ctx.buffer(reserve=len(data))
        self._ubo.write(data)
        self._ubo.bind_to_uniform_block(0)
        eye = np.asarray(view.position, float) - self.table.origin
        lmax = 1.01 * float(np.linalg.norm(self._corners - eye, axis=1).max())
        info["cpu_ms"] = 1e3 * (time.perf_counter() - clock)

        # Entry layers: depth peel of the boundary faces.
        clock = time.perf_counter()
        self.geo.bind_to_storage_buffer(0)
        ctx.enable(mgl.DEPTH_TEST)
        ctx.disable(mgl.BLEND | mgl.CULL_FACE)
        ctx.depth_func = "<"
        prog["u_lmax"].value = lmax
        if "prev_layer" in prog:
            prog["prev_layer"].value = 3
        layers = 0
        for k in range(self.max_layers):
            fbo = self.layer_fbo[k % 2]
            fbo.use()
            fbo.viewport = (0, 0, width, height)
            fbo.clear(3.0e38, -1.0, 0.0, 0.0, depth=1.0)
            prog["u_peel"].value = int(k > 0)
            if k > 0:
                self.layer_tex[(k - 1) % 2].use(location=3)
            with self.query:
                vao.render(mgl.TRIANGLES)
            if self.query.samples == 0:
                break
            fbo.read_into(self.entry, components=2, dtype="f4", write_offset=k * width * height * 8)
            layers += 1
        ctx.disable(mgl.DEPTH_TEST)
        ctx.finish()
        info["peel_ms"] = 1e3 * (time.perf_counter() - clock)
        info["layers"] = layers
        info["layers_capped"] = layers == self.max_layers

        # The walk.
        clock = time.perf_counter()
        self.geo.bind_to_storage_buffer(0)
        self.fld.bind_to_storage_buffer(1)
        self.entry.bind_to_storage_buffer(2)
        self.color.bind_to_image(0, read=False, write=True)
        self.stats_img.bind_to_image(1, read=False, write=True)
        if "NEEDS_FB_TABLE" in defines:
            self._fb_table().use(location=1)
        cs["u_layers"].value = layers
        cs["u_eps"].value = 1e-5 * self.table.diagonal
        if "u_tie" in cs:
            cs["u_tie"].value = self.tie * self.table.diagonal
        ctx.memory_barrier()
        cs.run(-(-width // self.local[0]), -(-height // self.local[1]))
        ctx.memory_barrier()
        ctx.finish()
        info["compute_ms"] = 1e3 * (time.perf_counter() - clock)
        clock = time.perf_counter()
        image = np.frombuffer(self.color.read(), np.float32).reshape(height, width, 4)[::-1].copy()
        info["readback_ms"] = 1e3 * (time.perf_counter() - clock)
        info["stats"] = np.frombuffer(self.stats_img.read(), np.float32).reshape(height, width, 4)[::-1].copy()
        err = ctx.error
        if err != "GL_NO_ERROR":
            raise RuntimeError(f"GL error {err}")
        return image


# ---------------------------------------------------------------------------

def ray_counts(stats, image):
    """Walk statistics over the pixels whose ray entered the mesh."""
    visited, segments, reentries, terminated = (stats[..., k] for k in range(4))
    hit = visited > 0
    n = max(int(hit.sum()), 1)
    return {"rays": int(hit.sum()), "visited": float(visited[hit].sum() / n), "max_visited": int(visited.max()),
            "segments": float(segments[hit].sum() / n), "reentries": float(reentries[hit].sum() / n),
            "terminated": float(terminated[hit].sum() / n), "total_visited": float(visited.sum())}


def cpu_pixels(mesh, tf, camera, pixels, mode):
    """The exact CPU pipeline (render_cpu's steps) for a few pixels: (k, 4) premultiplied RGBA.

    `pixels` are (row from the top, column) pairs; trace_segments tests every
    kept cell against every ray, so keep the list short.
    """
    from dataclasses import replace

    from bivar.core.integrate import composite_front_to_back, integrate_segments
    from bivar.core.raycast import TetInterpolator, trace_segments
    from bivar.core.render import shade_segments
    from bivar.core.transfer import visible_cells

    keep = visible_cells(mesh, tf, mode)
    visible = replace(mesh, tets=mesh.tets[keep], degenerate=mesh.degenerate[keep])
    origins, directions = camera.rays()
    flat = np.array([r * camera.width + c for r, c in pixels])
    o_all, d_all = origins[flat], directions[flat]
    seg = trace_segments(visible, o_all, d_all)
    o, d = o_all[seg.ray], d_all[seg.ray]
    interp = TetInterpolator(visible)
    s_f, g_f, _ = interp(seg.tet, o + seg.l_in[:, None] * d)
    s_b, g_b, _ = interp(seg.tet, o + seg.l_out[:, None] * d)
    _, _, grad = interp(seg.tet, o + (0.5 * (seg.l_in + seg.l_out))[:, None] * d)
    tau, rgb = integrate_segments(tf, seg.length, s_f, g_f, s_b, g_b, mode=mode)
    rgb, alpha = shade_segments(tf, rgb, tau, grad, d)
    color, through = composite_front_to_back(seg.ray, len(flat), rgb, 1.0 - alpha)
    return np.concatenate([color, (1.0 - through)[:, None]], axis=1)


def spot_check(mesh, tf, camera, mode, images, n_worst=12, n_random=12, seed=1):
    """Max abs error of each image (name -> image) at the pixels where they differ most, and at random ones."""
    names = list(images)
    diff = np.abs(images[names[0]].astype(np.float64) - images[names[1]]).max(axis=2)
    worst = np.argsort(diff.ravel())[::-1][:n_worst]
    covered = np.nonzero(np.maximum(images[names[0]][..., 3], images[names[1]][..., 3]).ravel() > 0)[0]
    rng = np.random.default_rng(seed)
    rand = rng.choice(covered, size=min(n_random, len(covered)), replace=False)
    out = {}
    for label, flat in (("worst", worst), ("random", rand)):
        pixels = [divmod(int(k), camera.width) for k in flat]
        ref = cpu_pixels(mesh, tf, camera, pixels, mode)
        rows, cols = zip(*pixels)
        out[label] = {n: float(np.abs(images[n][rows, cols].astype(np.float64) - ref).max()) for n in names}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", nargs="+", default=["lox", "synthetic1m", "bluntfin"],
                        choices=["lox", "bluntfin", "synthetic1m"])
    parser.add_argument("--modes", nargs="+", default=["analytic", "1d"], choices=["analytic", "1d"])
    parser.add_argument("--frames", type=int, default=3)
    parser.add_argument("--size", default="512x512")
    parser.add_argument("--layers", type=int, default=8, help="most entry layers peeled per frame")
    parser.add_argument("--local", default="8x8", help="compute work-group size")
    parser.add_argument("--no-seams", action="store_true", help="treat every non-conforming seam face as boundary")
    parser.add_argument("--no-ert-check", action="store_true", help="skip the run without early termination")
    parser.add_argument("--no-pt", action="store_true", help="caster only (no PT timing / comparison)")
    parser.add_argument("--spot", action="store_true",
                        help="without a cached reference: CPU spot check at the pixels where PT and caster differ most")
    parser.add_argument("--out", default=str(ROOT / "out" / "bench_gl"))
    args = parser.parse_args(argv)
    size = tuple(int(v) for v in args.size.lower().split("x"))
    local = tuple(int(v) for v in args.local.lower().split("x"))

    import moderngl

    from bench_gl import load_sample, turning
    from bivar.core.render import image_error
    from bivar.gl import GLRenderer
    ctx = moderngl.create_standalone_context(backend="egl", require=430)   # stays current (a script)
    print(f"{ctx.info['GL_RENDERER']} / {ctx.info['GL_VERSION']}, {os.cpu_count()} cores", flush=True)
    rows = []
    for name in args.samples:
        mesh, tf, camera = load_sample(name)
        _MESH_TETS["tets"] = np.asarray(mesh.tets, np.int64)
        pt = GLRenderer(mesh, context=ctx)
        with pt._active:   # one current context for both passes (re-entrant for the PT renderer)
            caster = ComputeCaster(ctx, pt.planner, max_layers=args.layers, local=local, seams=not args.no_seams)
            print(f"{name}: {mesh.n_tets:,} tets, caster setup {caster.setup_seconds:.2f} s, {caster.n_faces:,} boundary "
                  f"faces rasterized, adjacency {caster.nb_info}", flush=True)
            cameras = turning(camera, size, args.frames)
            for mode in args.modes:
                ref_path = Path(args.out) / f"ref_{name}_{size[0]}x{size[1]}_{mode}.npy"
                ref = np.load(ref_path) if ref_path.exists() else None
                # Untimed first frames (compile), at the reference camera.
                pt_img = None if args.no_pt else pt.render(tf, cameras[0], mode=mode)
                info0 = {}
                rc_img = caster.render(tf, cameras[0], mode=mode, info=info0)
                counts = ray_counts(info0["stats"], rc_img)
                noert = {}
                if not args.no_ert_check:
                    caster.render(tf, cameras[0], mode=mode, ert=False)    # compile
                    rc_full = caster.render(tf, cameras[0], mode=mode, ert=False, info=noert)
                    noert["counts"] = ray_counts(noert["stats"], rc_full)
                    noert["diff"] = image_error(rc_img, rc_full)
                pt_ms, rc_ms, rc_split = [], [], []
                for cam in cameras[1:]:
                    if not args.no_pt:
                        clock = time.perf_counter()
                        pt.render(tf, cam, mode=mode)
                        pt_ms.append(1e3 * (time.perf_counter() - clock))
                    info = {}
                    clock = time.perf_counter()
                    caster.render(tf, cam, mode=mode, info=info)
                    rc_ms.append(1e3 * (time.perf_counter() - clock))
                    rc_split.append(info)
                against = "cpu" if ref is not None else "pt"
                base = ref if ref is not None else pt_img
                spot = (spot_check(mesh, tf, cameras[0], mode, {"pt": pt_img, "rc": rc_img})
                        if args.spot and ref is None and pt_img is not None else None)
                row = {"sample": name, "mode": mode, "pt_ms": statistics.median(pt_ms) if pt_ms else None,
                       "rc_ms": statistics.median(rc_ms), "against": against,
                       "pt_err": image_error(pt_img, ref) if (ref is not None and pt_img is not None) else None,
                       "rc_err": image_error(rc_img, base) if base is not None else None,
                       "pt_rc": image_error(rc_img, pt_img) if pt_img is not None else None,
                       "split": {k: statistics.median(i[k] for i in rc_split) for k in
                                 ("cpu_ms", "peel_ms", "compute_ms", "readback_ms")},
                       "layers": info0["layers"], "capped": info0["layers_capped"], "counts": counts,
                       "noert": noert, "spot": spot}
                rows.append(row)
                e = row["rc_err"]
                print(f"  {mode:8s} PT {row['pt_ms'] or float('nan'):8.0f} ms  caster {row['rc_ms']:8.0f} ms "
                      f"(peel {row['split']['peel_ms']:.0f}, compute {row['split']['compute_ms']:.0f}) "
                      f"caster vs {against}: RMSE {e['rmse']:.1e} max {e['max_abs']:.1e}; layers {row['layers']}; "
                      f"cells/ray {counts['visited']:.1f} (max {counts['max_visited']})"
                      + (f", without ERT {noert['counts']['visited']:.1f} in {noert['compute_ms']:.0f} ms" if noert else ""),
                      flush=True)
                if spot:
                    print(f"    CPU spot check, max abs at the 12 most different / 12 random covered pixels: "
                          f"PT {spot['worst']['pt']:.1e} / {spot['random']['pt']:.1e}, "
                          f"caster {spot['worst']['rc']:.1e} / {spot['random']['rc']:.1e}", flush=True)
        pt.release()
        del caster
    print_table(rows)
    return 0


def print_table(rows):
    print()
    print("| sample | mode | PT ms | caster ms (peel / compute) | PT err vs CPU (RMSE / max) | caster err (RMSE / max) "
          "| caster vs PT (RMSE / max) | entry layers | cells visited / ray (max) | segments / ray | re-entries / ray "
          "| rays ended by ERT | cells / ray without ERT (compute ms) | compute ns / cell visit |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    f = (lambda e: f"{e['rmse']:.1e} / {e['max_abs']:.1e}" if e else "-")
    for r in rows:
        c, s, ne = r["counts"], r["split"], r["noert"]
        noert = (f"{ne['counts']['visited']:.1f} ({ne['compute_ms']:.0f} ms; image diff max "
                 f"{ne['diff']['max_abs']:.1e})") if ne else "-"
        pt_ms = f"{r['pt_ms']:.0f}" if r["pt_ms"] is not None else "-"
        print(f"| {r['sample']} | {r['mode']} | {pt_ms} | {r['rc_ms']:.0f} ({s['peel_ms']:.0f} / {s['compute_ms']:.0f}) "
              f"| {f(r['pt_err'])} | {f(r['rc_err'])} vs {r['against']} | {f(r['pt_rc'])} | {r['layers']}"
              f"{' (capped)' if r['capped'] else ''} | {c['visited']:.1f} ({c['max_visited']}) | {c['segments']:.1f} "
              f"| {c['reentries']:.2f} | {100 * c['terminated']:.0f}% | {noert} "
              f"| {1e6 * s['compute_ms'] / max(c['total_visited'], 1):.0f} |")


if __name__ == "__main__":
    sys.exit(main())
