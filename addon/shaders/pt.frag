// The projected-tetrahedra pass, fragment program (declarations: bivar/plan/interface.py).
#include "pt_fragment.glsl"
