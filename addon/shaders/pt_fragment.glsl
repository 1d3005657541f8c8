// Projected-tetrahedra pass, fragment stage: the pixel's ray exactly as spec
// section 3 defines it, its segment through this cell from the cell's planes
// (l_in = max(0, entering crossings), l_out = min(exiting crossings)), s and g
// at both ends from the cell's linear interpolant (perspective-correct by
// construction: nothing is interpolated in screen space), the segment's
// integral, shading with the normal at the segment's middle, and a
// premultiplied (colour, alpha) for back-to-front blending (ONE, ONE_MINUS_SRC_ALPHA).
//
// The ray is written from near the mesh, in the cell frame: X(z) = Q + z w,
// Q = u_ray_c0 + x u_ray_a + y u_ray_b its point on the plane through the mesh
// centre normal to the view axis (the planner computes those in float64), w
// the spec's direction scaled to w . forward = 1 (world, taken into the cell
// frame by u_to_local), z the depth past that plane, so the world distance
// from the eye is l = (u_ray_depth + z) |w|. In float32 a ray from the eye
// errs at a cell by eps times the eye's distance (the direction's rounding
// times l, the eye's and the planes-at-the-eye's rounding), which a ray that
// grazes a boundary face magnifies by 1/slope in its length, and a thin cell
// whose shading normal nearly cancels at the middle by its gradient's
// steepness: 2e-4 max abs on the LOx and Blunt Fin samples at 512^2. From Q
// the error is eps times the cell's distance from that plane.
// The fields' gradients come back to the world by the transpose of u_to_local.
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

// A cell's linear field at P0 + x: value at P0 + grad . x.
float field_at(vec4 f, vec3 x)
{
    return f.w + dot(f.xyz, x);
}

void main()
{
#ifdef DEBUG_COVERAGE
    frag_color = vec4(1.0, 0.0, 0.0, 0.0);   // additive: red = fragments per pixel
    return;
#endif
    vec2 pixel = gl_FragCoord.xy + u_origin;
    vec2 ndc = 2.0 * pixel / u_viewport - 1.0;
    vec3 Q = u_ray_c0 + ndc.x * u_ray_a + ndc.y * u_ray_b;
#ifdef ORTHO
    vec3 w_w = u_forward;
    vec3 dir_w = w_w;
    float per_z = 1.0;
#else
    vec3 w_w = u_forward + ndc.x * u_proj.z * u_right + ndc.y * u_proj.w * u_up;
    float w2 = dot(w_w, w_w), inv_len = inversesqrt(w2);
    vec3 dir_w = w_w * inv_len;
    float per_z = w2 * inv_len;   // world distance per unit of z
#endif
    vec3 w = u_to_local * w_w;
    float z_in = -u_ray_depth, z_out = BV_INF;   // z_in: l = 0
    clip_plane(v_p0, Q, w, z_in, z_out);
    clip_plane(v_p1, Q, w, z_in, z_out);
    clip_plane(v_p2, Q, w, z_in, z_out);
    clip_plane(v_p3, Q, w, z_in, z_out);
#ifdef VIEW_RANGE
    // The view depth of X(z) is u_ray_depth + z (w . forward = 1, Q at depth u_ray_depth).
    z_in = max(z_in, u_view_range.x - u_ray_depth);
    z_out = min(z_out, u_view_range.y - u_ray_depth);
#endif
#ifdef SCENE_DEPTH_CLIP
    // An opaque surface of the host scene ends the ray where it is: the scene's
    // depth at this pixel (mapped: a window depth buffer's [0, 1] to NDC, or a
    // render's view depth / scale as it is; 1 or more: no surface), turned back
    // into the ray parameter. It is the ratio of two rows linear in world points
    // (u_clip_z, u_clip_w: for a window depth, the host's projection x view),
    // which are linear in k = u_ray_depth + z for eye-relative points:
    // (z0 + z1 k) / (w0 + w1 k) = depth.
    float scene = u_depth_map.x * texelFetch(scene_depth, ivec2(pixel * u_depth_scale), 0).r + u_depth_map.y;
    if (scene < 1.0) {
#ifdef ORTHO
        vec3 off_w = ndc.x * u_proj.z * u_right + ndc.y * u_proj.w * u_up;
#else
        vec3 off_w = vec3(0.0);
#endif
        float z0 = dot(u_clip_z.xyz, off_w) + u_clip_z.w, z1 = dot(u_clip_z.xyz, w_w);
        float w0 = dot(u_clip_w.xyz, off_w) + u_clip_w.w, w1 = dot(u_clip_w.xyz, w_w);
        float slope = z1 - scene * w1;
        if (slope != 0.0) z_out = min(z_out, (scene * w0 - z0) / slope - u_ray_depth);
    }
#endif
    if (!(z_out > z_in) || isinf(z_out)) discard;

    vec3 q = Q - v_anchor;   // the ray from P0: P0 + q + z w
    vec3 q_in = q + z_in * w, q_out = q + z_out * w, q_mid = q + (0.5 * (z_in + z_out)) * w;
    float sf = field_at(v_s, q_in), sb = field_at(v_s, q_out);
    float gf = field_at(v_g, q_in), gb = field_at(v_g, q_out);
    float D = (z_out - z_in) * per_z;
#ifdef DEBUG_SEGMENT
    // (l_in, l_out, s_f, s_b) of the last fragment: check with blending off
    frag_color = vec4((z_in + u_ray_depth) * per_z, (z_out + u_ray_depth) * per_z, sf, sb);
    return;
#endif
    float tau;
    vec3 rgb;
    integrate_segment(D, sf, gf, sb, gb, tau, rgb);
#ifdef DEBUG_TAU
    frag_color = vec4(tau, D, 1.0, 0.0);   // alpha 0: the blend adds; order-free sums
    return;
#endif
    float alpha = one_minus_exp(tau);
    // The per-vertex gradient is a covector: world = A^-T local.
    vec3 grad_mid = transpose(u_to_local) * vec3(field_at(v_nx, q_mid), field_at(v_ny, q_mid), field_at(v_nz, q_mid));
    shade_segment(grad_mid, dir_w, rgb, alpha);
    frag_color = vec4(rgb, alpha);
#ifdef DEPTH_OUTPUT
    // The view depth of the segment's middle, weighted by its alpha and blended like the
    // colour: the composite is sum T_k alpha_k depth_k, its alpha sum T_k alpha_k.
    frag_depth = vec4(alpha * (u_ray_depth + 0.5 * (z_in + z_out)), 0.0, 0.0, alpha);
#endif
}
