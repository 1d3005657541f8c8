#include "iface_moderngl.vert.glsl"
#include "pt_vertex.glsl"
