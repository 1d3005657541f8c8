"""The core and the frame planner are numpy-only: they import and work with bpy, GL and VTK blocked."""
import subprocess
import sys

from support import ROOT

CORE = ROOT / "addon" / "core"

SCRIPT = r"""
import importlib, sys
class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {"bpy", "gpu", "moderngl", "pyvista", "vtk", "vtkmodules", "scipy",
                                  "matplotlib", "mpmath"}:
            raise ImportError(f"blocked: {name}")
sys.meta_path.insert(0, Block())
for module in MODULES:
    importlib.import_module("bivar.core." + module)
import numpy as np
from bivar.core.camera import Camera
from bivar.core.mesh import build_mesh
from bivar.core.render import render_cpu
from bivar.core.transfer import parse_transfer_function
points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
mesh = build_mesh(points, np.array([[0, 1, 2, 3]]), points[:, 0], scalar_name="x")
tf = parse_transfer_function({"format": "bivar-tf/1", "widgets": [
    {"type": "gaussian", "center": [0.3, 1], "sigma": [0.1, 1], "color": [1, 1, 1], "opacity": 5}]})
image = render_cpu(mesh, tf, Camera([2, 2, 2], [0, 0, 0], [0, 0, 1], fov_y=30, width=8, height=8))
assert image[..., 3].max() > 0
from bivar.plan import FramePlanner, View
plan = FramePlanner(mesh).plan(tf, View.from_camera(Camera([2, 2, 2], [0, 0, 0], [0, 0, 1], fov_y=30, width=8,
                                                           height=8)))
assert plan.n_instances == 1 and plan.cell_texture is not None
print("ok")
"""


def test_core_needs_only_numpy():
    modules = sorted(p.stem for p in CORE.glob("*.py") if p.stem != "__init__")
    assert {"integrate", "raycast", "render", "transfer"} <= set(modules)
    result = subprocess.run([sys.executable, "-c", f"MODULES = {modules!r}\n" + SCRIPT],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"
