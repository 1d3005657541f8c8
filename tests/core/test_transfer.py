"""Transfer-function format, validation, widgets and culling."""
import json

import numpy as np
import pytest

from bivar.core.errors import TransferFunctionError
from bivar.core.integrate import integrate_segments
from bivar.core.mesh import build_mesh
from bivar.core.transfer import paper_visible_cells, parse_transfer_function, visible_cells
from bivar.io.documents import load_transfer_function, save_transfer_function

SPEC_EXAMPLE = {
    "format": "bivar-tf/1",
    "unit_distance": 1.0,
    "emission": "weighted",
    "widgets": [
        {"type": "box", "s": [0.2, 0.4], "g": [0.0, 5.0], "color": [1, 0.5, 0.1], "opacity": 2.0},
        {"type": "gaussian", "center": [0.6, 1.0], "sigma": [0.05, 0.3], "support": 3.0,
         "color": [0.2, 0.6, 1], "opacity": 8.0},
        {"type": "triangle_bands", "s": [0.0, 1.0], "g": [0.5, 9.0], "period": 0.1, "phase": 0.05,
         "half_width": 0.02, "color": [1, 1, 1], "opacity": 20.0},
        {"type": "sine_bands", "s": [0.0, 1.0], "g": [0.0, 9.0], "period": 0.1, "phase": 0.0,
         "half_width": 0.05, "color": [0.9, 0.2, 0.2], "opacity": 5.0},
    ],
    "transfer1d": {"s": [0.0, 0.5, 1.0], "rgba": [[0, 0, 0, 0], [1, 0.4, 0, 4], [1, 1, 1, 0]]},
    "shading": {"ambient": 1.0, "diffuse": 0.0, "specular": 0.0, "shininess": 32.0},
    "silhouette": {"power": 0.0},
}


def test_spec_example_round_trips(tmp_path):
    tf = parse_transfer_function(SPEC_EXAMPLE)
    path = tmp_path / "tf.json"
    save_transfer_function(tf, path)
    again = load_transfer_function(path)
    assert again.to_dict() == tf.to_dict()
    assert [w.kind for w in again.widgets] == ["box", "gaussian", "triangle_bands", "sine_bands"]


def test_defaults():
    tf = parse_transfer_function({"format": "bivar-tf/1", "widgets": [
        {"type": "gaussian", "center": [0, 0], "sigma": [1, 1], "color": [1, 1, 1], "opacity": 1},
        {"type": "sine_bands", "s": [0, 1], "g": [0, 1], "period": 0.2, "color": [1, 1, 1], "opacity": 1}]})
    assert tf.unit_distance == 1.0 and tf.emission == "weighted" and tf.silhouette_power == 0.0
    assert tf.widgets[0].support == 3.0 and tf.widgets[0].region() == (-3, 3, -3, 3)
    assert tf.widgets[1].phase == 0.0 and tf.widgets[1].h == 0.1  # half a period: the raised cosine
    s = np.linspace(0, 1, 101)
    raised_cosine = 0.5 * (1 + np.cos(2 * np.pi * s / 0.2))
    np.testing.assert_allclose(tf.widgets[1].opacity_at(s, 0.5), raised_cosine, atol=1e-12)
    assert tf.shading.ambient == 1 and tf.shading.diffuse == 0 and tf.shading.shininess == 32


def test_widget_profiles_follow_the_table():
    tf = parse_transfer_function(SPEC_EXAMPLE)
    box, gauss, tri, sine = tf.widgets
    assert box.opacity_at(0.2, 5.0) == 2.0 and box.opacity_at(0.41, 1.0) == 0.0  # ends inclusive
    assert gauss.opacity_at(0.6 + 0.05, 1.0) == pytest.approx(8 * np.exp(-0.5))
    assert gauss.opacity_at(0.6 + 0.151, 1.0) == 0.0  # outside 3 sigma
    assert tri.opacity_at(0.05, 1.0) == 20.0 and tri.opacity_at(0.06, 1.0) == pytest.approx(10.0)
    assert tri.opacity_at(0.08, 1.0) == 0.0 and tri.opacity_at(0.05, 0.4) == 0.0
    assert sine.opacity_at(0.125, 1.0) == pytest.approx(5 * np.cos(np.pi * 0.025 / 0.1) ** 2)


