"""Exact segment integration against a high-precision mpmath reference."""
import numpy as np
import pytest

import mpmath as mp

import mp_reference as ref
from bivar.core.integrate import composite_front_to_back, emission_weights, integrate_segments
from bivar.core.transfer import parse_transfer_function


def make_tf(widgets, emission="weighted", unit_distance=1.0, transfer1d=None):
    data = {"format": "bivar-tf/1", "emission": emission, "unit_distance": unit_distance, "widgets": widgets}
    if transfer1d:
        data["transfer1d"] = transfer1d
    return data


BOX = {"type": "box", "s": [0.2, 0.7], "g": [0.0, 5.0], "color": [1, 0.5, 0.1], "opacity": 2.0}
GAUSS = {"type": "gaussian", "center": [0.5, 1.0], "sigma": [0.08, 0.5], "color": [0.2, 0.6, 1], "opacity": 8.0}
TRIANGLE = {"type": "triangle_bands", "s": [0.0, 1.0], "g": [0.0, 9.0], "period": 0.1, "phase": 0.05,
            "half_width": 0.02, "color": [1, 1, 1], "opacity": 20.0}
SINE = {"type": "sine_bands", "s": [0.0, 1.0], "g": [0.0, 9.0], "period": 0.1, "color": [0.9, 0.2, 0.2],
        "opacity": 5.0}
TRAPEZOID = {"type": "trapezoid", "s": [0.15, 0.85], "top": [0.3, 0.55], "g": [0.0, 6.0], "color": [0.3, 1, 0.4],
             "opacity": 6.0}
TENT = {"type": "tent", "s": [0.25, 0.75], "peak": 0.4, "g": [0.5, 4.0], "color": [1, 0.8, 0.1], "opacity": 9.0}
RAMP_S = {"type": "ramp", "s": [0.1, 0.9], "g": [0.0, 8.0], "ends": [0.2, 1.0], "color": [0.6, 0.1, 1], "opacity": 4.0}
RAMP_G = {"type": "ramp", "s": [0.0, 1.0], "g": [0.5, 3.0], "axis": "g", "ends": [1.0, 0.0], "color": [0.1, 0.9, 0.9],
          "opacity": 5.0}
# Colour ramps along s (our extension): knots inside and outside the widgets' s ranges.
WARM = {"s": [0.2, 0.45, 0.8], "rgb": [[1, 0.1, 0], [1, 0.9, 0.2], [0.2, 0.4, 1]]}
COOL = {"s": [0.3, 0.6], "rgb": [[0, 0.3, 1], [0.8, 1, 1]]}
WIDE_TRIANGLE = dict(TRIANGLE, half_width=0.08)
WIDE_SINE = dict(SINE, half_width=0.07)

