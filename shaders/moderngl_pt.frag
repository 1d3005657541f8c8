#include "iface_moderngl.frag.glsl"
#include "pt_fragment.glsl"
