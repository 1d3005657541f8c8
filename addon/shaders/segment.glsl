// A cell's segment of a pixel's ray -> premultiplied (rgb, alpha): what the
// projected-tetrahedra pass and the ray caster both integrate (one truth).
// Expects widget_on(int) defined before this file (the cell's widget mask),
// and what camera_ray.glsl, integrate.glsl and shading.glsl need.
#include "special.glsl"
#include "camera_ray.glsl"
#include "integrate.glsl"
#include "shading.glsl"

// One cell's segment [z_in, z_out] of the ray: s and g at both ends from the
// cell's linear interpolants (lin: s, g, grad x, y, z, anchored at P0 =
// anchor), its integral, and shading with the normal at its middle:
// premultiplied (rgb, alpha).
void segment_color(CameraRay r, vec3 anchor, vec4 lin_s, vec4 lin_g, vec4 lin_nx, vec4 lin_ny, vec4 lin_nz,
                   float z_in, float z_out, out vec3 rgb, out float alpha)
{
    vec3 q = r.Q - anchor;   // the ray from P0: P0 + q + z w
    vec3 q_in = q + z_in * r.w, q_out = q + z_out * r.w, q_mid = q + (0.5 * (z_in + z_out)) * r.w;
    float sf = field_at(lin_s, q_in), sb = field_at(lin_s, q_out);
    float gf = field_at(lin_g, q_in), gb = field_at(lin_g, q_out);
    float tau;
    integrate_segment((z_out - z_in) * r.per_z, sf, gf, sb, gb, tau, rgb);
    alpha = one_minus_exp(tau);
    // The per-vertex gradient is a covector: world = A^-T local.
    vec3 grad_mid = transpose(u_to_local) * vec3(field_at(lin_nx, q_mid), field_at(lin_ny, q_mid),
                                                 field_at(lin_nz, q_mid));
    shade_segment(grad_mid, r.dir_w, rgb, alpha);
}
