// Ray caster, entry faces, vertex program (declarations: bivar/plan/interface.py).
#include "rays_entry_vertex.glsl"