# (widgets, D, s_f, g_f, s_b, g_b): the hard cases of each form.
CASES = {
    "box through": ([BOX], 1.3, 0.1, 1.0, 0.9, 2.0),
    "box opaque": ([BOX], 5e3, 0.3, 1.0, 0.4, 2.0),
    "gaussian crossing": ([GAUSS], 0.7, 0.1, 0.2, 0.9, 2.5),
    "gaussian constant values": ([GAUSS], 0.4, 0.52, 1.1, 0.52, 1.1),
    "gaussian nearly constant": ([GAUSS], 0.4, 0.52, 1.1, 0.52 + 1e-11, 1.1 - 1e-11),
    "gaussian far tail": ([dict(GAUSS, support=40.0)], 2.0, 0.5 + 30 * 0.08, 1.0, 0.5 + 38 * 0.08, 1.2),
    "gaussian tau 1e4": ([dict(GAUSS, opacity=4e4)], 1.0, 0.45, 0.9, 0.6, 1.2),
    "gaussian along g only": ([GAUSS], 1.0, 0.5, -1.0, 0.5, 3.0),
    "triangle many peaks": ([TRIANGLE], 0.9, 0.03, 1.0, 0.97, 1.0),
    "triangle overlapping bands": ([WIDE_TRIANGLE], 0.9, 0.01, 1.0, 0.77, 1.0),
    "sine many peaks": ([SINE], 1.1, 0.0, 0.5, 0.93, 3.0),
    "sine overlapping bands": ([WIDE_SINE], 1.1, 0.02, 0.5, 0.61, 3.0),
    "sine constant at peak": ([SINE], 0.3, 0.5, 0.5, 0.5, 0.5),
    "triangle leaving region in g": ([TRIANGLE], 1.0, 0.1, 8.0, 0.6, 10.0),
    "overlap box+gaussian": ([BOX, GAUSS], 0.8, 0.15, 0.5, 0.8, 1.8),
    "overlap all four": ([BOX, GAUSS, TRIANGLE, SINE], 0.6, 0.05, 0.3, 0.95, 2.2),
    "reversed direction": ([BOX, GAUSS, TRIANGLE, SINE], 0.6, 0.95, 2.2, 0.05, 0.3),
    "outside every region": ([BOX, GAUSS], 1.0, 2.0, 20.0, 3.0, 21.0),
    "trapezoid through both flanks": ([TRAPEZOID], 1.2, 0.05, 1.0, 0.95, 2.0),
    "trapezoid opaque": ([dict(TRAPEZOID, opacity=3e3)], 2.0, 0.2, 1.0, 0.7, 1.5),
    "trapezoid inside the top": ([TRAPEZOID], 0.5, 0.35, 1.0, 0.5, 5.0),
    "trapezoid with vertical sides": ([dict(TRAPEZOID, top=[0.15, 0.85])], 0.8, 0.0, 1.0, 1.0, 1.0),
    "tent across its peak": ([TENT], 0.9, 0.2, 1.0, 0.8, 3.0),
    "tent leaving region in g": ([TENT], 0.9, 0.3, 3.0, 0.5, 5.0),
    "tent constant values": ([TENT], 0.4, 0.33, 1.0, 0.33, 1.0),
    "ramp along s": ([RAMP_S], 1.1, 0.0, 1.0, 1.0, 2.0),
    "ramp along g": ([RAMP_G], 1.1, 0.5, 0.0, 0.6, 3.5),
    "ramp along g, s constant": ([RAMP_G], 0.7, 0.5, 3.0, 0.5, 0.6),
    "overlap extension widgets": ([TRAPEZOID, TENT, RAMP_S, RAMP_G], 0.9, 0.1, 0.2, 0.9, 3.8),
    "overlap extension and curved": ([TRAPEZOID, GAUSS, RAMP_G, SINE], 0.9, 0.9, 3.2, 0.1, 0.4),
    "color ramp on a box": ([dict(BOX, color_ramp=WARM)], 1.3, 0.1, 1.0, 0.9, 2.0),
    "color ramp on an opaque box": ([dict(BOX, color_ramp=WARM, opacity=300.0)], 1.0, 0.3, 1.0, 0.7, 2.0),
    "color ramp on a tent": ([dict(TENT, color_ramp=COOL)], 0.9, 0.8, 3.0, 0.2, 1.0),
    "color ramp on a gaussian": ([dict(GAUSS, color_ramp=WARM)], 0.7, 0.1, 0.2, 0.9, 2.5),
    "color ramp on sine bands": ([dict(SINE, color_ramp=COOL)], 1.1, 0.0, 0.5, 0.93, 3.0),
    "color ramp, s constant": ([dict(BOX, color_ramp=WARM)], 0.6, 0.33, 1.0, 0.33, 2.0),
    "color ramps overlapping": ([dict(BOX, color_ramp=WARM), dict(TRAPEZOID, color_ramp=COOL), RAMP_S],
                                0.9, 0.05, 1.0, 0.9, 2.0),
    "color ramp beside curved": ([dict(TRIANGLE, color_ramp=COOL), GAUSS], 0.8, 0.1, 0.5, 0.85, 1.8),
}


@pytest.mark.parametrize("emission", ["weighted", "paper"])
@pytest.mark.parametrize("name", sorted(CASES))
def test_analytic_matches_high_precision_reference(name, emission):
    widgets, D, sf, gf, sb, gb = CASES[name]
    data = make_tf(widgets, emission)
    tau, rgb = integrate_segments(parse_transfer_function(data), [D], [sf], [gf], [sb], [gb])
    tau_ref, rgb_ref = ref.segment(data, D, sf, gf, sb, gb)
    assert tau[0] == pytest.approx(float(tau_ref), rel=1e-11, abs=1e-13)
    np.testing.assert_allclose(rgb[0], np.array(rgb_ref, dtype=float), rtol=1e-10, atol=1e-13)


