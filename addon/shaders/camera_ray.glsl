// The camera's geometry, shared by the projected-tetrahedra pass and the ray
// caster (one truth): a cell-frame point to clip space, the pixel's ray
// exactly as spec section 3 defines it, the limits the host puts on it (clip
// start and end, the scene's depth), and the exact tie rule for a ray lying
// in a face plane.
//
// The ray is written from near the mesh, in the cell frame: X(z) = Q + z w,
// Q = u_ray_c0 + (2 px - width) u_ray_a + (2 py - height) u_ray_b its point on
// the plane through the mesh centre normal to the view axis (the planner
// computes those in float64; u_ray_a, u_ray_b per half pixel, so that the
// integer half-pixel counts multiply them exactly: a view whose pixel rays
// lie exactly in a mesh's face planes, e.g. an axis-aligned orthographic view
// of a grid, gives them exactly in float32 too, and the tie rule below sees
// the ties the CPU reference sees), w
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
// Expects: u_viewport (full image width, height), u_forward, u_right, u_up,
// u_proj (.xy: scale to clip space; .zw: perspective tan(fov/2) aspect,
// tan(fov/2); ortho half width, half height), u_shift (a lens shift: what
// it adds to a pixel's NDC to give its ray's NDC in the centred view), u_eye, u_to_world, u_near,
// u_ray_c0, u_ray_a, u_ray_b, u_ray_depth, u_to_local; with VIEW_RANGE
// u_view_range; with SCENE_DEPTH_CLIP sampler2D scene_depth (u_depth_scale
// texels per pixel), u_clip_z, u_clip_w, u_depth_map.
#include "special.glsl"

vec4 clip_position(vec3 p)
{
    vec3 v = u_to_world * (p - u_eye);
    float depth = dot(v, u_forward);
#ifdef ORTHO
    return vec4(dot(v, u_right) * u_proj.x - u_shift.x, dot(v, u_up) * u_proj.y - u_shift.y, 0.0, 1.0);
#else
    // z = depth - 2 near: clipped exactly where depth < near, never at the far side.
    return vec4(dot(v, u_right) * u_proj.x - u_shift.x * depth, dot(v, u_up) * u_proj.y - u_shift.y * depth,
                depth - 2.0 * u_near, depth);
#endif
}

// The exact tie rule of raycast.py: a ray lying in a face plane belongs to
// the cell on the positive side of the face's canonical (lexicographically
// positive) normal, i.e. to the cell whose inward normal is lexicographically
// positive.
bool lex_positive(vec3 n)
{
    return n.x != 0.0 ? n.x > 0.0 : (n.y != 0.0 ? n.y > 0.0 : n.z > 0.0);
}

// A ray parallel to a cell's face plane (inward normal n, offset h0 = the
// plane at the ray's point Q) is outside the cell along its whole length:
// beyond the plane, or in it where the tie rule gives the ray to the neighbour.
bool parallel_outside(float h0, vec3 n)
{
    return h0 < 0.0 || (h0 == 0.0 && !lex_positive(n));
}

// A cell's linear field at P0 + x: value at P0 + grad . x.
float field_at(vec4 f, vec3 x)
{
    return f.w + dot(f.xyz, x);
}

struct CameraRay {
    vec2 ndc;     // of the centred view (the pixel's NDC + u_shift)
    vec3 Q;       // cell frame, on the plane through the mesh centre normal to the view axis
    vec3 w;       // cell frame, w . forward = 1 in the world
    vec3 w_w;     // w in the world
    vec3 dir_w;   // the spec's unit direction (world)
    float per_z;  // world distance per unit of z
};

// `pixel`: full-image pixel coordinates (a pixel centre is at + 0.5), rows from the bottom.
CameraRay camera_ray(vec2 pixel)
{
    CameraRay r;
    r.ndc = 2.0 * pixel / u_viewport - 1.0 + u_shift;
    vec2 half_steps = 2.0 * pixel - u_viewport;   // exact: integers
    r.Q = u_ray_c0 + half_steps.x * u_ray_a + half_steps.y * u_ray_b;
#ifdef ORTHO
    r.w_w = u_forward;
    r.dir_w = r.w_w;
    r.per_z = 1.0;
#else
    r.w_w = u_forward + r.ndc.x * u_proj.z * u_right + r.ndc.y * u_proj.w * u_up;
    float w2 = dot(r.w_w, r.w_w), inv_len = inversesqrt(w2);
    r.dir_w = r.w_w * inv_len;
    r.per_z = w2 * inv_len;
#endif
    r.w = u_to_local * r.w_w;
    return r;
}

// The part of the ray that counts, [z_in, z_out]: from l = 0 (spec section 3),
// within the view range, up to the host scene's surface.
void ray_limits(CameraRay r, vec2 pixel, out float z_in, out float z_out)
{
    z_in = -u_ray_depth;   // l = 0
    z_out = BV_INF;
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
        vec3 off_w = r.ndc.x * u_proj.z * u_right + r.ndc.y * u_proj.w * u_up;
#else
        vec3 off_w = vec3(0.0);
#endif
        float z0 = dot(u_clip_z.xyz, off_w) + u_clip_z.w, z1 = dot(u_clip_z.xyz, r.w_w);
        float w0 = dot(u_clip_w.xyz, off_w) + u_clip_w.w, w1 = dot(u_clip_w.xyz, r.w_w);
        float slope = z1 - scene * w1;
        if (slope != 0.0) z_out = min(z_out, (scene * w0 - z0) / slope - u_ray_depth);
    }
#endif
}
