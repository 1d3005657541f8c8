"""GLSL sources: assembly as strings (no GL), the F/B table, compilation on headless EGL.

Three layers, as in tests/gl/test_gl_render.py's header: strings first (run
everywhere), then compilation (needs EGL, which .ci/run installs), then images (test_gl_render.py).
"""
from __future__ import annotations

import re

import numpy as np
import pytest

from bivar.core.ramp import ramp_weights
from bivar.shaderlib import ShaderError, assemble, format_define, shader_dir


# ---------------------------------------------------------------------------
# Assembly (pure strings)

def test_includes_resolved_once_with_line_directives():
    src = assemble("pt.frag", preamble="#version 330 core",
                   defines={"MODE_ANALYTIC": True, "N_WIDGETS": 2, "WIDGET_TYPES": [0, 1]})
    text = src.text
    assert text.startswith("#version 330 core\n#define MODE_ANALYTIC\n#define N_WIDGETS 2\n#define WIDGET_TYPES 0, 1\n")
    assert "#include" not in "\n".join(l for l in text.splitlines() if not l.lstrip().startswith("//"))
    # special.glsl is included from three files but appears once.
    assert text.count("float erfcx_pos(float x)") == 1
    for name in ("pt.frag", "pt_fragment.glsl", "integrate.glsl", "widgets.glsl",
                 "special.glsl", "ramp.glsl", "shading.glsl"):
        assert name in src.files
    # Every file switch is marked, with the file's number.
    marks = [(int(m.group(1)), int(m.group(2))) for m in re.finditer(r"^#line (\d+) (\d+)$", text, re.M)]
    assert {k for _, k in marks} == set(range(1, len(src.files)))
    assert all(line // 100000 == k for line, k in marks)


def test_line_directives_point_at_the_right_lines():
    src = assemble("pt.frag", defines={"MODE_1D": True, "N_KNOTS": 2, "NEEDS_FB_TABLE": True})
    lines = src.text.splitlines()
    current = None
    for k, line in enumerate(lines):
        m = re.match(r"^#line (\d+) (\d+)$", line)
        if m:
            current = (int(m.group(1)) % 100000, src.files[int(m.group(2))], k)
            continue
        if current and "void clip_plane(" in line:
            first, name, at = current
            file_line = first + (k - at - 1)
            original = (shader_dir() / name).read_text().splitlines()[file_line - 1]
            assert original == line
            return
    pytest.fail("clip_plane not found")


def test_missing_include_is_an_error(tmp_path):
    (tmp_path / "a.glsl").write_text('#include "b.glsl"\nvoid main() {}\n')
    (tmp_path / "b.glsl").write_text('#include "nowhere.glsl"\n')
    with pytest.raises(ShaderError, match=r"nowhere\.glsl.*not found.*from b\.glsl:1"):
        assemble("a.glsl", folder=tmp_path)


def test_include_cycle_is_an_error(tmp_path):
    (tmp_path / "a.glsl").write_text('#include "b.glsl"\n')
    (tmp_path / "b.glsl").write_text('#include "a.glsl"\n')
    # a -> b -> a: "a" is already included (once semantics), so no cycle error,
    # and each file appears exactly once.
    src = assemble("a.glsl", folder=tmp_path)
    assert src.files == ["<preamble>", "a.glsl", "b.glsl"]


def test_missing_top_level_file_is_an_error(tmp_path):
    with pytest.raises(ShaderError, match="not found"):
        assemble("nope.frag", folder=tmp_path)


def test_define_formatting():
    assert format_define("A", True) == "#define A"
    assert format_define("A", False) == ""
    assert format_define("K", 2.0) == "#define K 2.0"
    assert format_define("T", [1, 2]) == "#define T 1, 2"
    with pytest.raises(ShaderError):
        format_define("bad name", 1)


def test_explain_maps_file_numbers():
    src = assemble("pt.frag", defines={"MODE_1D": True, "N_KNOTS": 2})
    k = src.files.index("integrate.glsl")
    assert src.explain(f"{k}:12(3): error: oops") == "integrate.glsl:12:3: error: oops"
    assert src.explain(f"0:{k * 100000 + 12}(3): error: oops") == "integrate.glsl:12:3: error: oops"
    assert src.explain(f"{k}(12) : error") == "integrate.glsl:12 : error"


def test_shader_files_declare_no_interface():
    """No shader file declares uniforms, samplers or varyings: bivar.plan.interface declares them once."""
    for path in [*shader_dir().glob("*.glsl"), *shader_dir().glob("pt.*"), *shader_dir().glob("rays_*.*")]:
        code = "\n".join(l.split("//")[0] for l in path.read_text().splitlines())
        assert not re.search(r"^\s*(uniform|in|out|flat)\s", code, re.M), path.name
        assert "#version" not in code, path.name


# ---------------------------------------------------------------------------
# The F/B table (numpy emulation of the shader's lookup)

def test_fb_table_accuracy():
    from bivar.core.tables import RAMP, load_table, ramp_lookup

    table = load_table(RAMP)
    assert table.dtype == np.float32 and np.all(np.isfinite(table)) and np.abs(table).max() < 2.0
    rng = np.random.default_rng(1)
    a = 10 ** rng.uniform(-6, 3, 100_000)
    b = 10 ** rng.uniform(-6, 3, 100_000)
    a[:500] = 0.0
    b[500:1000] = 0.0
    F, B = ramp_weights(a, b)
    f, g = ramp_lookup(table, a, b)
    small = (a <= 100) & (b <= 100)
    # Measured: 5.2e-6 relative for a, b <= 100; 2.4e-5 up to 1000.
    assert np.max(np.abs(f / F - 1)[small]) < 1e-5
    assert np.max(np.abs(g / B - 1)[small]) < 1e-5
    assert np.max(np.abs(f / F - 1)) < 5e-5
    assert np.max(np.abs(g / B - 1)) < 5e-5


# ---------------------------------------------------------------------------
# Compilation on headless EGL

@pytest.fixture(scope="module")
def ctx():
    from bivar.gl.context import shared_context

    # No skip: .ci/run installs Mesa's EGL, so a missing context is a failure.
    return shared_context()


def _tf(widgets, **extra):
    from bivar.core.transfer import parse_transfer_function

    return parse_transfer_function({"format": "bivar-tf/1", "widgets": widgets,
                                    "transfer1d": {"s": [0, 1], "rgba": [[0, 0, 0, 0], [1, 1, 1, 1]]}, **extra})


WIDGETS = [
    {"type": "box", "s": [0, 1], "g": [0, 1], "color": [1, 1, 1], "opacity": 1},
    {"type": "gaussian", "center": [0.5, 0.5], "sigma": [0.1, 0.1], "color": [1, 0, 0], "opacity": 1},
    {"type": "triangle_bands", "s": [0, 1], "g": [0, 1], "period": 0.2, "color": [0, 1, 0], "opacity": 1},
    {"type": "sine_bands", "s": [0, 1], "g": [0, 1], "period": 0.2, "color": [0, 0, 1], "opacity": 1},
]


@pytest.mark.parametrize("mode", ["analytic", "approx", "1d"])
@pytest.mark.parametrize("emission", ["weighted", "paper"])
@pytest.mark.parametrize("ortho", [False, True])
def test_every_variant_compiles(ctx, mode, emission, ortho):
    from bivar.core.camera import Camera
    from bivar.gl.renderer import _compile, build_sources
    from bivar.plan import View, program_defines

    camera = Camera([0, 0, 5], [0, 0, 0], [0, 1, 0], width=8, height=8,
                    **({"ortho_height": 2.0} if ortho else {"fov_y": 30.0}))
    tf = _tf(WIDGETS, emission=emission, shading={"ambient": 0.5, "diffuse": 0.5}, silhouette={"power": 1.0})
    defines = program_defines(tf, mode, View.from_camera(camera))
    vert, frag = build_sources(defines)
    with ctx:
        assert ctx.error == "GL_NO_ERROR"
        prog = _compile(ctx, vert, frag)
        assert ctx.error == "GL_NO_ERROR"
        prog.release()


def test_compile_error_names_the_file(ctx):
    from bivar.gl.renderer import _compile, build_sources

    vert, frag = build_sources({"MODE_1D": True, "N_KNOTS": 2, "NEEDS_FB_TABLE": True, "FB_N": 16, "FB_K": 2.0,
                                "CELLS_PER_ROW": 1024, "CELL_TEXELS": 13})
    frag.text = frag.text.replace("inout float l_in, inout float l_out)\n{", "inout float l_in, inout float l_out)\n{ undefined_name;")
    with ctx, pytest.raises(ShaderError, match=r"pt_fragment\.glsl:\d+"):
        _compile(ctx, vert, frag)


def test_context_restores_no_current_context(ctx):
    """Nothing of ours stays current after a render (Blender's draws depend on it)."""
    from bivar.gl.context import _libegl

    lib = _libegl()
    with ctx:
        pass
    assert not lib.eglGetCurrentContext()


def test_piece_branches_follow_the_widget_overlaps():
    from bivar.core.transfer import parse_transfer_function
    from bivar.plan.planner import piece_branches

    def tf(widgets, emission="weighted"):
        return parse_transfer_function({"format": "bivar-tf/1", "emission": emission, "widgets": widgets})

    box = {"type": "box", "s": [0, 1], "g": [0, 1], "color": [1, 1, 1], "opacity": 1}
    far_box = dict(box, s=[2, 3])
    bands = {"type": "triangle_bands", "s": [0.5, 2], "g": [0, 1], "period": 0.1, "color": [1, 1, 1], "opacity": 1}
    gauss = {"type": "gaussian", "center": [0.5, 0.5], "sigma": [0.1, 0.1], "color": [1, 1, 1], "opacity": 1}
    assert piece_branches(tf([box, far_box])) == (False, False)      # disjoint: one widget per piece
    assert piece_branches(tf([box, bands])) == (True, False)         # two linear widgets share pieces
    assert piece_branches(tf([box, gauss])) == (False, True)         # a Gaussian among them
    assert piece_branches(tf([box, dict(gauss, opacity=0)])) == (False, False)
    assert piece_branches(tf([box], "paper")) == (True, False)       # paper emission: F/B even alone
    assert piece_branches(tf([gauss], "paper")) == (False, True)
    # Colour ramps (weighted): a curved widget's own pieces and any shared piece take quadrature.
    from bivar.plan.planner import ramp_single
    ramp = {"s": [0.0, 1.0], "rgb": [[1, 0, 0], [0, 0, 1]]}
    assert piece_branches(tf([dict(box, color_ramp=ramp), far_box])) == (False, False)
    assert ramp_single(tf([dict(box, color_ramp=ramp), far_box]))
    assert piece_branches(tf([dict(box, color_ramp=ramp), bands])) == (False, True)
    assert piece_branches(tf([dict(gauss, color_ramp=ramp)])) == (False, True)
    assert not ramp_single(tf([dict(box, color_ramp=ramp)], "paper"))   # paper: F/B with the ramp's colours