BOX = {"type": "box", "s": [0, 1], "g": [0, 1], "color": [1, 1, 1], "opacity": 1}
BAD = [
    ({"widgets": [{"type": "cone", "color": [1, 1, 1], "opacity": 1}]}, r"widgets\[0\]\.type: unknown type 'cone'"),
    ({"widgets": [dict(BOX, opacity=-1)]}, r"widgets\[0\]\.opacity: must be >= 0"),
    ({"widgets": [{"type": "gaussian", "center": [0, 0], "sigma": [0.1, -2], "color": [1, 1, 1], "opacity": 1}]},
     r"widgets\[0\]\.sigma\[1\]: must be > 0"),
    ({"widgets": [{"type": "sine_bands", "s": [0, 1], "g": [0, 1], "period": 0, "color": [1, 1, 1],
                   "opacity": 1}]}, r"widgets\[0\]\.period: must be > 0"),
    ({"widgets": [dict(BOX, s=[0.5, 0.1])]}, r"widgets\[0\]\.s: has lo > hi"),
    ({"widgets": [dict(BOX, s=[0, float("nan")])]}, r"widgets\[0\]\.s\[1\]: must be a finite number"),
    ({"widgets": [dict(BOX, color=[1, 1])]}, r"widgets\[0\]\.color: must be a list of 3"),
    ({"widgets": [dict(BOX, opactiy=2)]}, r"widgets\[0\] \(box\): unknown field\(s\) opactiy"),
    ({"widgets": [{"type": "triangle_bands", "s": [0, 1], "g": [0, 1], "color": [1, 1, 1], "opacity": 1}]},
     r"missing field 'period'"),
    ({"emission": "glow"}, r"emission: must be one of weighted, paper"),
    ({"unit_distance": 0}, r"unit_distance: must be > 0"),
    ({"transfer1d": {"s": [0, 0.5, 0.5], "rgba": [[0, 0, 0, 0]] * 3}}, r"transfer1d\.s: knots must be strictly"),
    ({"transfer1d": {"s": [0, 1], "rgba": [[0, 0, 0, 0]]}}, r"one \[r, g, b, a\] per knot"),
    ({"transfer1d": {"s": [0, 1], "rgba": [[0, 0, 0, 0], [0, 0, -1, 0]]}}, r"transfer1d\.rgba\[1\]: values"),
    ({"shading": {"diffuse": -1}}, r"shading\.diffuse: must be >= 0"),
    ({"silhouette": {"power": float("inf")}}, r"silhouette\.power: must be a finite number"),
    # what the issue found accepted or crashing
    ({"widgets": [dict(BOX, opacity="2")]}, r"widgets\[0\]\.opacity: must be a number, got '2'"),
    ({"widgets": [dict(BOX, opacity=True)]}, r"widgets\[0\]\.opacity: must be a number, got True"),
    ({"widgets": [dict(BOX, type=["box"])]}, r"widgets\[0\]\.type: unknown type \['box'\]"),
    ({"widgets": [dict(BOX, color=[10 ** 400, 1, 1])]}, r"widgets\[0\]\.color\[0\]: must be a finite number"),
    ({"widgets": [dict(BOX, s="0 1")]}, r"widgets\[0\]\.s: must be a list of 2 numbers"),
    ({"widgets": {"0": BOX}}, r"widgets: must be a list"),
    ({"widgets": [BOX, [1, 2]]}, r"widgets\[1\]: must be an object"),
    ({"emission": ["paper"]}, r"emission: must be one of"),
    ({"shading": [1]}, r"shading: must be an object"),
    ({"transfer1d": {"s": [0, "1"], "rgba": [[0, 0, 0, 0]] * 2}}, r"transfer1d\.s\[1\]: must be a number"),
]


