// The projected-tetrahedra pass, vertex program (declarations: bivar/plan/interface.py).
#include "cells_texture.glsl"
#include "pt_vertex.glsl"
