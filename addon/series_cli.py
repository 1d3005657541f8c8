"""The command line's time series: which step a command reads, which step each frame shows, what ``info`` lists.

A mesh argument is a series when it is a .pvd, an Exodus file (.e, .exo)
or a numbered sequence given as a pattern (``'flow_*.vtu'``, quoted so the
shell leaves it alone, or ``flow_%04d.vtu``); `bivar.io.series` opens it
and reads a step only when it is asked for.

- ``--step K`` (0-based) or ``--time T`` (the nearest step) picks the step
  of ``info``, ``histogram`` and ``render``; without them the first step is
  read and a note says so.
- ``render --frames N`` over a series of several steps, with neither
  option, spreads the N frames evenly over its time: frame k + 1 shows the
  step nearest ``t0 + k (t_end - t0) / (N - 1)``; ``--frames steps`` is one
  frame per step. ``--orbit`` turns the camera over the same frames.
- ``--ranges per-step`` maps each step's own ranges of s and g onto the
  ranges over all steps (`bivar.core.series`); the default, ``global``,
  renders every step's values as they are, so one transfer function means
  the same thing at every step.
"""
from __future__ import annotations

import sys
import time
from dataclasses import replace
from pathlib import Path

from .core.errors import BivarError
from .core.series import RANGE_MODES

#: ``--frames`` value for one frame per step of a series.
EVERY_STEP = "steps"


def add_series_arguments(parser) -> None:
    """--step, --time, --ranges and --blocks on a command that reads a mesh."""
    parser.add_argument("--step", metavar="K", help="time series (.pvd, Exodus, a 'flow_*.vtu' or flow_%%04d.vtu "
                                                    "pattern): read step K, counted from 0")
    parser.add_argument("--time", metavar="T", help="time series: read the step nearest to time T")
    parser.add_argument("--ranges", choices=RANGE_MODES, default="global",
                        help="time series: global renders every step's values as they are (one transfer function "
                             "means the same at every step); per-step maps each step's s and g ranges onto the "
                             "ranges over all steps")
    parser.add_argument("--blocks", metavar="NAMES",
                        help="multi-block (.vtm): the blocks to read, by name or shell pattern, comma-separated "
                             "(default: every block with 3D cells)")


def is_series_source(source) -> bool:
    from .io.series import EXODUS_SUFFIXES, is_pattern
    return bool(source) and (is_pattern(source) or Path(source).suffix.lower() in (".pvd",) + EXODUS_SUFFIXES)


def blocks_option(args):
    text = getattr(args, "blocks", None)
    if text is None:
        return None
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise BivarError(f"--blocks {text!r}: give one or more block names, comma-separated")
    return names


def input_series(args):
    """The `TimeSeries` of the command's mesh argument (opened once, kept on `args`), or None for one mesh."""
    if not hasattr(args, "_series"):
        args._series = None
        if is_series_source(getattr(args, "mesh", None)):
            from .io.readers import read_series
            args._series = read_series(args.mesh, scalar=args.scalar, gmag=args.gmag,
                                       drop_nonfinite=args.drop_nonfinite, blocks=blocks_option(args))
        elif getattr(args, "step", None) not in (None, "0") or getattr(args, "time", None) is not None:
            raise BivarError(f"{args.mesh}: one mesh, not a time series: --step and --time take a .pvd, an "
                             "Exodus file or a numbered sequence ('flow_*.vtu', flow_%04d.vtu)")
    return args._series


def chosen_step(args, series) -> int | None:
    """The step --step or --time names (checked), or None when neither is given."""
    step, time = getattr(args, "step", None), getattr(args, "time", None)
    if step is not None and time is not None:
        raise BivarError("--step and --time both pick the step: give one of them")
    if step is not None:
        try:
            k = int(step)
        except ValueError:
            k = -1
        if not 0 <= k < series.n_steps:
            raise BivarError(f"--step {step!r}: give a step from 0 to {series.n_steps - 1} (the series has "
                             f"{series.n_steps} steps)")
        return k
    if time is not None:
        try:
            t = float(time)
        except ValueError:
            t = float("nan")
        if t != t or t in (float("inf"), float("-inf")):
            raise BivarError(f"--time {time!r}: give a finite number")
        return series.step_at(t)
    return None