@pytest.mark.parametrize("patch, message", BAD, ids=[m for _, m in BAD])
def test_bad_input_names_the_widget_and_field(patch, message):
    data = {"format": "bivar-tf/1", **patch}
    with pytest.raises(TransferFunctionError, match=message):
        parse_transfer_function(data)


def test_bad_files(tmp_path):
    with pytest.raises(TransferFunctionError, match="transfer function not found"):
        load_transfer_function(tmp_path / "missing.json")
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    with pytest.raises(TransferFunctionError, match="not valid JSON"):
        load_transfer_function(broken)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"format": "bivar-tf/2"}))
    with pytest.raises(TransferFunctionError, match=r"wrong.json: format: must be 'bivar-tf/1'"):
        load_transfer_function(wrong)


@pytest.mark.parametrize("raw, message", [
    (b"[" * 1000 + b"]" * 1000, r"JSON nested 1000 deep, over the limit of 16"),
    (b'{"format": "bivar-tf/1", "emission": "w\xe9ighted"}', r"not UTF-8 text \(byte 0xe9 at offset 39\)"),
    (b'{"format": "bivar-tf/1", "unit_distance": ' + b"9" * 400 + b"}", r"an integer of 400 digits"),
    (b'{"format": "bivar-tf/1", "unit_distance": 1, "unit_distance": 2}', r"field 'unit_distance' appears twice"),
    (b'{"format": "bivar-tf/1", "unit_distance": NaN}', r"unit_distance: must be a finite number, got nan"),
    (b'{"format": "bivar-tf/1", "unit_distance": 1e999}', r"unit_distance: must be a finite number, got inf"),
    (b'{"format": "bivar-tf/1", "widgets": [', r"not valid JSON \(line 1 column"),
    (b"", r"not valid JSON"),
    (b'"[[[[[[[[[[[[[[[[[[[[["', r"transfer function: the document must be a JSON object"),   # brackets in a string do not nest
])
def test_files_that_try_to_trick_the_parser(tmp_path, raw, message):
    path = tmp_path / "tricky.json"
    path.write_bytes(raw)
    with pytest.raises(TransferFunctionError, match=r"tricky\.json: " + message):
        load_transfer_function(path)


def test_file_over_the_size_limit_is_refused_before_reading(tmp_path):
    from bivar.core.documents import MAX_DOCUMENT_BYTES
    path = tmp_path / "big.json"
    path.write_bytes(b" " * (MAX_DOCUMENT_BYTES + 1))
    with pytest.raises(TransferFunctionError, match=r"big\.json: 4,194,305 bytes, over the 4,194,304-byte limit"):
        load_transfer_function(path)


def test_a_utf8_bom_is_accepted(tmp_path):
    path = tmp_path / "bom.json"
    path.write_bytes(b"\xef\xbb\xbf" + json.dumps(SPEC_EXAMPLE).encode())
    assert len(load_transfer_function(path).widgets) == 4


def _one_tet(values, gmag=None):
    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    mesh = build_mesh(points, np.array([[0, 1, 2, 3]]), np.asarray(values, float), scalar_name="s",
                      gmag=None if gmag is None else np.asarray(gmag, float))
    return mesh


def test_paper_culling_drops_a_visible_cell_ours_keeps_it():
    """A narrow Gaussian between the vertex values: no vertex sees it, rays do."""
    mesh = _one_tet([0.0, 1.0, 0.2, 0.3], gmag=[1.0, 1.0, 1.0, 1.0])
    tf = parse_transfer_function({"format": "bivar-tf/1", "widgets": [
        {"type": "gaussian", "center": [0.6, 1.0], "sigma": [0.01, 1.0], "color": [1, 1, 1], "opacity": 50}]})
    assert not paper_visible_cells(mesh, tf)[0]
    assert visible_cells(mesh, tf)[0]
    # And the cell does show: a segment from vertex 0 (s = 0) to vertex 1 (s = 1)
    # inside it crosses s = 0.6.
    tau, _ = integrate_segments(tf, [1.0], [0.0], [1.0], [1.0], [1.0])
    assert tau[0] > 0.5


