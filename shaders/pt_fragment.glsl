// Projected-tetrahedra pass, fragment stage: the pixel's ray exactly as spec
// section 3 defines it, its segment through this cell from the cell's planes
// (l_in = max(0, entering crossings), l_out = min(exiting crossings)), s and g
// at both ends from the cell's linear interpolant (perspective-correct by
// construction: nothing is interpolated in screen space), the segment's
// integral, shading with the normal at the segment's middle, and a
// premultiplied (colour, alpha) for back-to-front blending (ONE, ONE_MINUS_SRC_ALPHA).
//
// The ray is built in world space (the spec's ray: unit direction, so the ray
// parameter is world distance) and taken into the cell frame by u_to_local;
// the fields' gradients come back by its transpose for shading.
//
// Expects: u_viewport (full image width, height), u_origin (pixel offset of
// the region drawn), u_forward, u_right, u_up, u_proj (.z, .w: perspective
// tan(fov/2) aspect, tan(fov/2); ortho half width, half height), u_to_local,
// flat inputs v_p0..v_p3 (planes relative to the eye), v_s, v_g, v_nx, v_ny,
// v_nz (fields anchored at P0) and v_anchor (P0 - eye), output frag_color; and
// what integrate.glsl / shading.glsl need. SCENE_DEPTH_CLIP (Blender's
// viewport) also needs sampler2D scene_depth (u_depth_scale texels per
// pixel), vec4 u_clip_z, u_clip_w.
#include "special.glsl"

#ifdef WIDGET_MASK
bool widget_on(int i) { return ((v_mask >> i) & 1) != 0; }
#else
bool widget_on(int i) { return true; }
#endif

#include "integrate.glsl"
#include "shading.glsl"

// The exact tie rule of raycast.py: a ray lying in a face plane belongs to
// the cell on the positive side of the face's canonical (lexicographically
// positive) normal, i.e. to the cell whose inward normal is lexicographically
// positive.
bool lex_positive(vec3 n)
{
    return n.x != 0.0 ? n.x > 0.0 : (n.y != 0.0 ? n.y > 0.0 : n.z > 0.0);
}

void clip_plane(vec4 p, vec3 off, vec3 dir, inout float l_in, inout float l_out)
{
    float h0 = p.w + dot(p.xyz, off);
    float slope = dot(p.xyz, dir);
    if (slope > 0.0) {
        l_in = max(l_in, -h0 / slope);
    } else if (slope < 0.0) {
        l_out = min(l_out, -h0 / slope);
    } else if (h0 < 0.0 || (h0 == 0.0 && !lex_positive(p.xyz))) {
        l_out = -BV_INF;   // parallel and outside
    }
}

// A cell's linear field at x (relative to the eye): value at P0 + grad . (x - P0).
float field_at(vec4 f, vec3 x)
{
    return f.w + dot(f.xyz, x - v_anchor);
}

void main()
{
#ifdef DEBUG_COVERAGE
    frag_color = vec4(1.0, 0.0, 0.0, 0.0);   // additive: red = fragments per pixel
    return;
#endif
    vec2 pixel = gl_FragCoord.xy + u_origin;
    vec2 ndc = 2.0 * pixel / u_viewport - 1.0;
#ifdef ORTHO
    vec3 dir_w = u_forward;
    vec3 off_w = ndc.x * u_proj.z * u_right + ndc.y * u_proj.w * u_up;
#else
    vec3 dir_w = normalize(u_forward + ndc.x * u_proj.z * u_right + ndc.y * u_proj.w * u_up);
    vec3 off_w = vec3(0.0);
#endif
    vec3 dir = u_to_local * dir_w, off = u_to_local * off_w;
    float l_in = 0.0, l_out = BV_INF;
    clip_plane(v_p0, off, dir, l_in, l_out);
    clip_plane(v_p1, off, dir, l_in, l_out);
    clip_plane(v_p2, off, dir, l_in, l_out);
    clip_plane(v_p3, off, dir, l_in, l_out);
#ifdef SCENE_DEPTH_CLIP
    // An opaque surface of the host scene ends the ray where it is: the scene's
    // window depth at this pixel, turned back into the ray parameter. Clip z
    // and w are linear in l (u_clip_z, u_clip_w: rows of the host's projection
    // x view, for eye-relative points), so (z0 + z1 l) / (w0 + w1 l) = depth.
    float scene = 2.0 * texelFetch(scene_depth, ivec2(pixel * u_depth_scale), 0).r - 1.0;
    if (scene < 1.0) {
        float z0 = dot(u_clip_z.xyz, off_w) + u_clip_z.w, z1 = dot(u_clip_z.xyz, dir_w);
        float w0 = dot(u_clip_w.xyz, off_w) + u_clip_w.w, w1 = dot(u_clip_w.xyz, dir_w);
        float slope = z1 - scene * w1;
        if (slope != 0.0) l_out = min(l_out, (scene * w0 - z0) / slope);
    }
#endif
    if (!(l_out > l_in) || isinf(l_out)) discard;

    vec3 x_in = off + l_in * dir, x_out = off + l_out * dir, x_mid = off + (0.5 * (l_in + l_out)) * dir;
    float sf = field_at(v_s, x_in), sb = field_at(v_s, x_out);
    float gf = field_at(v_g, x_in), gb = field_at(v_g, x_out);
#ifdef DEBUG_SEGMENT
    // (l_in, l_out, s_f, s_b) of the last fragment: check with blending off
    frag_color = vec4(l_in, l_out, sf, sb);
    return;
#endif
    float tau;
    vec3 rgb;
    integrate_segment(l_out - l_in, sf, gf, sb, gb, tau, rgb);
#ifdef DEBUG_TAU
    frag_color = vec4(tau, l_out - l_in, 1.0, 0.0);   // alpha 0: the blend adds; order-free sums
    return;
#endif
    float alpha = one_minus_exp(tau);
    // The per-vertex gradient is a covector: world = A^-T local.
    vec3 grad_mid = transpose(u_to_local) * vec3(field_at(v_nx, x_mid), field_at(v_ny, x_mid), field_at(v_nz, x_mid));
    shade_segment(grad_mid, dir_w, rgb, alpha);
    frag_color = vec4(rgb, alpha);
}
