// moderngl interface of the vertex stage: per-cell data as per-instance
// attributes (12 vec4 per cell, gathered in draw order on the CPU).
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec4 u_proj;
uniform float u_near;
uniform vec2 u_viewport;

in vec4 c_pos0;   // P0.xyz, P1.x
in vec4 c_pos1;   // P1.yz, P2.xy
in vec4 c_pos2;   // P2.z, P3.xyz
in vec4 c_plane0;
in vec4 c_plane1;
in vec4 c_plane2;
in vec4 c_plane3;
in vec4 c_s;
in vec4 c_g;
in vec4 c_nx;
in vec4 c_ny;
in vec4 c_nz;

#ifdef WIDGET_MASK
in int c_mask;    // second per-instance buffer: widget mask of the cell (per transfer function)
flat out int v_mask;
int load_mask() { return c_mask; }
#endif

#include "iface_pt_outputs.vert.glsl"

void load_cell(out vec3 P[4], out vec4 planes[4], out vec4 lin[5])
{
    P[0] = c_pos0.xyz;
    P[1] = vec3(c_pos0.w, c_pos1.xy);
    P[2] = vec3(c_pos1.zw, c_pos2.x);
    P[3] = c_pos2.yzw;
    planes[0] = c_plane0; planes[1] = c_plane1; planes[2] = c_plane2; planes[3] = c_plane3;
    lin[0] = c_s; lin[1] = c_g; lin[2] = c_nx; lin[3] = c_ny; lin[4] = c_nz;
}
