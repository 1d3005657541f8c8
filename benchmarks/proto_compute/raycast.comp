// Prototype: compute-shader ray caster for bivar's exact image (one
// invocation per pixel, walking the cell adjacency front to back).
// Assembled by benchmarks/proto_compute_raycast.py with bivar.shaderlib
// (the shared integration GLSL is symlinked next to this file at run time).
//
// Expects (besides what integrate.glsl / shading.glsl need): the std430
// buffers below, images out_color / out_stats (rgba32f, the full image, GL
// rows: y up), u_layers (entry layers peeled this frame), u_eps (slack of
// the re-entry test), LOCAL_X / LOCAL_Y, MAX_STEPS; NO_ERT turns early ray
// termination off; NO_WIDGET_MASK makes widget_on() always true.
#include "special.glsl"

int v_mask = 0;   // the current cell's culling mask (what pt_vertex passes as a flat varying)
#if defined(WIDGET_MASK) && !defined(NO_WIDGET_MASK)
bool widget_on(int i) { return ((v_mask >> i) & 1) != 0; }
#else
bool widget_on(int i) { return true; }
#endif

#include "integrate.glsl"
#include "shading.glsl"

struct CellGeo { vec4 plane[4]; ivec4 nb; };      // inward (n, w) relative to the cell frame origin; -1: none
struct CellField { vec4 anchor; vec4 lin[5]; };   // P0 (cell frame), mask (float); s, g, nx, ny, nz
layout(std430, binding = 0) readonly buffer GeoBuf { CellGeo geo[]; };
layout(std430, binding = 1) readonly buffer FieldBuf { CellField fld[]; };
layout(std430, binding = 2) readonly buffer EntryBuf { vec2 entry[]; };   // layer-major: (l, cell) per pixel
layout(rgba32f, binding = 0) writeonly uniform image2D out_color;
layout(rgba32f, binding = 1) writeonly uniform image2D out_stats;
uniform int u_layers;
#ifdef DEBUG_WALK
layout(std430, binding = 3) buffer DebugBuf { vec4 dbg[]; };   // per step of pixel u_dbg_px: (cell, l_in, l_out, tau)
uniform ivec2 u_dbg_px;
#endif
uniform float u_eps;
uniform float u_tie;   // exits closer than this are a tie (alt exit)

#ifndef ERT_T
#define ERT_T 1e-7
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y) in;

bool lex_positive(vec3 n)
{
    return n.x != 0.0 ? n.x > 0.0 : (n.y != 0.0 ? n.y > 0.0 : n.z > 0.0);
}

