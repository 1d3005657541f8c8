"""The look-up tables: shipped files, exact references, evaluator errors."""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys

import mpmath as mp
import numpy as np
import pytest

from bivar.core import special as S
from bivar.core import tables as T
from bivar.core.ramp import ramp_weights
from bivar.doctor import avx512_off
from support import ROOT

LUT = ROOT / "addon" / "lut"
META = json.loads((LUT / "tables.json").read_text())


def _generator():
    spec = importlib.util.spec_from_file_location("bivar_lut_generate", LUT / "generate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GEN = _generator()


@pytest.fixture(scope="module")
def shipped():
    return {name: np.load(LUT / spec.file) for name, spec in GEN.SPECS.items()}


def bound(table, mode, *keys):
    node = (META["tables"][table] if table in META["tables"] else META[table])["error_bound"][mode]
    for k in keys:
        node = node[k]
    return node


# --- files ------------------------------------------------------------------

@pytest.mark.parametrize("name", ["special", "ramp", "gauss", "sine"])
def test_shipped_table_matches_generator(shipped, name):
    # The recipe (description, builder code, constants) is unchanged ...
    assert META["tables"][name]["recipe_sha256"] == GEN.recipe_digest(name), \
        f"the generator of lut/{GEN.SPECS[name].file} changed: run python addon/lut/generate.py"
    # ... and the values agree up to this CPU's rounding (see GEN.rebuild_tolerance).
    fresh = GEN.BUILDERS[name]()
    assert fresh.dtype == np.float32
    assert GEN.same_table(shipped[name], fresh, name, META["tables"]), \
        f"lut/{GEN.SPECS[name].file} is stale: run python addon/lut/generate.py"


def test_rebuild_check_passes_without_avx512():
    """The machine kind this suite runs on comes with and without AVX-512: the check must not care.

    numpy's AVX-512 exp/log round differently from its AVX2 ones (the issue's
    machine: 24k gauss entries differ, by at most 3.6e-12); the child process
    rebuilds every table with AVX-512 switched off and runs the shipped check.
    """
    env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=avx512_off())
    done = subprocess.run([sys.executable, str(LUT / "generate.py"), "--check"], env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "match the generator" in done.stdout


def test_check_still_catches_real_changes(shipped, monkeypatch):
    gauss = shipped["gauss"]
    tol = GEN.rebuild_tolerance("gauss", gauss, META["tables"])
    # rounding noise of the size seen across CPUs passes; one entry moved by a
    # hundredth of the table's error bound does not
    assert GEN.same_table(gauss, (gauss.astype(np.float64) + 4e-12).astype(np.float32), "gauss", META["tables"])
    moved = gauss.copy()
    moved[300, 100, 0] += 1e-2 * bound("gauss", "exact_weights", "Q")
    assert not GEN.same_table(gauss, moved, "gauss", META["tables"])
    assert np.max(tol) < 1e-2 * bound("gauss", "exact_weights", "Q")
    # the recipe digest follows parameters, constants and helper functions
    before = {name: GEN.recipe_digest(name) for name in GEN.BUILDERS}
    monkeypatch.setattr(T, "_TWO_PI", 6.3)
    assert GEN.recipe_digest("sine") != before["sine"]
    monkeypatch.undo()
    monkeypatch.setattr(T, "_gauss_blend", T._sine_ln_blend)
    assert GEN.recipe_digest("gauss") != before["gauss"]
    assert GEN.recipe_digest("ramp") == before["ramp"]
    monkeypatch.undo()
    monkeypatch.setattr(T, "SPECIAL", T.TableSpec("special", "special.npy", (4096, 4), {"K": 5.0}))
    monkeypatch.setattr(GEN, "SPECS", dict(GEN.SPECS, special=T.SPECIAL))
    assert GEN.recipe_digest("special") != before["special"]


def test_tables_json_describes_the_files(shipped):
    desc = GEN.describe()
    for name, tab in shipped.items():
        entry = META["tables"][name]
        assert entry["shape"] == list(tab.shape) == list(GEN.SPECS[name].shape)
        assert entry["params"] == GEN.SPECS[name].params
        assert {k: v for k, v in entry.items() if k not in GEN.MEASURED_KEYS} == \
            json.loads(json.dumps(desc[name]))
        # Small tables; the F/B ramp, which the GPU passes read most, gets
        # 1024^2 texels (8 MB) for a relative error of a few 1e-6.
        assert tab.nbytes <= (8.4e6 if name == "ramp" else 4.2e6) and np.all(np.isfinite(tab))


# --- texture emulation --------------------------------------------------------

def test_bilinear_emulation_is_exact_on_bilinear_data():
    h, w = 7, 11
    j, i = np.mgrid[0:h, 0:w]
    tex = (1.0 + 2.0 * i + 3.0 * j + 0.5 * i * j).astype(np.float32)
    rng = np.random.default_rng(0)
    x = rng.uniform(0, w - 1, 1000)
    y = rng.uniform(0, h - 1, 1000)
    got = T.sample_2d(tex, (x + 0.5) / w, (y + 0.5) / h)
    # float32 coordinates limit the position to ~1e-7 of the texture size
    np.testing.assert_allclose(got, 1 + 2 * x + 3 * y + 0.5 * x * y, rtol=0, atol=1e-4)
    # texel centres return texels (to float32 coordinate rounding); outside
    # clamps to the edge
    np.testing.assert_allclose(T.sample_2d(tex, T.texcoord(np.array([0.0, 1.0]), w),
                                           T.texcoord(np.array([0.0, 1.0]), h)), tex[[0, -1], [0, -1]],
                               rtol=1e-6)
    assert T.sample_2d(tex, -3.0, 5.0) == tex[-1, 0]
    assert T.sample_1d(np.arange(4.0), T.texcoord(1 / 3, 4)) == pytest.approx(1.0, abs=1e-6)


# --- exact references against mpmath ---------------------------------------------

def _mp_decay(P, t, upper):
    P, t = mp.mpf(P), mp.mpf(t)
    f = lambda x: mp.exp(-P * (mp.erf(x) - mp.erf(t))) - mp.exp(-P * mp.erfc(t))  # noqa: E731
    pts = list(mp.linspace(t, upper, 40))
    rate = P * 2 / mp.sqrt(mp.pi) * mp.exp(-t * t)
    pts[1:1] = [t + c / rate for c in (0.1, 0.3, 1, 3, 10) if c / rate < pts[1] - t]
    return mp.quad(f, pts)


def _pts_towards(t, P):
    """Subdivision of [0, t] refined towards t, where exp(-P (erf t - erf y)) lives."""
    rate = P * 2 / mp.sqrt(mp.pi) * mp.exp(-t * t)
    pts = [t - c / rate for c in (10, 3, 1, 0.3, 0.1) if c / rate < t]
    return [mp.mpf(0)] + list(mp.linspace(0, t, 30))[1:-1] + pts + [t] if not pts else \
        sorted(set([mp.mpf(0)] + list(mp.linspace(0, pts[0], 30)) + pts + [t]))


@mp.workdps(30)
def test_gauss_exact_against_mpmath():
    for P, t in [(1e-6, 0.0), (1.0, 0.0), (1e3, 0.5), (1e5, 3.0), (1e12, 0.1), (0.3, 3.9), (1e8, 4.0)]:
        q = T.gauss_decay_exact(P, t)
        assert abs(q - _mp_decay(P, t, max(t, 0) + 9)) <= 1e-12 * q, (P, t)
    for P, t in [(1e-3, 2.0), (1.0, 1.0), (50.0, 3.5), (1e6, 0.2), (1e4, 3.9)]:
        r = T.gauss_rise_exact(P, t)
        Pm, tm = mp.mpf(P), mp.mpf(t)
        ref = mp.quad(lambda y: mp.exp(-Pm * (mp.erf(tm) - mp.erf(y))), _pts_towards(tm, Pm))
        assert abs(r - ref) <= 1e-12 * r, (P, t)


@mp.workdps(30)
def test_segment_exact_against_mpmath():
    rng = np.random.default_rng(11)
    for _ in range(10):
        peak, A = 10 ** rng.uniform(-2, 3), 10 ** rng.uniform(-2, 1.5)
        b, e = np.sort(rng.uniform(-4, 4, 2))
        W, tau = T.gaussian_segment_exact(peak, A, b, (e - b) / A)
        P = mp.mpf(peak) * mp.sqrt(mp.pi) / 2 / A
        ref = mp.quad(lambda x: mp.exp(-P * (mp.erf(x) - mp.erf(b))), list(mp.linspace(b, e, 30))) / A
        assert abs(W - ref) <= 1e-11 * ref
        assert abs(tau - P * (mp.erf(e) - mp.erf(b))) <= 1e-12 * tau
    for _ in range(10):
        k, om = 10 ** rng.uniform(-3, 4), 10 ** rng.uniform(-1, 1)
        a, b = np.sort(rng.uniform(0, 2 * np.pi, 2))
        W, tau = T.sine_segment_exact(2 * k * om, om, a, (b - a) / om)
        G = lambda x: x - mp.sin(x)  # noqa: E731
        ref = mp.quad(lambda x: mp.exp(-k * (G(x) - G(a))), list(mp.linspace(a, b, 20))) / om
        assert abs(W - ref) <= 1e-11 * ref
        assert abs(tau - k * (G(b) - G(a))) <= 1e-12 * tau


def test_gaussian_paper_params_reproduce_the_widget():
    rng = np.random.default_rng(5)
    n = 200
    sf, sb, gf, gb = rng.uniform(0, 1, (4, n))
    D = rng.uniform(0.01, 2, n)
    center, sigma, amax = (0.5, 0.4), (0.1, 0.3), 7.0
    A, B, C, P = T.gaussian_paper_params(sf, sb, gf, gb, D, center, sigma, amax)
    lam = rng.uniform(0, 1, n) * D
    s = sf + (sb - sf) * lam / D
    g = gf + (gb - gf) * lam / D
    direct = amax * np.exp(-0.5 * ((s - center[0]) / sigma[0]) ** 2 - 0.5 * ((g - center[1]) / sigma[1]) ** 2)
    np.testing.assert_allclose(amax * np.exp(-((A * lam + B) ** 2 + C)), direct, rtol=1e-10)
    np.testing.assert_allclose(P, amax * np.sqrt(np.pi) / 2 * np.exp(-C) / A)


# --- evaluator errors within the documented bounds ------------------------------

MODES = list(GEN.WEIGHT_MODES.items())


@pytest.mark.parametrize("mode,bits", MODES)
def test_special_lookup_error(shipped, mode, bits):
    rng = np.random.default_rng(101)
    x = np.concatenate([rng.uniform(-8, 8, 50_000), 10 ** rng.uniform(-8, 4, 20_000),
                        -(10 ** rng.uniform(-8, 1.4, 20_000))])
    got = T.special_lookup(shipped["special"], x, bits)
    for name in ("erfcx", "ierfcx", "dawson", "dawson1", "erf", "erfc"):
        err = GEN._rel(got[name], getattr(S, name)(x))
        assert err <= bound("special", mode, name), (name, err)


@pytest.mark.parametrize("mode,bits", MODES)
def test_ramp_lookup_error(shipped, mode, bits):
    rng = np.random.default_rng(102)
    for lim in (1e2, 1e3, 1e6):
        n = 50_000
        a = np.concatenate([rng.uniform(0, 4, n), 10 ** rng.uniform(-6, np.log10(lim), n)])
        b = np.concatenate([rng.uniform(0, 4, n), 10 ** rng.uniform(-6, np.log10(lim), n)])
        b = b[rng.permutation(b.size)]
        F, B = ramp_weights(a, b)
        f, g = T.ramp_lookup(shipped["ramp"], a, b, bits)
        lims = bound("ramp", mode, f"a,b<={lim:g}")
        assert np.max(np.abs(f - F)) <= lims["abs_F"]
        assert np.max(np.abs(g - B)) <= lims["abs_B"]
        assert np.max(np.abs(a * (f - F)) + np.abs(b * (g - B))) <= lims["weighted |a dF| + |b dB|"]


@pytest.mark.parametrize("mode,bits", MODES)
def test_gauss_lookup_and_segment_error(shipped, mode, bits):
    rng = np.random.default_rng(103)
    gp = T.GAUSS.params
    t = rng.uniform(0, gp["t_max"], 8000)
    l = rng.uniform(gp["l_min"], gp["l_max"], 8000)
    P = T._gauss_P(t, l)
    q, r = T.gauss_lookup(shipped["gauss"], shipped["special"], P, t, bits)
    assert np.max(np.abs(np.log(q / T.gauss_decay_exact(P, t)))) <= bound("gauss", mode, "Q")
    assert np.max(np.abs(np.log(r / T.gauss_rise_exact(P, t)))) <= bound("gauss", mode, "R")
    segs = GEN._gauss_segments(rng)
    wx, tx = T.gaussian_segment_exact(*segs)
    w, tau = T.gaussian_segment(shipped["gauss"], shipped["special"], shipped["ramp"], *segs, weight_bits=bits)
    assert np.max(np.abs(w - wx) / wx) <= bound("gauss", mode, "segment W")
    assert np.max(np.abs(tau - tx) / tx) <= bound("gauss", mode, "segment tau")


@pytest.mark.parametrize("mode,bits", MODES)
def test_sine_lookup_and_segment_error(shipped, mode, bits):
    rng = np.random.default_rng(104)
    sp = T.SINE.params
    th = rng.uniform(0, 2 * np.pi, 8000)
    k = np.exp(rng.uniform(sp["l_min"], sp["l_max"], 8000))
    s = T.sine_lookup(shipped["sine"], k, th, bits)
    assert np.max(np.abs(np.log(s / T.sine_exact(k, th)))) <= bound("sine", mode, "S")
    segs = GEN._sine_segments(rng)
    wx, tx = T.sine_segment_exact(*segs)
    w, tau = T.sine_segment(shipped["sine"], *segs, weight_bits=bits)
    assert np.max(np.abs(w - wx) / wx) <= bound("sine", mode, "segment W")
    assert np.max(np.abs(tau - tx) / np.maximum(tx, 1e-300)) <= max(bound("sine", mode, "segment tau"), 1e-13)


def test_segment_evaluators_edge_cases(shipped):
    g, sp, rp, sn = shipped["gauss"], shipped["special"], shipped["ramp"], shipped["sine"]
    # A = 0: the Gaussian is constant along the segment
    w, tau = T.gaussian_segment(g, sp, rp, 2.0, 0.0, 0.5, 3.0)
    wx, tx = T.gaussian_segment_exact(2.0, 0.0, 0.5, 3.0)
    assert w == pytest.approx(wx, rel=2e-4) and tau == pytest.approx(tx, rel=1e-6)
    # zero peak: transparent
    w, tau = T.gaussian_segment(g, sp, rp, 0.0, 1.0, -1.0, 2.0)
    assert w == pytest.approx(2.0, rel=1e-6) and tau == 0.0
    # huge P (nearly tangent ray through an opaque core): no overflow, no nan
    w, tau = T.gaussian_segment(g, sp, rp, 1e4, 1e-3, -0.5, 1e3)
    wx, _ = T.gaussian_segment_exact(1e4, 1e-3, -0.5, 1e3)
    assert np.isfinite(w) and w == pytest.approx(wx, rel=1e-3)
    # omega = 0: constant extinction inside the lobe
    w, tau = T.sine_segment(sn, 3.0, 0.0, 1.0, 2.0)
    sig = 1.5 * (1 - np.cos(1.0))
    assert w == pytest.approx(-np.expm1(-sig * 2.0) / sig) and tau == pytest.approx(sig * 2.0)


def test_triangle_part_matches_ramp(shipped):
    rng = np.random.default_rng(105)
    sf, sb = 10 ** rng.uniform(-3, 2, (2, 1000))
    length = rng.uniform(0.01, 1, 1000)
    wf, wb, tau = T.triangle_part(shipped["ramp"], sf, sb, length)
    F, B = ramp_weights(sf * length, sb * length)
    scale = length * (F + B)
    assert np.max(np.abs(wf - length * F) / scale) <= bound("ramp", "exact_weights", "a,b<=1000", "rel_to_F+B")
    np.testing.assert_allclose(tau, 0.5 * length * (sf + sb))


# --- 1D pre-integration ----------------------------------------------------

TF = GEN.EXAMPLE_TF


@mp.workdps(25)
def _mp_preint(knots, rgba, sf, sb, D):
    """Reference by one quadrature per channel, with the optical depth in
    closed form (piecewise quadratic in l between knot crossings)."""
    rgba = np.asarray(rgba, dtype=float)
    sf, sb, D = mp.mpf(sf), mp.mpf(sb), mp.mpf(D)

    def tf(s):
        s = min(max(s, mp.mpf(knots[0])), mp.mpf(knots[-1]))
        j = max(i for i in range(len(knots) - 1) if s >= knots[i]) if s < knots[-1] else len(knots) - 2
        w = (s - knots[j]) / (mp.mpf(knots[j + 1]) - knots[j])
        return [rgba[j, c] * (1 - w) + rgba[j + 1, c] * w for c in range(4)]

    def s_of(l):
        return sf + (sb - sf) * l / D

    brk = [mp.mpf(0), D]
    if sb != sf:
        brk += [(k - sf) / (sb - sf) * D for k in knots if 0 < (k - sf) / (sb - sf) < 1]
    brk = sorted(brk)
    # extinction is linear on each [brk[i], brk[i+1]]: integrate it exactly
    cum = [mp.mpf(0)]
    for p, q in zip(brk[:-1], brk[1:]):
        cum.append(cum[-1] + (q - p) * (tf(s_of(p))[3] + tf(s_of(q))[3]) / 2)

    def tau(l):
        i = max(i for i in range(len(brk) - 1) if l >= brk[i]) if l < D else len(brk) - 2
        p, q = brk[i], brk[i + 1]
        a0, a1 = tf(s_of(p))[3], tf(s_of(q))[3]
        x = l - p
        return cum[i] + a0 * x + (a1 - a0) * x * x / (2 * (q - p))

    col = [mp.quad(lambda l: tf(s_of(l))[c] * tf(s_of(l))[3] * mp.exp(-tau(l)), brk) for c in range(3)]
    return np.array([float(v) for v in col] + [float(1 - mp.exp(-tau(D)))])


def test_preintegrate_1d_exact_against_mpmath():
    cases = [(0.1, 0.9, 0.7), (0.9, 0.1, 0.7), (0.3, 0.3, 0.5), (-0.2, 1.3, 2.0), (0.6, 0.55, 0.2)]
    got = T.preintegrate_1d_exact(TF["s"], TF["rgba"], 1.0, *np.array(cases).T)
    for c, g in zip(cases, got):
        np.testing.assert_allclose(g, _mp_preint(TF["s"], TF["rgba"], *c), rtol=0, atol=1e-14)
    # unit_distance scales the extinction
    a = T.preintegrate_1d_exact(TF["s"], TF["rgba"], 2.0, 0.2, 0.8, 1.0)
    b = T.preintegrate_1d_exact(TF["s"], TF["rgba"], 1.0, 0.2, 0.8, 0.5)
    np.testing.assert_allclose(a, b, atol=1e-15)


@pytest.mark.parametrize("mode,bits", MODES)
def test_preintegrate_1d_table_error(mode, bits):
    pre = T.preintegrate_1d(TF["s"], TF["rgba"], 1.0, GEN.PREINT_RESOLUTION, d_max=1.0)
    assert pre.table.shape == (GEN.PREINT_RESOLUTION[1],) + (GEN.PREINT_RESOLUTION[0],) * 2 + (4,)
    rng = np.random.default_rng(106)
    sf, sb, d = rng.uniform(0, 1, (3, 50_000))
    ex = T.preintegrate_1d_exact(TF["s"], TF["rgba"], 1.0, sf, sb, d)
    got = T.preint_1d_lookup(pre, sf, sb, d, bits)
    assert np.max(np.abs(got[:, :3] - ex[:, :3])) <= bound("preintegrate_1d", mode, "rgb")
    assert np.max(np.abs(got[:, 3] - ex[:, 3])) <= bound("preintegrate_1d", mode, "alpha")
    # grid points are exact up to float32
    k, j, i = 5, 17, 99
    s = np.linspace(pre.s_min, pre.s_max, pre.table.shape[1])
    dd = np.linspace(0, pre.d_max, pre.table.shape[0])
    np.testing.assert_allclose(pre.table[k, j, i],
                               T.preintegrate_1d_exact(TF["s"], TF["rgba"], 1.0, s[i], s[j], dd[k]), atol=1e-7)
