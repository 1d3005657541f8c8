// Ray caster, the walk, compute program (declarations: bivar/plan/interface.py).
#include "rays_walk.glsl"