void main()
{
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(out_color);
    if (px.x >= size.x || px.y >= size.y) return;
    // The pixel's ray exactly as pt_fragment.glsl builds it from gl_FragCoord (spec section 3).
    vec2 pixel = vec2(px) + 0.5 + u_origin;
    vec2 ndc = 2.0 * pixel / u_viewport - 1.0;
#ifdef ORTHO
    vec3 dir_w = u_forward;
    vec3 off_w = ndc.x * u_proj.z * u_right + ndc.y * u_proj.w * u_up;
#else
    vec3 dir_w = normalize(u_forward + ndc.x * u_proj.z * u_right + ndc.y * u_proj.w * u_up);
    vec3 off_w = vec3(0.0);
#endif
    vec3 dir = u_to_local * dir_w, off = u_to_local * off_w;
    mat3 to_world_cov = transpose(u_to_local);

    int npix = size.x * size.y;
    int idx = px.y * size.x + px.x;
    vec3 C = vec3(0.0);
    float T = 1.0;
    int visited = 0, segments = 0, layer = 0, reentries = 0;
    int cell = u_layers > 0 ? int(entry[idx].y) : -1;
    float l_cur = 0.0;
    int alt = -1;      // the previous cell's second-nearest exit (a near tie at an edge), if any
    for (int step = 0; step < MAX_STEPS && cell >= 0; ++step) {
        CellGeo c = geo[cell];
        ++visited;
        // The cell's segment: clip_plane of pt_fragment.glsl on the 4 planes,
        // keeping which exiting plane is nearest (the face the ray leaves by).
        float l_in = 0.0, l_out = BV_INF, t_exit = BV_INF, t_exit2 = BV_INF;
        int k_exit = -1, k_exit2 = -1;
        for (int k = 0; k < 4; ++k) {
            vec4 p = vec4(c.plane[k].xyz, c.plane[k].w + dot(c.plane[k].xyz, u_eye));   // at_eye
            float h0 = p.w + dot(p.xyz, off);
            float slope = dot(p.xyz, dir);
            if (slope > 0.0) {
                l_in = max(l_in, -h0 / slope);
            } else if (slope < 0.0) {
                float t = -h0 / slope;
                if (t < t_exit) {
                    t_exit2 = t_exit; k_exit2 = k_exit; t_exit = t; k_exit = k;
                } else if (t < t_exit2) {
                    t_exit2 = t; k_exit2 = k;
                }
            } else if (h0 < 0.0 || (h0 == 0.0 && !lex_positive(p.xyz))) {
                l_out = -BV_INF;
            }
        }
        l_out = min(l_out, t_exit);
#ifdef DEBUG_WALK
        if (px == u_dbg_px) dbg[step] = vec4(float(cell), l_in, l_out, -1.0);
#endif
#ifndef NO_ALT_EXIT
        // The ray misses this cell (by rounding: the previous cell's two
        // nearest exits were a near tie at an edge, and the wrong one won):
        // take the other one instead, or the walk may skip a cell.
        if (!(l_out > l_in) && alt >= 0) {
            cell = alt;
            alt = -1;
            continue;
        }
#endif
        if (l_out > l_in && !isinf(l_out)) {
            CellField f = fld[cell];
            v_mask = int(f.anchor.w);
            if (v_mask != 0) {
                vec3 anchor = f.anchor.xyz - u_eye;
                vec3 x_in = off + l_in * dir, x_out = off + l_out * dir, x_mid = off + (0.5 * (l_in + l_out)) * dir;
                float sf = f.lin[0].w + dot(f.lin[0].xyz, x_in - anchor), sb = f.lin[0].w + dot(f.lin[0].xyz, x_out - anchor);
                float gf = f.lin[1].w + dot(f.lin[1].xyz, x_in - anchor), gb = f.lin[1].w + dot(f.lin[1].xyz, x_out - anchor);
                float tau;
                vec3 rgb;
                integrate_segment(l_out - l_in, sf, gf, sb, gb, tau, rgb);
                float alpha = one_minus_exp(tau);
#ifdef DEBUG_WALK
                if (px == u_dbg_px) dbg[step].w = tau;
#endif
                vec3 xm = x_mid - anchor;
                vec3 grad_mid = to_world_cov * vec3(f.lin[2].w + dot(f.lin[2].xyz, xm), f.lin[3].w + dot(f.lin[3].xyz, xm),
                                                    f.lin[4].w + dot(f.lin[4].xyz, xm));
                shade_segment(grad_mid, dir_w, rgb, alpha);
                C += T * rgb;
                T *= 1.0 - alpha;
                ++segments;
#ifndef NO_ERT
                if (T < ERT_T) break;
#endif
            }
        }
        if (k_exit >= 0) l_cur = max(l_cur, t_exit);
        int next = k_exit >= 0 ? c.nb[k_exit] : -1;
        alt = k_exit2 >= 0 && t_exit2 - t_exit <= u_tie ? c.nb[k_exit2] : -1;
        if (next < 0) {
            // Left the mesh (or reached a seam / a hole): go on at the first
            // peeled entry face beyond the exit point.
            for (int j = layer + 1; j < u_layers; ++j) {
                vec2 e = entry[j * npix + idx];
                if (e.y < 0.0) break;
                if (e.x > l_cur - u_eps) { next = int(e.y); layer = j; ++reentries; break; }
            }
        }
        cell = next;
    }
    imageStore(out_color, px, vec4(C, 1.0 - T));
    imageStore(out_stats, px, vec4(float(visited), float(segments), float(reentries), T < ERT_T ? 1.0 : 0.0));
}
