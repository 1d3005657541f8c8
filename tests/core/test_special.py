"""bivar.core.special against mpmath at 50+ digits."""
from __future__ import annotations

import importlib.util

import mpmath as mp
import numpy as np
import pytest

from bivar.core import special as S
from support import ROOT

EPS = np.finfo(np.float64).eps  # 2.22e-16
# The documented bound: a few ulps of relative error (the sweep in
# addon/lut/README.md found at most ~4.1 ulps).
REL_TOL = 6 * EPS
TINY = np.finfo(np.float64).tiny
FMAX = np.finfo(np.float64).max


def _series(x, sign, first, n=14):
    """sum_k first_k, with term ratio sign*(2k+first)/(2x^2): asymptotic tails."""
    s, term = mp.mpf(0), mp.mpf(1)
    for k in range(n):
        s += term
        term *= sign * (2 * k + first) / (2 * x * x)
    return s


def reference(name, x):
    """The exact value (to ~50 digits) of ``name`` at the float ``x``."""
    with mp.workdps(60):
        x = mp.mpf(float(x))
        big = abs(x) > 1e6  # mpmath's own series give up far out; use asymptotics
        sqpi = mp.sqrt(mp.pi)
        if name == "erf":
            return mp.sign(x) if big else mp.erf(x)
        if name == "erfc":
            if big:
                return mp.mpf(0) if x > 0 else mp.mpf(2)
            return mp.erfc(x)
        if name == "erfcx":
            if big:
                return _series(x, -1, 1) / (x * sqpi) if x > 0 else mp.inf
            return mp.exp(x * x) * mp.erfc(x)
        if name == "ierfcx":
            if big:
                return _series(x, -1, 3) / (2 * sqpi * x * x) if x > 0 else mp.inf
            return 1 / sqpi - x * mp.exp(x * x) * mp.erfc(x)
        if name == "dawson":
            if big:
                return _series(x, 1, 1) / (2 * x)
            return sqpi / 2 * mp.exp(-x * x) * mp.erfi(x)
        if name == "dawson1":
            if big:
                return _series(x, 1, 3) / (4 * x * x)
            if abs(x) < mp.mpf("1e-30"):
                return x * x / 2
            with mp.workdps(130):  # the closed form cancels at both ends
                return x * sqpi / 2 * mp.exp(-x * x) * mp.erfi(x) - (1 - mp.exp(-x * x)) / 2
    raise ValueError(name)


def _grid():
    lin = np.linspace(-30.0, 30.0, 1201)
    lg = np.logspace(-300, 300, 241)
    # the piece boundaries of the expansions and their float neighbours
    edges = np.array([0.5, 1.0, 2.0, 3.5, 4.0, 6.0, 26.5, 26.62, 27.0, 1e5, 1e16, 1e300])
    edges = np.concatenate([edges, np.nextafter(edges, 0), np.nextafter(edges, np.inf)])
    rnd = np.random.default_rng(1).uniform(-8, 8, 300)
    x = np.concatenate([lin, lg, -lg, edges, -edges, rnd, [0.0, 1e-300, 5e-324, 1e-10]])
    return np.unique(x)


GRID = _grid()
NAMES = ["erf", "erfc", "erfcx", "ierfcx", "dawson", "dawson1"]


def max_rel_error(name, xs):
    got = getattr(S, name)(xs)
    worst = 0.0
    for x, y in zip(xs, got):
        r = reference(name, x)
        if abs(r) > FMAX:
            assert np.isposinf(y), (name, x, y)
            continue
        if abs(r) < TINY:
            # subnormal results keep only absolute accuracy
            assert abs(y - float(r)) <= 4e-323, (name, x, y, r)
            continue
        assert np.isfinite(y), (name, x, y, r)
        worst = max(worst, float(abs((mp.mpf(float(y)) - r) / r)))
    return worst


@pytest.mark.parametrize("name", NAMES)
def test_accuracy_dense_grid(name):
    err = max_rel_error(name, GRID)
    assert err <= REL_TOL, f"{name}: max relative error {err:.3g} ({err / EPS:.2f} ulp)"


