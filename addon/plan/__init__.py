"""Frame planning for the GPU passes: numpy only, no GL, no bpy.

- `cells`: the per-mesh preparation (cell records, value boxes, adjacency);
- `view`: the `View` a frame is drawn for (camera, region, host depth);
- `interface`: the pass's uniforms, samplers and varyings, declared once;
- `planner`: `FramePlanner.plan(tf, view, ...)` -> `FramePlan`, with one cache policy and `FrameStats`.
"""
from .cells import CellTable, prepare_cells  # noqa: F401
from .planner import FramePlan, FramePlanner, FrameStats, PlanError, program_defines  # noqa: F401
from .view import View  # noqa: F401
