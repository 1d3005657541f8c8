// Vertex-stage interface that reads the per-cell data from a float texture
// instead of instance attributes: what Blender's gpu module can do (it has
// draw_instanced and float textures, but no per-instance vertex buffers).
// Cells are stored in draw order, CELL_TEXELS = 13 RGBA32F texels each
// (the 12 vec4 of iface_moderngl.vert.glsl, then (mask, 0, 0, 0)),
// CELLS_PER_ROW cells per texture row; the instance index is the cell index.
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform vec3 u_right;
uniform vec3 u_up;
uniform vec4 u_proj;
uniform float u_near;
uniform vec2 u_viewport;
uniform sampler2D cell_table;

#define CELL_TEXELS 13

#include "iface_pt_outputs.vert.glsl"
#ifdef WIDGET_MASK
flat out int v_mask;
#endif

vec4 cell_texel(int k)
{
    int row = gl_InstanceID / CELLS_PER_ROW;
    int col = (gl_InstanceID - row * CELLS_PER_ROW) * CELL_TEXELS + k;
    return texelFetch(cell_table, ivec2(col, row), 0);
}

void load_cell(out vec3 P[4], out vec4 planes[4], out vec4 lin[5])
{
    vec4 c0 = cell_texel(0), c1 = cell_texel(1), c2 = cell_texel(2);
    P[0] = c0.xyz;
    P[1] = vec3(c0.w, c1.xy);
    P[2] = vec3(c1.zw, c2.x);
    P[3] = c2.yzw;
    for (int f = 0; f < 4; ++f) planes[f] = cell_texel(3 + f);
    for (int k = 0; k < 5; ++k) lin[k] = cell_texel(7 + k);
}

int load_mask()
{
    return int(cell_texel(12).x);   // exact: masks are < 2^24
}