def test_culling_by_gradient_range_and_1d_support():
    mesh = _one_tet([0.0, 0.1, 0.2, 0.3], gmag=[5.0, 6.0, 7.0, 8.0])
    tf = parse_transfer_function({"format": "bivar-tf/1", "widgets": [
        {"type": "box", "s": [0.0, 1.0], "g": [0.0, 4.9], "color": [1, 1, 1], "opacity": 1}],
        "transfer1d": {"s": [0.5, 1.0], "rgba": [[1, 1, 1, 0], [1, 1, 1, 1]]}})
    assert not visible_cells(mesh, tf)[0]
    assert not visible_cells(mesh, tf, mode="1d")[0]  # opacity 0 at and below s = 0.5
    tf1 = parse_transfer_function({"format": "bivar-tf/1",
                                   "transfer1d": {"s": [0.5, 1.0], "rgba": [[1, 1, 1, 2], [1, 1, 1, 1]]}})
    assert visible_cells(mesh, tf1, mode="1d")[0]  # clamped: opacity 2 below s = 0.5
    zero = parse_transfer_function({"format": "bivar-tf/1", "widgets": [
        {"type": "box", "s": [0.0, 1.0], "g": [0.0, 10], "color": [1, 1, 1], "opacity": 0}]})
    assert not visible_cells(mesh, zero)[0]


def test_degenerate_cells_are_never_visible():
    points = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]], float)  # flat
    mesh = build_mesh(points, np.array([[0, 1, 2, 3]]), np.array([0.5, 0.5, 0.5, 0.5]), scalar_name="s")
    tf = parse_transfer_function(SPEC_EXAMPLE)
    assert mesh.degenerate[0] and not visible_cells(mesh, tf)[0]


def test_footprints_list_band_peaks_inside_the_box():
    tf = parse_transfer_function(SPEC_EXAMPLE)
    footprint = tf.widgets[2].footprint(2, 0.0, 0.5)
    np.testing.assert_allclose(footprint["peaks"], [0.05, 0.15, 0.25, 0.35, 0.45])
    assert tf.widgets[1].footprint(1)["sigma"] == (0.05, 0.3)


EXTENSION = [
    {"type": "trapezoid", "s": [0.2, 0.8], "top": [0.4, 0.5], "g": [0.0, 3.0], "color": [1, 0, 0], "opacity": 4.0},
    {"type": "tent", "s": [0.0, 1.0], "peak": 0.25, "g": [1.0, 2.0], "color": [0, 1, 0], "opacity": 2.0},
    {"type": "ramp", "s": [0.0, 1.0], "g": [0.0, 4.0], "axis": "g", "ends": [1.0, 0.25], "color": [0, 0, 1],
     "opacity": 8.0},
]


