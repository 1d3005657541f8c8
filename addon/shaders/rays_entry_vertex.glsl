// Ray caster, entry faces, vertex stage: the mesh's boundary faces (cell
// frame) to clip space (camera_ray.glsl's clip_position, as the PT pass),
// each triangle grown by COVER_PX pixels (mitred at its corners) so that a
// pixel centre within rasterizer rounding of an edge reaches both faces; the
// fragment stage keeps only the faces the exact ray enters its cell by.
// Expects: in_pos (this corner), in_q, in_r (the other two), in_face
// (4 * cell + face), flat out int v_face; u_viewport, u_tile and what
// clip_position needs.
#include "camera_ray.glsl"

#ifndef COVER_PX
#define COVER_PX 0.03125   // > the rasterizer's 1/256 px snapping, as pt_vertex.glsl's
#endif

void main()
{
    v_face = in_face;
    vec4 P = clip_position(in_pos), Q = clip_position(in_q), R = clip_position(in_r);
    vec4 pos = P;
    if (P.w > 2.0 * u_near && Q.w > 2.0 * u_near && R.w > 2.0 * u_near) {
        vec2 half_size = 0.5 * u_viewport;
        vec2 p = P.xy / P.w * half_size, q = Q.xy / Q.w * half_size, r = R.xy / R.w * half_size;
        vec2 e1 = q - p, e2 = r - p;
        float l1 = length(e1), l2 = length(e2);
        if (l1 > 0.0 && l2 > 0.0 && e1.x * e2.y - e1.y * e2.x != 0.0) {
            vec2 n1 = vec2(e1.y, -e1.x) / l1, n2 = vec2(e2.y, -e2.x) / l2;
            if (dot(n1, e2) > 0.0) n1 = -n1;     // away from the third corner
            if (dot(n2, e1) > 0.0) n2 = -n2;
            // The mitre: each edge moves out by COVER_PX. A sharp corner's is long (2 / angle
            // times COVER_PX), which the exact test in the fragment stage trims; clamped for
            // corners under 0.1 degrees only (a sliver 31 px long with a 2-degree tip lost
            // pixels near its tip when this was clamped at 1/32).
            vec2 d = (n1 + n2) / max(1.0 + dot(n1, n2), 1e-6);
            pos.xy += COVER_PX * d / half_size * pos.w;
        }
    }
    pos.xy = pos.xy * u_tile.xy + pos.w * u_tile.zw;   // the full image's clip space -> the region's
    gl_Position = pos;
}
