"""Cost and range checks before the work (bivar.core.limits): the issue's inputs that ran out of
memory, ran for minutes or wrote inf/NaN pixels now end in one message with the estimate and the limit."""
from __future__ import annotations

import numpy as np
import pytest

from bivar.core import limits
from bivar.core.camera import Camera
from bivar.core.errors import CostError, NumericRangeError
from bivar.io.images import save_image
from bivar.core.integrate import integrate_segments
from bivar.core.render import render_cpu
from support import grid_mesh, make_tf

BOX = {"type": "box", "s": [0.0, 2.0], "g": [0.0, 9.0], "color": [1, 0.5, 0.2], "opacity": 2.0}
GAUSS = {"type": "gaussian", "center": [0.8, 1.0], "sigma": [0.2, 0.5], "color": [0.2, 0.6, 1], "opacity": 3.0}
BANDS = {"type": "sine_bands", "s": [0.0, 2.0], "g": [0.0, 9.0], "period": 0.2, "color": [1, 1, 1], "opacity": 2.0}
CAMERA = Camera([2.4, -1.6, 1.8], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=12, height=10)


@pytest.fixture(scope="module")
def mesh():
    return grid_mesh(3)


@pytest.mark.parametrize("widgets, extra, message", [
    ([dict(BOX, color=[1e308, 1, 1])], {}, r"colours up to 1e\+308 can make a pixel of 1e\+308, beyond float32"),
    ([dict(GAUSS, sigma=[5e-324, 0.5])], {}, r"widgets\[0\]\.sigma\[0\] = 4\.94e-324 .* overflows the cpu"),
    ([dict(BANDS, half_width=5e-324)], {}, r"widgets\[0\]\.half_width = 4\.94e-324 .* overflows the cpu"),
    ([BOX, GAUSS], {"unit_distance": 5e-324}, r"unit_distance 4\.94e-324 .* optical depths of inf"),
    ([dict(BOX, color=[1e20, 1, 1])], {"emission": "paper", "unit_distance": 1e-15},
     r"paper emission over .* unit distances"),
])
def test_input_that_overflows_is_refused_by_name(mesh, widgets, extra, message):
    with pytest.raises(NumericRangeError, match=message):
        render_cpu(mesh, make_tf(widgets, **extra), CAMERA)


def test_a_phase_far_from_0_is_refused_when_made_and_tighter_on_the_gpu(mesh):
    from bivar.core.errors import TransferFunctionError
    # Beyond the CPU's 1e12 periods, no backend can place the peaks: the widget itself refuses it.
    with pytest.raises(TransferFunctionError, match=r"widgets\[0\]\.phase: 1e\+300 is more than 1e\+12 periods"):
        make_tf([dict(BANDS, phase=1e300)])
    # 1e7 periods: fine in float64, lost to float32's rounding in the shader.
    tf = make_tf([dict(BANDS, phase=2e6)])
    limits.check_ranges(mesh, tf, "analytic", "cpu")
    with pytest.raises(NumericRangeError, match=r"widgets\[0\]\.phase = 2e\+06 is 1e\+07 periods from 0"):
        limits.check_ranges(mesh, tf, "analytic", "gl")


def test_gl_limits_are_float32(mesh):
    # fine in float64, an overflow of the shader's float32 exponent
    tf = make_tf([dict(GAUSS, sigma=[1e-17, 0.5])])
    limits.check_ranges(mesh, tf, "analytic", "cpu")
    with pytest.raises(NumericRangeError, match=r"sigma\[0\] = 1e-17 .* overflows the gl backend's floats"):
        limits.check_ranges(mesh, tf, "analytic", "gl")


def test_camera_far_from_the_mesh_is_refused(mesh):
    far = Camera([1e140, 0, 0], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=4, height=4)
    with pytest.raises(NumericRangeError, match=r"the camera is 1e\+140 from the mesh's centre"):
        render_cpu(mesh, make_tf([BOX]), far)


def test_infinite_gradient_is_refused(mesh):
    from dataclasses import replace
    broken = replace(mesh, gmag=np.where(np.arange(mesh.n_points) == 3, np.inf, mesh.gmag))
    with pytest.raises(NumericRangeError, match=r"gradient magnitude is not finite"):
        render_cpu(broken, make_tf([BOX]), CAMERA)


def test_image_too_large_for_memory(mesh):
    huge = Camera([2.4, -1.6, 1.8], [0.5, 0.5, 0.5], [0, 0, 1], fov_y=40.0, width=100000, height=100000)
    with pytest.raises(CostError, match=r"a 100000x100000 image on the cpu backend would need about 2 TB of "
                                        r"memory, over the limit of .* available now"):
        render_cpu(mesh, make_tf([BOX]), huge)


