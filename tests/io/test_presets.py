"""Transfer-function presets: shipped files, data units mapped onto each mesh, save and load."""
import json

import pytest

from bivar.core.camera import Camera
from bivar.core.errors import TransferFunctionError
from bivar.core.render import render_cpu
from bivar.core.transfer import parse_transfer_function
from bivar.io.presets import (PRESET_FORMAT, DataRanges, apply_preset, list_presets, make_preset, parse_preset,
                              read_preset, save_preset, shipped_presets)
from bivar.io.readers import read_mesh
from support import LOX, SAMPLES, WIDGETS

RANGES = DataRanges(s=(-3.0, 5.0), g_scale=20.0, diagonal=4.0)


def test_shipped_presets_show_something_on_a_sample():
    presets = shipped_presets()
    assert len(presets) >= 4
    mesh = read_mesh(LOX)
    camera = json.loads((SAMPLES / "lox_camera.json").read_text())
    view = Camera(camera["position"], camera["target"], camera["up"], fov_y=camera["fov_y"], width=40, height=40)
    for name, path in presets.items():
        preset = read_preset(path)
        assert preset["name"] == name and preset["description"]
        image = render_cpu(mesh, apply_preset(preset, DataRanges.of(mesh)), view)
        # measured on LOx at 48x36: peak alpha 0.35 (boundaries) .. 1.0 (soft material)
        assert image[..., 3].max() > 0.2, name


def test_every_widget_field_maps_to_the_data_and_back():
    units = {"format": PRESET_FORMAT, "name": "all", "transfer_function": {
        "format": "bivar-tf/1", "unit_distance": 0.05, "widgets": [
            {"type": "box", "s": [0.25, 0.5], "g": [0.0, 0.5], "color": [1, 1, 1], "opacity": 2.0},
            {"type": "gaussian", "center": [0.5, 0.25], "sigma": [0.125, 0.5], "color": [1, 1, 1], "opacity": 3.0},
            {"type": "triangle_bands", "s": [0.0, 1.0], "g": [0.25, 1.0], "period": 0.125, "phase": 0.5,
             "half_width": 0.0625, "color": [1, 1, 1], "opacity": 4.0},
            {"type": "trapezoid", "s": [0.25, 0.75], "top": [0.5, 0.625], "g": [0.0, 1.0], "color": [1, 1, 1],
             "opacity": 5.0},
            {"type": "tent", "s": [0.0, 0.5], "peak": 0.125, "g": [0.0, 1.0], "color": [1, 1, 1], "opacity": 6.0,
             "color_ramp": {"s": [0.0, 0.25], "rgb": [[1, 0, 0], [0, 0, 1]]}},
            {"type": "ramp", "s": [0.0, 1.0], "g": [0.5, 1.0], "axis": "g", "ends": [0.25, 1.0],
             "color": [1, 1, 1], "opacity": 7.0}],
        "transfer1d": {"s": [0.0, 0.5], "rgba": [[0, 0, 0, 0], [1, 1, 1, 1]]}}}
    tf = apply_preset(units, RANGES)
    box, gauss, bands, trap, tent, ramp = tf.widgets
    assert tf.unit_distance == 0.2   # 0.05 of the diagonal 4
    assert box.s == (-1.0, 1.0) and box.g == (0.0, 10.0)   # s: -3 + x 8; g: x 20
    assert gauss.center == (1.0, 5.0) and gauss.sigma == (1.0, 10.0)
    assert (bands.period, bands.phase, bands.half_width) == (1.0, 1.0, 0.5)
    assert trap.s == (-1.0, 3.0) and trap.top == (1.0, 2.0) and tent.peak == -2.0
    assert tent.color_ramp.s == (-3.0, -1.0) and tent.color_ramp.rgb == ((1, 0, 0), (0, 0, 1))
    assert ramp.g == (10.0, 20.0) and ramp.ends == (0.25, 1.0) and ramp.opacity == 7.0
    assert tf.transfer1d.s.tolist() == [-3.0, 1.0]
    back = make_preset(tf, RANGES, "all")
    assert back["transfer_function"] == parse_transfer_function(units["transfer_function"]).to_dict()


def test_a_tuned_transfer_function_moves_to_another_mesh():
    tf = parse_transfer_function({"format": "bivar-tf/1", "unit_distance": 0.5,
                                  "widgets": [WIDGETS["tent"], WIDGETS["gaussian"]]})
    other = DataRanges(s=(100.0, 300.0), g_scale=1e3, diagonal=50.0)
    moved = apply_preset(make_preset(tf, RANGES, "mine"), other)
    # The same fraction of each range, the same fraction of the diagonal.
    assert moved.widgets[0].peak == pytest.approx(100.0 + 200.0 * (0.5 + 3.0) / 8.0, rel=1e-14)
    assert moved.widgets[1].sigma == pytest.approx((0.1 * 200 / 8, 0.3 * 1e3 / 20), rel=1e-14)
    assert moved.unit_distance == pytest.approx(0.5 / 4.0 * 50.0, rel=1e-14)


def test_save_load_and_list(tmp_path):
    preset = make_preset(parse_transfer_function({"format": "bivar-tf/1", "widgets": [WIDGETS["ramp"]]}),
                         RANGES, "My ramp", "for the docs")
    path = save_preset(preset, tmp_path / "mine.json")
    assert read_preset(path) == json.loads(json.dumps(preset))
    (tmp_path / "notes.json").write_text('{"format": "bivar-tf/1"}')   # not a preset: left out
    assert list_presets(tmp_path) == {"My ramp": path}
    assert list_presets(tmp_path / "missing") == {}


@pytest.mark.parametrize("patch, message", [
    ({"format": "bivar-tf/1"}, r"preset format: must be 'bivar-tf-preset/1', got 'bivar-tf/1'"),
    ({"name": ""}, r"preset: missing field 'name'"),
    ({"name": 3}, r"preset name: must be a string, got 3"),
    ({"author": "me"}, r"preset: unknown field\(s\) author"),
    ({"transfer_function": {"format": "bivar-tf/1", "widgets": [dict(WIDGETS["tent"], peak=5.0)]}},
     r"preset 'p' transfer_function: widgets\[0\]\.peak: 5\.0 must lie within s"),
])
def test_bad_presets_name_the_field(patch, message, tmp_path):
    data = {"format": PRESET_FORMAT, "name": "p", "transfer_function": {"format": "bivar-tf/1"}, **patch}
    with pytest.raises(TransferFunctionError, match=message):
        parse_preset(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(TransferFunctionError, match=str(path)):
        read_preset(path)
