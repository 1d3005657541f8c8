// Ray caster, entry faces, fragment stage: keeps a boundary face where the
// pixel's exact ray (camera_ray.glsl) enters its cell by it: the face's
// plane is crossed inwards, at a point within u_entry_slack of the cell's
// other three planes (a ray through an edge or a corner of the boundary
// reaches both faces there, in float32), and, for a plane the ray runs in
// (parallel), on its inner side by the exact tie rule of the PT pass and the
// CPU reference (a ray in a boundary face's plane is inside only where the
// inward normal is lexicographically positive). Writes the crossing's z and the
// face (4 * cell + face). Layer k of a depth peel keeps the nearest entry
// beyond layer k-1's (the depth test picks the nearest; the comparison with
// the previous layer is exact, the same float from the same plane).
// Depth: the view depth (u_ray_depth + z) over [-u_ray_lmax, u_ray_lmax]:
// orthographic rays start on the eye's plane, and enter the mesh behind it
// when the eye is inside (the walk then integrates only from l = 0).
// Expects: flat in int v_face, the accessors cell_plane(i, k) and cell_geo(i), sampler2D prev_z,
// int u_peel, outputs entry_out_z, entry_out_face; u_origin and what
// camera_ray.glsl needs.
#include "camera_ray.glsl"

#ifndef ENTRY_TIE_DEPTH
#define ENTRY_TIE_DEPTH 4.0e-6   // depth units: 64 float32 ulps near 1, z within 8e-6 of the longest ray
#endif

void main()
{
    vec2 pixel = gl_FragCoord.xy + u_origin;
    CameraRay r = camera_ray(pixel);
    int cell = v_face >> 2, face = v_face & 3;
    vec4 pf = cell_plane(cell, face);
    float slope = dot(pf.xyz, r.w);
    if (!(slope > 0.0)) discard;    // the ray does not enter the cell by this face
    float z = -(pf.w + dot(pf.xyz, r.Q)) / slope;
    // Peeled already? Tested before the cell's other planes are read: in layer k most fragments lie in
    // front of layer k-1 (the entry layers 0.89-0.92x as long as testing it last).
    if (u_peel != 0 && z <= texelFetch(prev_z, ivec2(gl_FragCoord.xy), 0).x) discard;
    CellGeo g = cell_geo(cell);
    vec3 x = r.Q + z * r.w;
    float outside = 0.0;   // how far the crossing lies outside the cell's other planes (at most the slack)
    for (int k = 0; k < 4; ++k) {
        vec4 p = g.plane[k];   // (no `continue`: see rays_walk.glsl's plane loop)
        if (k != face) {
            if (dot(p.xyz, r.w) == 0.0) {
                if (parallel_outside(p.w + dot(p.xyz, r.Q), p.xyz)) discard;
            } else {
                float d = dot(p.xyz, x) + p.w;
                if (d < -u_entry_slack) discard;
                outside = max(outside, -d);
            }
        }
    }
    entry_out_z = z;
    entry_out_face = v_face;
    // Of entries at (nearly) the same depth, the one whose crossing lies inside its triangle, or least outside
    // it, is nearest: two coplanar boundary faces meeting at a seam (grids whose faces there do not match,
    // LOx's) cross the ray at the same z, and the one beside its triangle leads the walk out of the mesh at
    // the seam with no entry left beyond (the other one, tied, is never peeled). The bias, at most
    // ENTRY_TIE_DEPTH, reorders only entries that close.
    gl_FragDepth = clamp(0.5 + 0.5 * (u_ray_depth + z) / u_ray_lmax + ENTRY_TIE_DEPTH * outside / u_entry_slack,
                         0.0, 1.0);
}
