#include "iface_cells_texture.vert.glsl"
#include "pt_vertex.glsl"
