// Entry faces, fragment stage: keeps a boundary face only if the pixel's
// exact ray crosses its cell (the cell's interval from its 4 planes, as
// pt_fragment.glsl's clip_plane, is not empty, within ENTRY_TOL relative:
// a cell crossed at a corner has a float32 interval of either sign) and
// enters it by this face (the face's crossing is the cell's l_in, within the
// same slack); writes (l_in of the cell, cell). Layer k of a depth peel
// keeps the nearest such entry beyond layer k-1 (depth = l / u_lmax; the
// comparison with the previous layer is exact: the same float from the same
// planes).
#ifndef ENTRY_TOL
#define ENTRY_TOL 1e-5
#endif
#include "special.glsl"
flat in int v_face;
out vec2 frag_entry;   // (l, cell)

struct CellGeo { vec4 plane[4]; ivec4 nb; };
layout(std430, binding = 0) readonly buffer GeoBuf { CellGeo geo[]; };
uniform sampler2D prev_layer;
uniform int u_peel;
uniform float u_lmax;

bool lex_positive(vec3 n)
{
    return n.x != 0.0 ? n.x > 0.0 : (n.y != 0.0 ? n.y > 0.0 : n.z > 0.0);
}

void main()
{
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
    int cell = v_face >> 2, face = v_face & 3;
    float l_in = 0.0, l_out = BV_INF;
    bool enters = false;
    float t_face = 0.0;
    for (int k = 0; k < 4; ++k) {
        vec4 pl = geo[cell].plane[k];
        vec4 p = vec4(pl.xyz, pl.w + dot(pl.xyz, u_eye));
        float h0 = p.w + dot(p.xyz, off);
        float slope = dot(p.xyz, dir);
        if (slope > 0.0) {
            l_in = max(l_in, -h0 / slope);
            if (k == face) { enters = true; t_face = -h0 / slope; }
        } else if (slope < 0.0) {
            l_out = min(l_out, -h0 / slope);
        } else if (h0 < 0.0 || (h0 == 0.0 && !lex_positive(p.xyz))) {
            l_out = -BV_INF;
        }
    }
    float tol = ENTRY_TOL * max(l_in, u_near);
    if (!enters || !(l_out > l_in - tol) || isinf(l_out) || t_face < l_in - tol) discard;
    if (u_peel != 0 && l_in <= texelFetch(prev_layer, ivec2(gl_FragCoord.xy), 0).x) discard;
    frag_entry = vec2(l_in, float(cell));
    gl_FragDepth = clamp(l_in / u_lmax, 0.0, 1.0);
}