def test_extension_widgets_round_trip_and_follow_their_definitions(tmp_path):
    tf = parse_transfer_function({"format": "bivar-tf/1", "widgets": EXTENSION})
    path = tmp_path / "tf.json"
    save_transfer_function(tf, path)
    assert load_transfer_function(path).to_dict() == tf.to_dict()
    assert json.loads(path.read_text())["widgets"] == [dict(w) for w in EXTENSION]
    trap, tent, ramp = tf.widgets
    # trapezoid: 0 at the feet, linear flanks, flat top; 0 outside the g range
    np.testing.assert_allclose(trap.opacity_at([0.2, 0.3, 0.4, 0.45, 0.5, 0.65, 0.8, 0.81], 1.0),
                               [0, 2, 4, 4, 4, 2, 0, 0], atol=1e-15)
    assert trap.opacity_at(0.45, 3.5) == 0
    assert trap.s_kinks() == (0.4, 0.5)
    # tent: peak 0.25, asymmetric flanks
    np.testing.assert_allclose(tent.opacity_at([0.0, 0.125, 0.25, 0.625, 1.0], 1.5), [0, 1, 2, 1, 0], atol=1e-15)
    assert tent.top == (0.25, 0.25) and tent.s_kinks() == (0.25,)
    assert parse_transfer_function({"format": "bivar-tf/1", "widgets": [
        {k: v for k, v in EXTENSION[1].items() if k != "peak"}]}).widgets[0].peak == 0.5
    # ramp along g: 8 at g = 0 down to 2 at g = 4, constant in s
    np.testing.assert_allclose(ramp.opacity_at([0.1, 0.9, 0.5], [0.0, 4.0, 2.0]), [8, 2, 5], atol=1e-15)
    assert tf.widgets[2].s_kinks() == ()


def test_extension_widgets_split_segments_at_their_kinks():
    """A segment through a tent's peak is integrated exactly: tau is the tent's area over the segment."""
    tf = parse_transfer_function({"format": "bivar-tf/1", "widgets": [EXTENSION[1]]})
    # s from 0 to 1 over length 1: tau = integral of the tent = opacity * width / 2 = 1
    tau, _ = integrate_segments(tf, [1.0], [0.0], [1.5], [1.0], [1.5])
    assert tau[0] == pytest.approx(1.0, rel=1e-14)
    trap = parse_transfer_function({"format": "bivar-tf/1", "widgets": [EXTENSION[0]]})
    tau, _ = integrate_segments(trap, [2.0], [0.0], [1.0], [1.0], [1.0])
    assert tau[0] == pytest.approx(2.0 * 4.0 * (0.6 + 0.1) / 2, rel=1e-14)   # D times the trapezoid's area


BAD_EXTENSION = [
    (dict(EXTENSION[0], top=[0.1, 0.5]), r"widgets\[0\]\.top: \[0\.1, 0\.5\] must lie within s"),
    (dict(EXTENSION[0], top=[0.6, 0.5]), r"widgets\[0\]\.top: has lo > hi"),
    ({k: v for k, v in EXTENSION[0].items() if k != "top"}, r"widgets\[0\] \(trapezoid\): missing field 'top'"),
    (dict(EXTENSION[1], peak=1.5), r"widgets\[0\]\.peak: 1\.5 must lie within s"),
    (dict(EXTENSION[1], top=[0.1, 0.2]), r"widgets\[0\] \(tent\): unknown field\(s\) top"),
    (dict(EXTENSION[2], axis="x"), r"widgets\[0\]\.axis: must be \"s\" or \"g\", got 'x'"),
    (dict(EXTENSION[2], g=[1.0, 1.0]), r"widgets\[0\]\.g: a ramp along g needs lo < hi"),
    (dict(EXTENSION[2], ends=[0.0, 1.5]), r"widgets\[0\]\.ends\[1\]: must be in \[0, 1\]"),
    (dict(EXTENSION[2], period=0.1), r"widgets\[0\] \(ramp\): unknown field\(s\) period"),
]


@pytest.mark.parametrize("widget, message", BAD_EXTENSION, ids=[m for _, m in BAD_EXTENSION])
def test_bad_extension_widgets_name_the_field(widget, message):
    with pytest.raises(TransferFunctionError, match=message):
        parse_transfer_function({"format": "bivar-tf/1", "widgets": [widget]})


def test_extension_footprints_carry_the_profile_shape():
    trap, tent, ramp = parse_transfer_function({"format": "bivar-tf/1", "widgets": EXTENSION}).widgets
    assert trap.footprint(0)["profile"] == ((0.2, 0.0), (0.4, 3.0), (0.5, 3.0), (0.8, 0.0))
    assert tent.footprint(1)["profile"] == ((0.0, 1.0), (0.25, 2.0), (0.25, 2.0), (1.0, 1.0))
    assert ramp.footprint(2)["profile"] == ((1.0, 0.0), (0.25, 4.0))
    assert "profile" not in parse_transfer_function(SPEC_EXAMPLE).widgets[0].footprint(0)


