"""bivar.core.ramp against mpmath quadrature."""
from __future__ import annotations

import mpmath as mp
import numpy as np
import pytest

from bivar.core.ramp import ramp_weights, segment_weights

EPS = np.finfo(np.float64).eps
REL_TOL = 8 * EPS  # the documented bound (the sweep found at most ~3.7 ulp)


def ramp_reference(a, b, dps=40):
    """F and B by tanh-sinh quadrature at ``dps`` digits."""
    with mp.workdps(dps):
        a = mp.mpf(float(a))
        b = mp.mpf(float(b))
        c = b - a

        def phi(x):
            return a * x + c * x * x / 2

        # The integrand falls off on the scale 1/max(a, b); subdividing there
        # keeps the quadrature at full precision for a, b up to 1e4 and more.
        pts = [mp.mpf(0)]
        h = 1 / max(a, b, mp.mpf(1))
        while h < 1:
            pts.append(h)
            h *= 4
        pts.append(mp.mpf(1))
        f = mp.quad(lambda x: (1 - x) * mp.exp(-phi(x)), pts)
        g = mp.quad(lambda x: x * mp.exp(-phi(x)), pts)
        return f, g


HARD = [
    (0.0, 0.0), (1.0, 1.0), (4.0, 4.0), (5.0, 5.0), (1e4, 1e4),
    (5.0, 5.0 + 1e-12), (5.0 + 1e-12, 5.0), (1e-3, 1e-3 + 1e-12), (1e4, 1e4 * (1 + 1e-12)),
    (1e-12, 0.0), (0.0, 1e-12), (0.0, 1e4), (1e4, 0.0), (30.0, 0.0), (0.0, 30.0),
    (0.5, 8.0), (8.0, 0.5), (3.9, 4.1), (4.1, 3.9), (4.0, 0.0), (0.0, 4.0),
    (np.nextafter(4.0, 5), 0.0), (0.0, np.nextafter(4.0, 5)),
    # either side of the series / closed-form switch at |b - a| = 2.5e-4
    (4.5, 4.5 + 2.5e-4), (4.5, 4.5 + 2.5001e-4), (4.5, 4.5 - 2.5e-4), (4.5, 4.5 - 2.5001e-4),
    (100.0, 100.0003), (1e3, 999.9997), (7.0, 7.1), (7.1, 7.0), (1e4, 1.0), (1.0, 1e4),
]


def _random_cases(n=60, seed=7):
    rng = np.random.default_rng(seed)
    la = 10 ** rng.uniform(-6, 4, n)
    lb = 10 ** rng.uniform(-6, 4, n)
    near = 10 ** rng.uniform(-3, 4, n)
    rel = np.sign(rng.uniform(-1, 1, n)) * 10 ** rng.uniform(-13, -1, n)
    ma = rng.uniform(0, 12, n)
    mb = rng.uniform(0, 12, n)
    return np.concatenate([la, near, ma]), np.concatenate([lb, near * (1 + rel), mb])


def _max_rel(a, b):
    f, g = ramp_weights(a, b)
    worst = 0.0
    for ai, bi, fi, gi in zip(np.ravel(a), np.ravel(b), np.ravel(f), np.ravel(g)):
        rf, rg = ramp_reference(ai, bi)
        worst = max(worst, float(abs((fi - rf) / rf)), float(abs((gi - rg) / rg)))
    return worst


def test_hard_cases():
    a, b = np.array(HARD).T
    err = _max_rel(a, b)
    assert err <= REL_TOL, f"max relative error {err:.3g}"


def test_random_cases():
    a, b = _random_cases()
    err = _max_rel(a, b)
    assert err <= REL_TOL, f"max relative error {err:.3g}"


def test_exponential_case_closed_form():
    a = np.array([0.0, 1e-8, 0.3, 2.0, 4.0, 4.5, 10.0, 700.0, 1e4])
    f, g = ramp_weights(a, a)
    with np.errstate(divide="ignore", invalid="ignore"):
        fe = np.where(a > 0, (a - 1 + np.exp(-a)) / a ** 2, 0.5)
        ge = np.where(a > 0, (1 - np.exp(-a) * (1 + a)) / a ** 2, 0.5)
    # the closed forms themselves cancel for small a: compare where they do not
    big = a >= 0.3
    np.testing.assert_allclose(f[big], fe[big], rtol=8 * EPS)
    np.testing.assert_allclose(g[big], ge[big], rtol=8 * EPS)
    assert f[0] == pytest.approx(0.5, rel=4 * EPS) and g[0] == pytest.approx(0.5, rel=4 * EPS)


def test_opacity_identity_on_many_values():
    # a F + b B = 1 - exp(-(a+b)/2): a check on a million values at once
    rng = np.random.default_rng(3)
    a = 10 ** rng.uniform(-4, 4, 1_000_000)
    b = np.where(rng.random(a.size) < 0.5, 10 ** rng.uniform(-4, 4, a.size), a * (1 + 1e-9 * rng.standard_normal(a.size)))
    f, g = ramp_weights(a, b)
    lhs = a * f + b * g
    rhs = -np.expm1(-0.5 * (a + b))
    np.testing.assert_allclose(lhs, rhs, rtol=2e-14)
    assert np.all(f >= g) and np.all(g > 0)


def test_continuity_across_regime_switches():
    # pairs of points 2e-14 apart straddling each switch must agree to ~1e-13
    pairs = []
    for a0 in [4.5, 50.0, 1e3]:
        for dc in [2.5e-4, -2.5e-4]:
            pairs.append((a0, a0 + dc - 1e-14, a0, a0 + dc + 1e-14))
    for b0 in [0.0, 2.0, 4.0]:
        pairs.append((4.0 - 1e-14, b0, 4.0 + 1e-14, b0))
        pairs.append((b0, 4.0 - 1e-14, b0, 4.0 + 1e-14))
    a1, b1, a2, b2 = np.array(pairs).T
    f1, g1 = ramp_weights(a1, b1)
    f2, g2 = ramp_weights(a2, b2)
    np.testing.assert_allclose(f1, f2, rtol=1e-13)
    np.testing.assert_allclose(g1, g2, rtol=1e-13)


def test_special_inputs_and_shapes():
    f, g = ramp_weights([np.inf, 1.0, np.inf, -1.0, np.nan], [1.0, np.inf, np.inf, 1.0, 1.0])
    np.testing.assert_array_equal(f[:3], 0.0)
    np.testing.assert_array_equal(g[:3], 0.0)
    assert np.all(np.isnan(f[3:])) and np.all(np.isnan(g[3:]))
    f, g = ramp_weights(np.ones((2, 3)), np.array([0.0, 1.0, 9.0]))
    assert f.shape == g.shape == (2, 3)
    with np.errstate(all="raise"):
        ramp_weights([1e300, 1e300, 0.0, 1e-300], [1e300, 0.0, 1e300, 0.0])


def test_segment_weights_scaling():
    sf, sb, d = 2.0, 5.0, 0.3
    wf, wb, tau = segment_weights(sf, sb, d)
    f, g = ramp_weights(sf * d, sb * d)
    assert wf == pytest.approx(d * f) and wb == pytest.approx(d * g)
    assert tau == pytest.approx(0.5 * d * (sf + sb))