def test_zero_and_tiny_lengths():
    data = make_tf([BOX, GAUSS, TRIANGLE, SINE], "paper")
    tf = parse_transfer_function(data)
    tau, rgb = integrate_segments(tf, [0.0, 1e-14], [0.3, 0.3], [1.0, 1.0], [0.6, 0.6], [1.5, 1.5])
    assert tau[0] == 0 and np.all(rgb[0] == 0)
    tau_ref, rgb_ref = ref.segment(data, 1e-14, 0.3, 1.0, 0.6, 1.5)
    assert tau[1] == pytest.approx(float(tau_ref), rel=1e-10)
    np.testing.assert_allclose(rgb[1], np.array(rgb_ref, dtype=float), rtol=1e-10)


@pytest.mark.parametrize("scale", [1e-20, 1e20])
def test_huge_and_tiny_data_ranges_scale_exactly(scale):
    """Scaling the data and the widgets' s axis together changes nothing."""
    def scaled(w):
        w = dict(w)
        if "s" in w:
            w["s"] = [w["s"][0] * scale, w["s"][1] * scale]
        for key in ("center", "sigma"):  # their s components
            if key in w:
                w[key] = [w[key][0] * scale, w[key][1]]
        for key in ("period", "phase", "half_width"):
            if key in w:
                w[key] = w[key] * scale
        return w

    widgets = [BOX, GAUSS, TRIANGLE, SINE]
    base = parse_transfer_function(make_tf(widgets))
    big = parse_transfer_function(make_tf([scaled(w) for w in widgets]))
    D, sf, gf, sb, gb = 0.6, 0.05, 0.3, 0.95, 2.2
    tau0, rgb0 = integrate_segments(base, [D], [sf], [gf], [sb], [gb])
    tau1, rgb1 = integrate_segments(big, [D], [sf * scale], [gf], [sb * scale], [gb])
    np.testing.assert_allclose(tau1, tau0, rtol=1e-9)
    np.testing.assert_allclose(rgb1, rgb0, rtol=1e-9)


def test_narrow_gaussian_of_one_millionth_of_the_range():
    narrow = dict(GAUSS, sigma=[1e-6, 0.5], opacity=3e5)
    data = make_tf([narrow], "paper")
    tau, rgb = integrate_segments(parse_transfer_function(data), [1.0], [0.0], [1.0], [1.0], [1.0])
    tau_ref, rgb_ref = ref.segment(data, 1.0, 0.0, 1.0, 1.0, 1.0)
    assert tau[0] == pytest.approx(float(tau_ref), rel=1e-10)
    np.testing.assert_allclose(rgb[0], np.array(rgb_ref, dtype=float), rtol=1e-9)


def test_dense_bands_thousands_of_peaks_per_segment():
    """A period far below the segment's value range: exact piece by piece."""
    dense = dict(SINE, period=1e-3, opacity=0.5)
    tf = parse_transfer_function(make_tf([dense], "paper"))
    tau, rgb = integrate_segments(tf, [2.0], [0.0], [1.0], [1.0], [1.0])
    # Whole periods: the mean of cos^2 over a period is 1/2, so tau = D * op / 2.
    assert tau[0] == pytest.approx(2.0 * 0.5 / 2, rel=1e-10)
    # Many thin bands behave like a homogeneous medium of the same mean
    # extinction, with paper emission equal to the colour wherever a > 0.
    expected = np.array(dense["color"]) * (1 - np.exp(-tau[0])) / (0.5 / 2)
    np.testing.assert_allclose(rgb[0], expected, rtol=2e-3)


def test_vectorized_batch_equals_one_by_one():
    rng = np.random.default_rng(3)
    tf = parse_transfer_function(make_tf([BOX, GAUSS, TRIANGLE, SINE], "paper"))
    n = 200
    D = rng.uniform(0, 2, n)
    sf, sb = rng.uniform(-0.1, 1.1, n), rng.uniform(-0.1, 1.1, n)
    gf, gb = rng.uniform(0, 3, n), rng.uniform(0, 3, n)
    tau, rgb = integrate_segments(tf, D, sf, gf, sb, gb)
    for k in range(0, n, 37):
        t1, c1 = integrate_segments(tf, D[k:k + 1], sf[k:k + 1], gf[k:k + 1], sb[k:k + 1], gb[k:k + 1])
        assert t1[0] == pytest.approx(tau[k], rel=1e-12, abs=1e-15)
        np.testing.assert_allclose(c1[0], rgb[k], rtol=1e-11, atol=1e-14)