def read_input_mesh(args):
    """The mesh a command renders: its series' chosen step (default: the first), else `read_mesh` of the file."""
    series = input_series(args)
    if series is None:
        from .io.readers import read_mesh
        return read_mesh(args.mesh, scalar=args.scalar, gmag=args.gmag, drop_nonfinite=args.drop_nonfinite,
                         blocks=blocks_option(args))
    step = chosen_step(args, series)
    if step is None:
        step = 0
        if series.n_steps > 1:
            print(f"note: {args.mesh}: step 0 of {series.n_steps} (t = {series.times[0]:g}); --step K or --time T "
                  "picks another", file=sys.stderr)
    mesh = series.mesh(step, ranges=args.ranges)
    where = f"step {step} of {series.n_steps}, t = {series.times[step]:g} ({series.labels[step]})"
    return replace(mesh, notes=[where] + list(mesh.notes))   # the cached mesh keeps its own notes


def frame_count_text(args) -> str:
    """``--frames`` as a number: ``steps`` becomes the number of steps of the series."""
    if str(args.frames).strip().lower() != EVERY_STEP:
        return args.frames
    series = input_series(args)
    if series is None:
        raise BivarError(f"--frames {EVERY_STEP}: one frame per step of a time series, and {args.mesh} is one mesh")
    return str(series.n_steps)


def frame_steps(args, n_frames: int) -> list | None:
    """The step of each frame (None for one mesh): the chosen step throughout, else spread over the series' time."""
    series = input_series(args)
    if series is None:
        return None
    step = chosen_step(args, series)
    if step is not None or series.n_steps == 1:
        return [step or 0] * n_frames
    if str(args.frames).strip().lower() == EVERY_STEP:
        return list(range(series.n_steps))
    if n_frames == 1:
        return [0]
    t0, t1 = series.times[0], series.times[-1]
    return [series.step_at(t0 + k * (t1 - t0) / (n_frames - 1)) for k in range(n_frames)]


def step_mesh(args, step: int):
    """Step `step` of the command's series, with --ranges applied (the series' cache keeps the last few)."""
    return input_series(args).mesh(step, ranges=args.ranges)


def series_report(args) -> dict | None:
    """The steps (time, file) and the s and g ranges over all steps and per step; None for one mesh."""
    series = input_series(args)
    if series is None:
        return None
    ranges = series.ranges
    return {"steps": [{"step": k, "time": t, "file": label, "s_range": list(ranges.steps[k][0]),
                       "g_range": list(ranges.steps[k][1])}
                      for k, (t, label) in enumerate(zip(series.times, series.labels))],
            "s_range": list(ranges.s), "g_range": list(ranges.g)}


def series_lines(report: dict) -> list:
    """`series_report` as ``(key, value)`` lines for ``bivar info``."""
    steps = report["steps"]
    lines = [("steps", f"{len(steps)}, t = {steps[0]['time']:g} .. {steps[-1]['time']:g}"),
             ("s range, all steps", "[{:.6g}, {:.6g}]".format(*report["s_range"])),
             ("g range, all steps", "[{:.6g}, {:.6g}]".format(*report["g_range"]))]
    for row in steps:
        lines.append((f"  step {row['step']}", f"t = {row['time']:<10g} s [{row['s_range'][0]:.6g}, "
                                               f"{row['s_range'][1]:.6g}]  g [{row['g_range'][0]:.6g}, "
                                               f"{row['g_range'][1]:.6g}]  {row['file']}"))
    return lines


