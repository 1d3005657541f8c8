"""Closed-form integrals of the per-piece opacity profiles against mpmath."""
import mpmath as mp
import numpy as np
import pytest

from bivar.core.profiles import CosineProfile, GaussianProfile, LinearProfile

mp.mp.dps = 30

# (us, vs, ug, vg, t0, t1): the Gaussian's hard cases in its own units.
GAUSSIAN_CASES = [
    (3.0, -1.5, 0.5, 0.2, 0.0, 1.0),          # through the centre
    (0.0, 0.3, 0.0, -0.4, 0.0, 1.0),          # s and g constant (A = 0)
    (1e-9, 0.3, -1e-9, -0.4, 0.0, 1.0),       # nearly constant
    (2.0, 25.0, 0.0, 0.0, 0.0, 1.0),          # far tail, erf(B) -> 1
    (-2.0, -25.0, 0.0, 1.0, 0.0, 1.0),        # far tail on the other side
    (1e6, -5e5, 0.0, 0.0, 0.499997, 0.500003),  # sigma 1e-6 of the data range
    (0.0, 0.0, 40.0, -20.0, 0.2, 0.7),        # along g only
    (5.0, -2.0, 3.0, 1.0, 0.31, 0.3100001),   # a sliver of a piece
    (80.0, -3.0, 0.0, 0.0, 0.0, 1.0),         # steep, mostly far from the centre
]


def mp_gaussian(us, vs, ug, vg, t0, t1):
    """The integral in 40 digits: by quadrature where the exponent is nearly
    constant, else from mpmath's erfc of the completed square (mpmath's
    quadrature is not reliable in the far tails)."""
    with mp.workdps(40):
        speed2 = us ** 2 + ug ** 2
        if speed2 * (t1 - t0) ** 2 < 1e-6:
            return mp.quad(lambda t: mp.exp(-((us * t + vs) ** 2 + (ug * t + vg) ** 2) / 2), [t0, t1])
        A = mp.sqrt(speed2 / 2)
        B = (us * vs + ug * vg) / (2 * A)
        c = (vs ** 2 + vg ** 2) / 2 - B ** 2
        x0, x1 = A * t0 + B, A * t1 + B
        if x0 + x1 >= 0:
            difference = mp.erfc(x0) - mp.erfc(x1)
        else:
            difference = mp.erfc(-x1) - mp.erfc(-x0)
        return mp.exp(-c) * mp.sqrt(mp.pi) / (2 * A) * difference


@pytest.mark.parametrize("case", GAUSSIAN_CASES, ids=[str(c) for c in GAUSSIAN_CASES])
def test_gaussian_integral(case):
    us, vs, ug, vg, t0, t1 = case
    profile = GaussianProfile(2.5, [us], [vs], [ug], [vg])
    value = profile.integral(np.array([t0]), np.array([t1]))[0]
    expected = 2.5 * mp_gaussian(*(mp.mpf(x) for x in case))
    # A feature of width w in t is resolved to about eps |t| / w only (t itself
    # is rounded): ~1e-10 for the sigma = 1e-6 case.
    rel = 1e-9 if abs(us) > 1e5 else 2e-13
    assert value == pytest.approx(float(expected), rel=rel, abs=1e-300)
    # value() is the integrand whose integral this is
    t = 0.5 * (t0 + t1)
    assert profile.value(np.array([t]))[0] == pytest.approx(
        2.5 * float(mp.exp(-((us * t + vs) ** 2 + (ug * t + vg) ** 2) / 2)), rel=1e-12, abs=1e-300)


def test_gaussian_integral_is_vectorized_over_rows_and_idx():
    rng = np.random.default_rng(1)
    us, vs, ug, vg = (rng.normal(0, 3, 50) for _ in range(4))
    profile = GaussianProfile(1.0, us, vs, ug, vg)
    t0, t1 = rng.uniform(0, 0.5, 50), rng.uniform(0.5, 1, 50)
    full = profile.integral(t0, t1)
    idx = np.array([7, 3, 3, 49])
    np.testing.assert_array_equal(profile.integral(t0[idx], t1[idx], idx), full[idx])
    for k in (0, 17, 33):
        expected = mp_gaussian(*(mp.mpf(float(x[k])) for x in (us, vs, ug, vg, t0, t1)))
        assert full[k] == pytest.approx(float(expected), rel=2e-13)


@pytest.mark.parametrize("w, phi", [(0.0, 0.4), (1e-12, 0.4), (3.0, -1.0), (2e3, -1e3), (-50.0, 30.0)])
def test_cosine_integral(w, phi):
    profile = CosineProfile([1.7], [w], [phi], [True])
    t0, t1 = 0.1, 0.6
    value = profile.integral(np.array([t0]), np.array([t1]))[0]
    expected = mp.quad(lambda t: 1.7 * (1 + mp.cos(w * t + phi)) / 2, mp.linspace(t0, t1, 60))
    assert value == pytest.approx(float(expected), rel=1e-11)


def test_linear_profile_clamps_rounding_below_zero():
    profile = LinearProfile([1.0], [-1.0 - 1e-15], [True])
    assert profile.value(np.array([1.0]))[0] == 0.0
    assert profile.integral(np.array([0.0]), np.array([1.0]))[0] == pytest.approx(0.5)