@pytest.mark.parametrize("emission", ["weighted", "paper"])
@pytest.mark.parametrize("n_parts", [1, 4, 10])
def test_approx_mode_is_the_spec_definition(emission, n_parts):
    data = make_tf([BOX, GAUSS, SINE], emission)
    D, sf, gf, sb, gb = 0.9, 0.1, 0.4, 0.8, 2.0
    tau, rgb = integrate_segments(parse_transfer_function(data), [D], [sf], [gf], [sb], [gb],
                                  mode="approx", n_parts=n_parts)
    tau_ref, rgb_ref = ref.approx_segment(data, D, sf, gf, sb, gb, n_parts)
    assert tau[0] == pytest.approx(float(tau_ref), rel=1e-11)
    np.testing.assert_allclose(rgb[0], np.array(rgb_ref, dtype=float), rtol=1e-10, atol=1e-14)


def test_approx_converges_to_analytic():
    tf = parse_transfer_function(make_tf([GAUSS, SINE]))
    args = ([0.9], [0.1], [0.4], [0.8], [2.0])
    _, exact = integrate_segments(tf, *args)
    errors = [np.abs(integrate_segments(tf, *args, mode="approx", n_parts=n)[1] - exact).max()
              for n in (2, 8, 32, 128)]
    assert all(b < a for a, b in zip(errors, errors[1:]))
    assert errors[-1] < 1e-3


TF1D = {"s": [0.0, 0.3, 0.5, 1.0], "rgba": [[0, 0, 0, 0], [1, 0.4, 0, 4], [0.2, 0.2, 1, 1], [1, 1, 1, 0]]}


@pytest.mark.parametrize("segment", [(0.8, 0.1, 0.9), (0.8, 0.9, 0.1), (3.0, 0.35, 0.35),
                                     (0.5, -1.0, 2.0), (1e3, 0.2, 0.45), (1e-9, 0.2, 0.6)])
def test_transfer1d_mode_matches_reference(segment):
    D, sf, sb = segment
    data = make_tf([], transfer1d=TF1D, unit_distance=0.7)
    tau, rgb = integrate_segments(parse_transfer_function(data), [D], [sf], [0.0], [sb], [0.0], mode="1d")
    tau_ref, rgb_ref = ref.transfer1d_segment(data, D, sf, sb)
    assert tau[0] == pytest.approx(float(tau_ref), rel=1e-11, abs=1e-15)
    np.testing.assert_allclose(rgb[0], np.array(rgb_ref, dtype=float), rtol=1e-9, atol=1e-15)


def test_composite_front_to_back_by_hand():
    group = np.array([0, 0, 0, 2])
    color = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0.5, 0.5, 0.5]])
    transmit = np.array([0.5, 0.25, 0.0, 0.1])
    rgb, through = composite_front_to_back(group, 3, color, transmit)
    np.testing.assert_allclose(rgb[0], [1.0, 0.5, 0.125])
    np.testing.assert_allclose(rgb[1], 0)
    np.testing.assert_allclose(rgb[2], 0.5)
    np.testing.assert_allclose(through, [0.0, 1.0, 0.1])


def test_chunking_changes_nothing(monkeypatch):
    import bivar.core.integrate as integrate

    tf = parse_transfer_function(make_tf([GAUSS, dict(SINE, period=0.03)], "paper"))
    rng = np.random.default_rng(0)
    args = [rng.uniform(0, 2, 300)] + [rng.uniform(0, 1, 300) for _ in range(4)]
    whole = integrate_segments(tf, *args)
    monkeypatch.setattr(integrate, "_MAX_UNITS_PER_CHUNK", 40)
    pieces = integrate_segments(tf, *args)
    np.testing.assert_allclose(pieces[0], whole[0], rtol=1e-14)  # summation order: an ulp
    np.testing.assert_allclose(pieces[1], whole[1], rtol=1e-14, atol=1e-300)
    empty = integrate_segments(tf, [], [], [], [], [])
    assert empty[0].shape == (0,) and empty[1].shape == (0, 3)


# ----------------------------------------------------------------------------- 1d at every optical depth
THIN_1D = {"s": [0.0, 0.4, 1.0], "rgba": [[1, 0.4, 0, 0.5], [0.2, 0.2, 1, 3], [0.5, 1, 0.5, 1]]}


