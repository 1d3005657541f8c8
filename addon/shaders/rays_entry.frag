// Ray caster, entry faces, fragment program (declarations: bivar/plan/interface.py).
#include "rays_entry_fragment.glsl"