class FrameRenderers:
    """The renderer of each frame: one for one mesh (a turntable uploads once), a new one when a series' step changes.

    ``make(mesh, cells)`` builds a renderer with ``release()`` and
    ``setup_seconds`` (None for a backend that keeps nothing); `steps` is
    `frame_steps`' list (None for one mesh), `mesh` the first frame's mesh,
    already read. On the GL backend `cells` is the mesh's cell table, each
    step's made from the step before (`prepare_for_rendering`: a step with
    the same points and cells computes only its fields), else None.
    """

    def __init__(self, args, mesh, steps, make):
        self.args, self.steps, self.make = args, steps, make
        self.step = steps[0] if steps else None
        self.mesh = mesh
        self.setup_seconds = 0.0
        self.last = None   # (mesh, cells) of the step shown before, on the GL backend
        self.renderer = self._make(mesh)

    def _make(self, mesh):
        clock = time.perf_counter()
        cells = None
        if getattr(self.args, "backend", None) == "gl":
            from .io.series import prepare_for_rendering
            cells = prepare_for_rendering(mesh, self.last)
            self.last = (mesh, cells)
        renderer = self.make(mesh, cells)
        self.setup_seconds += time.perf_counter() - clock   # a renderer that sets up when made (else ~0)
        return renderer

    def _retire(self) -> None:
        if self.renderer is not None:
            self.setup_seconds += getattr(self.renderer, "setup_seconds", 0.0)
            self.renderer.release()
            self.renderer = None

    def frame(self, k: int):
        """The renderer of frame k (0-based), reading its step first if it is not the one shown."""
        if self.steps is not None and self.steps[k] != self.step:
            self._retire()
            self.step = self.steps[k]
            self.mesh = step_mesh(self.args, self.step)
            self.renderer = self._make(self.mesh)
        return self.renderer

    def record(self) -> dict:
        """What a frame's stats record adds for a series: its step and time."""
        if self.steps is None:
            return {}
        return {"step": self.step, "time": input_series(self.args).times[self.step]}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._retire()
        return False


# ---------------------------------------------------------------------------
# A sample series (the gallery's animation)

#: The sample series' files, a numbered sequence: one step per file, its number the step's time count.
SAMPLE_PATTERN = "wave_%04d.vtu"


def write_sample_series(folder, *, steps: int = 24, dims=(33, 33, 17)) -> Path:
    """Write a generated time series into `folder`: rings spreading from a point on the floor of a box.

    The box [0, 2] x [0, 2] x [0, 1], `dims` points a side split into
    tetrahedra (Freudenthal, 6 per cell), holds ``s = cos(2 pi (r / 0.5 - t))
    exp(-r / 1.2)`` with ``r`` the distance from (1, 1, 0) and ``t = k /
    steps`` at step k: one period over the steps, so an animation of them
    loops. Every step shares its points and cells. Returns the sequence's
    pattern (``folder/wave_%04d.vtu``), which `bivar.io.readers.read_series`
    and ``bivar render`` take.
    """
    import numpy as np

    from .core.tetrahedralize import freudenthal_structured
    from .io.grid import RawGrid
    from .io.write_vtu import write_vtu

    folder = Path(folder)
    if steps < 2:
        raise BivarError(f"a sample series of {steps} steps: give at least 2")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise BivarError(f"{folder}: cannot make the folder ({error.strerror or error})") from None
    axes = [np.linspace(0.0, size, n) for size, n in zip((2.0, 2.0, 1.0), dims)]
    z, y, x = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")   # x fastest, as structured points run
    points = np.stack([x.ravel(), y.ravel(), z.ravel()], axis=1)
    tets = freudenthal_structured(tuple(dims))
    r = np.linalg.norm(points - (1.0, 1.0, 0.0), axis=1)
    vtk_tetra = 10
    for k in range(steps):
        s = np.cos(2.0 * np.pi * (r / 0.5 - k / steps)) * np.exp(-r / 1.2)
        write_vtu(RawGrid(points, np.full(len(tets), vtk_tetra, np.int64), 4 * np.arange(len(tets) + 1),
                          tets.ravel().astype(np.int64), {"s": s}, {}, "s"), folder / (SAMPLE_PATTERN % k))
    return folder / SAMPLE_PATTERN
