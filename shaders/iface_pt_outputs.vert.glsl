// Flat outputs of the projected-tetrahedra vertex stage, the same for every
// way of fetching cells (per-instance attributes, or a texture by instance).
// Planes relative to the eye; fields anchored at the cell's vertex P0.
flat out vec4 v_p0;
flat out vec4 v_p1;
flat out vec4 v_p2;
flat out vec4 v_p3;
flat out vec4 v_s;
flat out vec4 v_g;
flat out vec4 v_nx;
flat out vec4 v_ny;
flat out vec4 v_nz;
flat out vec3 v_anchor;