@pytest.mark.parametrize("tau_target", [1e-18, 1e-16, 1e-13, 1e-10, 1e-6, 1e-2, 1.0, 30.0, 1e4])
def test_transfer1d_exact_from_tiny_to_huge_optical_depth(tau_target):
    """1 - (F + B) cancelled completely below tau ~ 6e-17 (C = 0, relative error 100%) and cost
    2e-4 at 2e-13 before the thin pieces' weights were integrated directly."""
    data = make_tf([], transfer1d=THIN_1D, unit_distance=0.7)
    tf = parse_transfer_function(data)
    unit_tau, _ = integrate_segments(tf, [1.0], [0.1], [0.0], [0.9], [0.0], mode="1d")
    D = tau_target / unit_tau[0]
    tau, rgb = integrate_segments(tf, [D], [0.1], [0.0], [0.9], [0.0], mode="1d")
    with mp.workdps(32):   # the reference's quadrature tolerance is absolute: more digits for tiny depths
        tau_ref, rgb_ref = ref.transfer1d_segment(data, D, 0.1, 0.9)
    rgb_ref = np.array(rgb_ref, dtype=float)
    assert tau[0] == pytest.approx(float(tau_ref), rel=1e-13)
    np.testing.assert_allclose(rgb[0], rgb_ref, rtol=2e-13, atol=1e-300 if tau_target < 1e3 else 1e-15)
    assert np.all(rgb[0] >= 0)


def test_emission_weights_sum_to_the_opacity_and_are_never_negative():
    rng = np.random.default_rng(5)
    a = 10.0 ** rng.uniform(-20, 4, 200000)
    b = a * 10.0 ** rng.uniform(-3, 3, 200000)
    a[:1000], b[1000:2000] = 0.0, 0.0
    e_f, e_b = emission_weights(a, b)
    assert np.all(e_f >= 0) and np.all(e_b >= 0)
    np.testing.assert_allclose(e_f + e_b, -np.expm1(-0.5 * (a + b)), rtol=2e-14)
    # thin limit: E_f -> a/3 + b/6, E_b -> a/6 + b/3
    tiny = np.maximum(a, b) < 1e-12
    np.testing.assert_allclose(e_f[tiny], (a / 3 + b / 6)[tiny], rtol=1e-11)
    np.testing.assert_allclose(e_b[tiny], (a / 6 + b / 3)[tiny], rtol=1e-11)


def test_emission_weights_continuous_where_the_direct_integral_hands_over():
    from bivar.core.integrate import _DIRECT_MAX
    edge = np.array([_DIRECT_MAX, np.nextafter(_DIRECT_MAX, np.inf)])
    for other in (0.0, 1.0, 3.9):
        e_f, e_b = emission_weights(edge, np.full(2, other))
        assert e_f[1] == pytest.approx(e_f[0], rel=1e-13) and e_b[1] == pytest.approx(e_b[0], rel=1e-13)


def test_transfer1d_tau_is_the_same_for_a_segment_and_its_reverse():
    """Knots closer than the rounding of s_f + ds t (a step as two knots one ulp apart): the pieces
    were re-sampled at s_f + ds t, so tau depended on the direction, by 100% here; the pieces are
    now taken at the knots, and their lengths from the s spans, the same both ways."""
    step = float(np.nextafter(0.5, 1.0))
    tf = parse_transfer_function(make_tf([], transfer1d={
        "s": [0.0, 0.5, step, 1.0], "rgba": [[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 50], [0, 0, 1, 50]]}))
    rng = np.random.default_rng(1)
    sf, sb, D = rng.uniform(0, 1, 20000), rng.uniform(0, 1, 20000), rng.uniform(0, 2, 20000)
    sf[:100], sb[100:200] = 0.5, step
    zeros = np.zeros_like(sf)
    forward, rgb_forward = integrate_segments(tf, D, sf, zeros, sb, zeros, mode="1d")
    backward, rgb_backward = integrate_segments(tf, D, sb, zeros, sf, zeros, mode="1d")
    np.testing.assert_allclose(forward, backward, rtol=1e-15, atol=0)
    assert rgb_forward.min() >= 0 and rgb_backward.min() >= 0
    # the step itself: from below 0.5 to above it, all the opacity is beyond the step
    tau, _ = integrate_segments(tf, [1.0], [0.25], [0.0], [0.75], [0.0], mode="1d")
    assert tau[0] == pytest.approx(0.5 * 50, rel=1e-14)