def test_culling_knows_the_extension_widgets():
    mesh = _one_tet([0.0, 0.1, 0.15, 0.19], gmag=[1.0, 1.0, 1.0, 1.0])
    for widget in EXTENSION:
        assert not visible_cells(mesh, parse_transfer_function({"format": "bivar-tf/1", "widgets": [
            dict(widget, s=[0.2, 0.9], **({"top": [0.3, 0.4]} if "top" in widget else {}),
                 **({"peak": 0.5} if "peak" in widget else {}))]}))[0]
        assert visible_cells(mesh, parse_transfer_function({"format": "bivar-tf/1", "widgets": [
            dict(widget, s=[0.0, 1.0], g=[0.0, 4.0])]}))[0]


RAMP = {"s": [0.2, 0.6], "rgb": [[1, 0, 0], [0, 0, 1]]}


def test_color_ramp_round_trips_and_interpolates(tmp_path):
    tf = parse_transfer_function({"format": "bivar-tf/1", "widgets": [
        dict(EXTENSION[0], color_ramp=RAMP),
        {k: v for k, v in dict(BOX, color_ramp=RAMP).items() if k != "color"}]})
    path = tmp_path / "tf.json"
    save_transfer_function(tf, path)
    assert load_transfer_function(path).to_dict() == tf.to_dict()
    trap, box = tf.widgets
    assert trap.to_dict()["color_ramp"] == RAMP and trap.color == (1.0, 0.0, 0.0)   # its own colour kept
    assert box.color == (0.5, 0.0, 0.5)   # no colour given: the knots' mean names the widget in pictures
    np.testing.assert_allclose(trap.color_at([0.0, 0.2, 0.3, 0.6, 0.9]),
                               [[1, 0, 0], [1, 0, 0], [0.75, 0, 0.25], [0, 0, 1], [0, 0, 1]], atol=1e-15)
    # Pieces end at the knots inside the widget's s range (0.6; 0.2 is its edge) and at its kinks.
    assert trap.s_breaks() == (0.4, 0.5, 0.6)


@pytest.mark.parametrize("ramp, message", [
    ({"s": [0.5, 0.5], "rgb": [[1, 0, 0], [0, 0, 1]]}, r"color_ramp\.s: knots must be strictly increasing"),
    ({"s": [0.5], "rgb": [[1, 0, 0], [0, 0, 1]]}, r"color_ramp\.rgb: must hold one \[r, g, b\] per knot \(1\)"),
    ({"s": [], "rgb": []}, r"color_ramp\.s: must be a non-empty list"),
    ({"s": [0.5], "rgb": [[1, -1, 0]]}, r"color_ramp\.rgb\[0\]: components must be >= 0"),
    ({"s": [0.5], "rgb": [[1, 0, 0]], "a": [1]}, r"color_ramp: unknown field\(s\) a"),
])
def test_bad_color_ramps_name_the_field(ramp, message):
    with pytest.raises(TransferFunctionError, match=r"widgets\[0\]\." + message):
        parse_transfer_function({"format": "bivar-tf/1", "widgets": [dict(BOX, color_ramp=ramp)]})
    from bivar.core.transfer import BoxWidget, ColorRamp
    with pytest.raises(TransferFunctionError, match=r"BoxWidget\.color_ramp\.s: knots must be strictly increasing"):
        BoxWidget(color=None, opacity=1.0, color_ramp=ColorRamp((0.5, 0.2), ((1, 0, 0), (0, 0, 1))))
    with pytest.raises(TransferFunctionError, match=r"widgets\[0\] \(box\): missing field 'color'"):
        parse_transfer_function({"format": "bivar-tf/1", "widgets": [{k: v for k, v in BOX.items() if k != "color"}]})
