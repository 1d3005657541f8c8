"""The sample files the reader tests read (`from io_samples import ...`)."""
from support import SAMPLES

BF_XYZ = SAMPLES / "bluntfin" / "bluntfinxyz.bin"
BF_Q = SAMPLES / "bluntfin" / "bluntfinq.bin"
BF_VTU = SAMPLES / "bluntfin" / "bluntfin_tets.vtu"
LOX_VTU = SAMPLES / "lox_post" / "post_tets.vtu"
LOX_VTK = SAMPLES / "lox_post" / "post.vtk"
NOTCH = SAMPLES / "notch_stress" / "notch_stress_fixed.vtk"