def test_special_values():
    inf, nan = np.inf, np.nan
    assert S.erf(0.0) == 0.0 and np.signbit(S.erf(-0.0))
    assert S.erf(inf) == 1.0 and S.erf(-inf) == -1.0
    assert S.erfc(inf) == 0.0 and S.erfc(-inf) == 2.0 and S.erfc(0.0) == 1.0
    assert S.erfcx(0.0) == 1.0 and S.erfcx(inf) == 0.0 and S.erfcx(-inf) == inf
    assert S.ierfcx(inf) == 0.0 and S.ierfcx(-inf) == inf
    assert S.dawson(inf) == 0.0 and S.dawson(-inf) == -0.0 and S.dawson(0.0) == 0.0
    assert S.dawson1(inf) == 0.0 and S.dawson1(-inf) == 0.0 and S.dawson1(0.0) == 0.0
    for name in NAMES:
        assert np.isnan(getattr(S, name)(nan)), name
    # tiny arguments keep full relative accuracy
    assert S.erf(1e-300) == pytest.approx(1.1283791670955126e-300, rel=2 * EPS)
    assert S.dawson(-1e-300) == pytest.approx(-1e-300, rel=2 * EPS)
    assert S.dawson1(1e-100) == pytest.approx(5e-201, rel=2 * EPS)


def test_erfcx_overflows_only_where_exact_value_does():
    # 2 exp(x^2) reaches the float64 maximum at |x| = 26.6287...
    assert np.isfinite(S.erfcx(-26.628))
    assert S.erfcx(-26.628) > 1e308
    assert np.isposinf(S.erfcx(-26.629))
    assert np.isfinite(S.ierfcx(-26.55)) and np.isposinf(S.ierfcx(-26.7))
    with np.errstate(all="raise"):  # no warnings either
        S.erfcx(np.array([-40.0, -26.7, 1e300, 27.0]))
        S.erfc(np.array([-40.0, 40.0, 1e300]))


def test_large_arguments():
    for x in [27.0, 1e5, 1e300]:
        assert S.erfcx(x) == pytest.approx(float(reference("erfcx", x)), rel=REL_TOL)
        assert S.dawson(x) == pytest.approx(float(reference("dawson", x)), rel=REL_TOL)
    assert S.erfc(1e300) == 0.0 and S.erf(1e300) == 1.0


@mp.workdps(50)
def test_exp_x2():
    xs = np.concatenate([np.linspace(0, 26.6, 400), [26.64, 27.3]])
    for x, y in zip(xs, S.exp_x2(xs)):
        r = mp.exp(mp.mpf(float(x)) ** 2)
        if r > FMAX:
            assert np.isposinf(y)
        else:
            assert abs((y - r) / r) <= 3 * EPS, x
    for x, y in zip(xs, S.exp_x2(xs, -1.0)):
        r = mp.exp(-mp.mpf(float(x)) ** 2)
        if r > TINY:
            assert abs((y - r) / r) <= 3 * EPS, x


def test_shapes_and_scalars():
    x = np.linspace(-3, 3, 12).reshape(3, 4)
    for name in NAMES:
        f = getattr(S, name)
        assert f(x).shape == (3, 4)
        assert f(x[:0]).shape == (0, 4)
        assert np.ndim(f(0.7)) == 0
        assert f([0.7]).shape == (1,)


def test_identities():
    x = np.random.default_rng(2).uniform(-6, 6, 2000)
    np.testing.assert_allclose(S.erf(x) + S.erfc(x), 1.0, rtol=0, atol=4 * EPS)
    np.testing.assert_allclose(S.erf(-x), -S.erf(x), rtol=0, atol=0)
    np.testing.assert_allclose(S.dawson(-x), -S.dawson(x), rtol=0, atol=0)


def test_coefficients_match_a_fresh_fit():
    spec = importlib.util.spec_from_file_location("fit_special", ROOT / "addon" / "lut" / "fit_special.py")
    fit = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(fit)
    text = (ROOT / "addon" / "core" / "special.py").read_text()
    block = fit.generate_block()
    assert block in text, "special.py coefficients differ from addon/lut/fit_special.py; rerun it"
