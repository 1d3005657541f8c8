// Projected-tetrahedra pass, fragment stage: the pixel's ray exactly as spec
// section 3 defines it, its segment through this cell from the cell's planes
// (l_in = max(0, entering crossings), l_out = min(exiting crossings)), s and g
// at both ends from the cell's linear interpolant (perspective-correct by
// construction: nothing is interpolated in screen space), the segment's
// integral, shading with the normal at the segment's middle, and a
// premultiplied (colour, alpha) for back-to-front blending (ONE, ONE_MINUS_SRC_ALPHA).
//
// The ray, its limits and the segment's colour: camera_ray.glsl and segment.glsl
// (shared with the ray caster).
//
// Expects: u_viewport (full image width, height), u_origin (pixel offset of
// the region drawn), u_forward, u_right, u_up, u_proj (.z, .w: perspective
// tan(fov/2) aspect, tan(fov/2); ortho half width, half height), u_ray_c0,
// u_ray_a, u_ray_b, u_ray_depth, u_to_local, flat inputs v_p0..v_p3 (inward
// planes, cell frame), v_s, v_g, v_nx, v_ny, v_nz (fields anchored at P0) and
// v_anchor (P0, cell frame), output frag_color (and frag_depth with DEPTH_OUTPUT,
// the renders' Depth pass); and what integrate.glsl /
// shading.glsl need. SCENE_DEPTH_CLIP (Blender's viewport and renders) also needs
// sampler2D scene_depth (u_depth_scale texels per pixel), vec4 u_clip_z, u_clip_w, vec2 u_depth_map;
// VIEW_RANGE (a render camera's clip start and end) vec2 u_view_range.
// THRESHOLD_DEPTH (the renders' volume-depth search) needs sampler2D clip_depths (4 RGBA texels per
// pixel: 16 trial view depths) and outputs frag_t1..frag_t3 beside frag_color.
#include "special.glsl"

#ifdef WIDGET_MASK
bool widget_on(int i) { return ((v_mask >> i) & 1) != 0; }
#else
bool widget_on(int i) { return true; }
#endif

#include "segment.glsl"

void clip_plane(vec4 p, vec3 off, vec3 dir, inout float l_in, inout float l_out)
{
    float h0 = p.w + dot(p.xyz, off);
    float slope = dot(p.xyz, dir);
    if (slope > 0.0) {
        l_in = max(l_in, -h0 / slope);
    } else if (slope < 0.0) {
        l_out = min(l_out, -h0 / slope);
    } else if (parallel_outside(h0, p.xyz)) {
        l_out = -BV_INF;   // parallel and outside
    }
}

void main()
{
#ifdef DEBUG_COVERAGE
    frag_color = vec4(1.0, 0.0, 0.0, 0.0);   // additive: red = fragments per pixel
    return;
#endif
    vec2 pixel = gl_FragCoord.xy + u_origin;
    CameraRay r = camera_ray(pixel);
    float z_in, z_out;   // z_in: l = 0, or the view range's start
    ray_limits(r, pixel, z_in, z_out);
    clip_plane(v_p0, r.Q, r.w, z_in, z_out);
    clip_plane(v_p1, r.Q, r.w, z_in, z_out);
    clip_plane(v_p2, r.Q, r.w, z_in, z_out);
    clip_plane(v_p3, r.Q, r.w, z_in, z_out);
    if (!(z_out > z_in) || isinf(z_out)) discard;

#if defined(DEBUG_SEGMENT) || defined(DEBUG_TAU)
    vec3 q = r.Q - v_anchor;
    float sf = field_at(v_s, q + z_in * r.w), sb = field_at(v_s, q + z_out * r.w);
    float D = (z_out - z_in) * r.per_z;
#endif
#ifdef DEBUG_SEGMENT
    // (l_in, l_out, s_f, s_b) of the last fragment: check with blending off
    frag_color = vec4((z_in + u_ray_depth) * r.per_z, (z_out + u_ray_depth) * r.per_z, sf, sb);
    return;
#endif
#ifdef DEBUG_TAU
    float tau_dbg;
    vec3 rgb_dbg;
    integrate_segment(D, sf, field_at(v_g, q + z_in * r.w), sb, field_at(v_g, q + z_out * r.w), tau_dbg, rgb_dbg);
    frag_color = vec4(tau_dbg, D, 1.0, 0.0);   // alpha 0: the blend adds; order-free sums
    return;
#endif
    vec3 rgb;
    float alpha;
    segment_color(r, v_anchor, v_s, v_g, v_nx, v_ny, v_nz, z_in, z_out, rgb, alpha);
#ifdef THRESHOLD_DEPTH
    // The renders' volume-depth search: this segment's transmittance up to each of the pixel's
    // 16 trial view depths (4 per texel of clip_depths), multiplied into the targets
    // (blend MULTIPLY, cleared to 1): the product over the segments is the transmittance from the
    // eye to that depth, whatever the drawing order. A segment cut short keeps the silhouette
    // factor of the whole segment (as its alpha has it), so the product is the composited alpha
    // at every segment end and continuous in between.
    float silhouette = 1.0;
    vec3 unused = vec3(0.0);
    {
        vec3 q_mid = r.Q - v_anchor + (0.5 * (z_in + z_out)) * r.w;
        vec3 grad_mid = transpose(u_to_local) * vec3(field_at(v_nx, q_mid), field_at(v_ny, q_mid),
                                                     field_at(v_nz, q_mid));
        shade_segment(grad_mid, r.dir_w, unused, silhouette);
    }
    vec3 q0 = r.Q - v_anchor;
    float sf_t = field_at(v_s, q0 + z_in * r.w), gf_t = field_at(v_g, q0 + z_in * r.w);
    vec4 through[4];
    ivec2 at = ivec2(gl_FragCoord.xy);
    for (int t = 0; t < 4; ++t) {
        vec4 trial = texelFetch(clip_depths, ivec2(4 * at.x + t, at.y), 0) - u_ray_depth;
        for (int c = 0; c < 4; ++c) {
            float zc = trial[c];
            float keep = 1.0;
            if (zc >= z_out) {
                keep = 1.0 - alpha;
            } else if (zc > z_in) {
                float tau_c;
                vec3 rgb_c;
                integrate_segment((zc - z_in) * r.per_z, sf_t, gf_t, field_at(v_s, q0 + zc * r.w),
                                  field_at(v_g, q0 + zc * r.w), tau_c, rgb_c);
                keep = 1.0 - silhouette * one_minus_exp(tau_c);
            }
            through[t][c] = keep;
        }
    }
    frag_color = through[0];
    frag_t1 = through[1];
    frag_t2 = through[2];
    frag_t3 = through[3];
    return;
#endif
    frag_color = vec4(rgb, alpha);
#ifdef DEPTH_OUTPUT
    // The view depth of the segment's middle, weighted by its alpha and blended like the
    // colour: the composite is sum T_k alpha_k depth_k, its alpha sum T_k alpha_k.
    frag_depth = vec4(alpha * (u_ray_depth + 0.5 * (z_in + z_out)), 0.0, 0.0, alpha);
#endif
}