def test_band_periods_too_many_for_one_segment():
    """1e7 band periods in one segment ended in numpy's MemoryError: one segment's pieces cannot be
    split across chunks, so their memory is the estimate."""
    tf = make_tf([dict(BANDS, period=1e-8), GAUSS])
    with pytest.raises(CostError, match=r"one segment in analytic mode .* of memory, over the limit"):
        integrate_segments(tf, [1.0], [0.0], [1.0], [1.5], [1.0])


def test_work_estimate_over_the_time_limit(monkeypatch):
    monkeypatch.setenv("BIVAR_MAX_SECONDS", "2")
    tf = make_tf([dict(BANDS, period=1e-4), GAUSS])
    n = 2000
    with pytest.raises(CostError, match=r"integrating 2,000 segments in analytic mode .* would take about "
                                        r".* s, over the limit of 2 s \(BIVAR_MAX_SECONDS\)"):
        integrate_segments(tf, np.ones(n), np.zeros(n), np.ones(n), np.full(n, 1.5), np.ones(n))
    with pytest.raises(CostError, match=r"approx mode .* use fewer parts per segment"):
        integrate_segments(tf, np.ones(n), np.zeros(n), np.ones(n), np.full(n, 1.5), np.ones(n),
                           mode="approx", n_parts=100000)


def test_ten_thousand_widgets_on_a_tiny_image_are_refused_before_the_work(mesh):
    """The issue's 10,000 widgets took 3.96 GB and 26 s for 32x24 pixels. Overlapping, as here, each
    segment has up to 20,002 pieces, each with 10,000 profiles: refused on one segment's memory."""
    widgets = [dict(GAUSS, center=[0.2 + 1e-4 * k, 1.0]) for k in range(10000)]
    with pytest.raises(CostError, match=r"one segment in analytic mode \(2e\+08 pieces x widgets\) would need "
                                        r"about 40 GB of memory, over the limit"):
        render_cpu(mesh, make_tf(widgets, emission="paper"), Camera(CAMERA.position, CAMERA.target, CAMERA.up,
                                                                     fov_y=40.0, width=32, height=24))


def test_ordinary_renders_pass_every_check(mesh):
    tf = make_tf([BOX, GAUSS, BANDS], emission="paper",
                 transfer1d={"s": [0, 1, 2], "rgba": [[0, 0, 0, 0], [1, 0.5, 0.2, 3], [0.2, 0.5, 1, 1]]})
    for mode in ("analytic", "approx", "1d"):
        image = render_cpu(mesh, tf, CAMERA, mode=mode)
        assert np.all(np.isfinite(image)) and image[..., 3].max() > 0.1


def test_quadrature_in_batches_bounds_memory_and_changes_nothing(monkeypatch):
    import bivar.core.integrate as integrate
    tf = make_tf([dict(BANDS, period=0.01), GAUSS], emission="paper")
    args = ([0.5, 1.0, 0.2], [0.0, 0.3, 1.9], [1.0, 0.5, 2.0], [1.5, 1.7, 0.1], [1.0, 3.0, 0.5])
    whole = integrate_segments(tf, *args)
    monkeypatch.setattr(integrate, "_QUADRATURE_INTERVALS", 64)   # batches of 4 pieces
    batched = integrate_segments(tf, *args)
    np.testing.assert_allclose(batched[0], whole[0], rtol=1e-15)
    np.testing.assert_allclose(batched[1], whole[1], rtol=1e-12)


def test_available_memory_is_read_from_the_machine():
    assert limits.available_memory() > 1 << 20
    assert limits.memory_limit() == int(limits.MEMORY_FRACTION * limits.available_memory()) or \
        abs(limits.memory_limit() - limits.MEMORY_FRACTION * limits.available_memory()) < 1 << 26


@pytest.mark.parametrize("suffix", [".npy", ".png"])
def test_an_image_with_a_nan_or_inf_pixel_is_never_written(tmp_path, suffix):
    image = np.zeros((4, 5, 4), np.float32)
    image[2, 3, 1] = np.inf
    image[0, 0, 3] = np.nan
    path = tmp_path / f"bad{suffix}"
    with pytest.raises(NumericRangeError, match=r"not written, the image has 2 pixels with NaN or inf"):
        save_image(path, image)
    assert not path.exists()


def test_analytic_cost_counts_only_the_widgets_a_segment_can_meet():
    """Two pieces per widget whose (s, g) box the segment's meets: 1,000 widgets side by side in g
    cost a segment that meets one of them 4 pieces, not 2,002 (each with 1,000 profiles)."""
    widgets = [dict(BOX, s=[0.0, 1.0], g=[k, k + 0.5]) for k in range(1000)]
    tf = make_tf(widgets)
    cost = limits.segment_costs(tf, "analytic", 10, [0.2, 0.2], [0.8, 0.8], [3.1, 0.0], [3.3, 999.0])
    assert cost.tolist() == [4 * 1000, (2 + 2 * 1000) * 1000]
