// Projected-tetrahedra pass, vertex stage (no geometry shader): one instance
// per cell, a triangle strip of 6 vertices = its 4 faces, outward-wound, so
// front-face culling leaves the back faces: every pixel whose ray leaves the
// cell gets exactly one fragment, even with the camera inside the cell. (The
// strip runs the vertex stage 6 times per cell instead of 12 for separate
// triangles: -25% vertex and raster time on llvmpipe, Blunt Fin 285 -> 215 ms.)
// Cells are in the mesh's own frame (relative to its centre: the "cell
// frame"); the object's transform is the uniform u_to_world, so moving a
// volume rebuilds nothing. The fragment stage gets the cell's planes and
// fields as stored, in the cell frame (flat varyings): its rays start near
// the mesh, not at the eye, so nothing is made relative to the eye here.
//
// Expects: load_cell(out vec3 P[4], out vec4 planes[4], out vec4 lin[5]) for
// the current instance (positions; inward face planes n.x + w >= 0; linear
// fields s, g, grad_x, grad_y, grad_z as (gradient, value at P0)); uniforms
// u_eye (cell frame), u_to_world, u_forward, u_right, u_up (world camera
// basis), u_proj (x, y scale to clip space), u_near, u_viewport (the full
// image) and u_tile (clip-space scale and offset of the region drawn); flat
// outputs v_p0..v_p3, v_s, v_g, v_nx, v_ny, v_nz, v_anchor; with WIDGET_MASK
// also int load_mask() (bit i: widget i's support box meets the cell's (s, g)
// box) and the flat int output v_mask.

// The strip (0, 1, 3, 2, 0, 1) gives the triangles (0 1 3), (3 1 2), (3 2 0),
// (0 2 1) after GL's alternating winding: each face counter-clockwise seen
// from outside (cells are stored with positive orientation).
const int STRIP_CORNER[6] = int[6](0, 1, 3, 2, 0, 1);

#ifndef COVER_PX
#define COVER_PX 0.03125   // outline margin in pixels (> the rasterizer's 1/256 px snapping)
#endif

// clip_position: camera_ray.glsl
#include "camera_ray.glsl"

float cross2(vec2 a, vec2 b)
{
    return a.x * b.y - a.y * b.x;
}

// Screen-space displacement (pixels) of cell vertex `me`: vertices on the
// outline of the cell's projection move out by COVER_PX (mitred), the inner
// one (if any) stays. All faces of the cell use the same moved vertices, so
// its back faces still tile the (slightly larger) outline exactly once, and a
// pixel centre within rounding of a silhouette edge reaches both cells that
// could own it; the fragment stage's exact interval then keeps exactly one
// (the other finds l_out <= l_in and discards).
vec2 outline_offset(vec2 S[4], int me)
{
    vec2 v = S[me];
    vec2 n0 = vec2(0.0), n1 = vec2(0.0);
    int count = 0;
    for (int u = 0; u < 4; ++u) {
        if (u != me) {   // (no `continue`: see rays_walk.glsl's plane loop)
            int o1 = -1, o2 = -1;
            for (int w = 0; w < 4; ++w) {
                if (w != me && w != u) {
                    if (o1 < 0) o1 = w; else o2 = w;
                }
            }
            vec2 e = S[u] - v;
            float s1 = cross2(e, S[o1] - v), s2 = cross2(e, S[o2] - v);
            float len = length(e);
            // (me, u) is an outline edge when the other two are on one side of it
            // (one of them may lie on it: a face seen edge-on).
            bool left = s1 >= 0.0 && s2 >= 0.0, right = s1 <= 0.0 && s2 <= 0.0;
            if ((left || right) && (s1 != 0.0 || s2 != 0.0) && len > 0.0) {
                vec2 n = vec2(e.y, -e.x) / len;        // right of e: outward when the others are left
                if (!left) n = -n;
                if (count == 0) {
                    n0 = n; count = 1;
                } else if (dot(n, n0) < 0.999 && (count == 1 || dot(n, n1) < 0.999)) {
                    n1 = n; count = 2;
                }
            }
        }
    }
    if (count == 0) return vec2(0.0);                // the inner vertex of a triangular outline
    if (count == 1) return COVER_PX * n0;            // in the middle of an outline edge
    // Miter: each outline edge moves out by COVER_PX. Capped only at needle
    // tips (outline angle under 0.8 degrees; then at most sqrt(2e4) COVER_PX =
    // 4.4 px long): the old cap (8x) left pixels near a sliver's tip a margin
    // far under the rasterizer's 1/256 px snapping, and their segments were
    // lost (Blunt Fin 512^2: two sliver cells' tau, 8e-5 max abs).
    float c = 1.0 + dot(n0, n1);
    vec2 d = (n0 + n1) / max(c, 1e-4);
    return COVER_PX * d;
}

void main()
{
    vec3 P[4];
    vec4 planes[4];
    vec4 lin[5];
    load_cell(P, planes, lin);
    v_p0 = planes[0];
    v_p1 = planes[1];
    v_p2 = planes[2];
    v_p3 = planes[3];
    // Fields stay anchored at P0 (their .w is the value there); the fragment
    // stage evaluates them at x - P0.
    v_s = lin[0];
    v_g = lin[1];
    v_nx = lin[2];
    v_ny = lin[3];
    v_nz = lin[4];
    v_anchor = P[0];
#ifdef WIDGET_MASK
    v_mask = load_mask();
#endif
    int me = STRIP_CORNER[gl_VertexID];
    vec4 C[4];
    bool in_front = true;
    for (int k = 0; k < 4; ++k) {
        C[k] = clip_position(P[k]);
        in_front = in_front && C[k].w > 2.0 * u_near;
    }
    vec4 pos = C[me];
    if (in_front) {
        vec2 half_size = 0.5 * u_viewport;
        vec2 S[4];
        for (int k = 0; k < 4; ++k) S[k] = C[k].xy / C[k].w * half_size;
        pos.xy += outline_offset(S, me) / half_size * pos.w;
    }
    pos.xy = pos.xy * u_tile.xy + pos.w * u_tile.zw;   // the full image's clip space -> the region's
    gl_Position = pos;
}
