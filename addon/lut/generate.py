"""Build, measure and check the look-up tables that the GPU path reads.

Usage::

    python addon/lut/generate.py            # rebuild addon/lut/*.npy and addon/lut/tables.json
    python addon/lut/generate.py --check    # rebuild in memory, compare with the shipped files

Every value comes from the numpy-only core (``bivar.core.special``,
``bivar.core.ramp`` and the Gauss-Legendre quadrature in
``bivar.core.tables``); mpmath is not used here (the tests compare the core
with mpmath).  The maximum interpolation errors written to tables.json are
measured by comparing each table's GPU-style evaluator (texel centres, clamp
to edge, bilinear weights, float32 texels) with the exact function at a fixed
pseudo-random set of off-grid points; ``error_bound`` is 1.5 times the
measured maximum, rounded up, and is what the tests hold the evaluators to.
"""
from __future__ import annotations

import argparse
import ast
import hashlib
import inspect
import json
import math
import sys
import textwrap
import types
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]  # addon/lut/ -> the repository

try:
    import bivar  # noqa: F401  (installed, e.g. pip install -e .)
except ImportError:  # a bare checkout: map the package name onto addon/
    import importlib.util

    _spec = importlib.util.spec_from_file_location("bivar", ROOT / "addon" / "__init__.py",
                                                   submodule_search_locations=[str(ROOT / "addon")])
    _mod = importlib.util.module_from_spec(_spec)
    sys.modules["bivar"] = _mod
    _spec.loader.exec_module(_mod)

from bivar.core import special as S  # noqa: E402
from bivar.core import tables as T  # noqa: E402
from bivar.core.ramp import ramp_weights  # noqa: E402

TEXCOORD = "(0.5 + (n - 1) * p) / n for grid value p in [0, 1] on n texels"
WEIGHT_MODES = {"exact_weights": None, "hw_8bit_weights": 8}

# The spec's example transfer1d, used to measure preintegrate_1d.
EXAMPLE_TF = {"s": [0.0, 0.5, 1.0], "rgba": [[0, 0, 0, 0], [1, 0.4, 0, 4], [1, 1, 1, 0]]}
PREINT_RESOLUTION = (128, 32)


def _bound(x):
    """1.5 x, rounded up to two significant digits."""
    if x <= 0 or not math.isfinite(x):
        return x
    y = 1.5 * x
    e = math.floor(math.log10(y)) - 1
    return math.ceil(y / 10 ** e) * 10 ** e


def _rel(got, ref):
    ok = np.isfinite(ref) & (np.abs(ref) > 1e-300)
    return float(np.max(np.abs(got[ok] - ref[ok]) / np.abs(ref[ok])))


# ---------------------------------------------------------------------------
# table descriptions
# ---------------------------------------------------------------------------

def describe():
    K = T.SPECIAL.params["K"]
    k = T.RAMP.params["k"]
    g = T.GAUSS.params
    s = T.SINE.params
    return {
        "special": {
            "file": T.SPECIAL.file, "dtype": "float32", "shape": list(T.SPECIAL.shape),
            "dimension": 1, "filter": "linear",
            "params": dict(T.SPECIAL.params),
            "axes": {"u": {"argument": "x >= 0 (|x| for negative x)",
                           "grid": f"p = x / (x + {K:g})", "inverse": f"x = {K:g} p / (1 - p)",
                           "range": "[0, inf]; p = 1 is x = inf"}},
            "texcoord": TEXCOORD,
            "channels": [f"(x+{K:g}) erfcx(x)", f"(x+{K:g})^2 ierfcx(x)",
                         f"dawson(x) (x^2+{K:g}^2)/x", f"dawson1(x) (x^2+{K:g}^2)^2/x^2"],
            "reconstruct": {
                "erfcx": f"c0/(x+{K:g})", "ierfcx": f"c1/(x+{K:g})^2",
                "dawson": f"c2 x/(x^2+{K:g}^2)", "dawson1": f"c3 x^2/(x^2+{K:g}^2)^2",
                "erfc": "exp(-x^2) erfcx(x)", "erf": "1 - erfc(x), Maclaurin series for |x| < 0.5",
                "negative x": "erfcx(-x) = 2 exp(x^2) - erfcx(x); ierfcx(-x) = 1/sqrt(pi) + x erfcx(-x); "
                              "dawson odd; dawson1 even; erfc(-x) = 2 - erfc(x)",
            },
            "outside": "covers the whole real line",
        },
        "ramp": {
            "file": T.RAMP.file, "dtype": "float32", "shape": list(T.RAMP.shape),
            "dimension": 2, "filter": "bilinear",
            "params": dict(T.RAMP.params),
            "axes": {
                "u": {"argument": "a = sigma_f D (front optical thickness)",
                      "grid": f"p = 1 - 1/sqrt(1 + a/{k:g})", "inverse": f"a = {k:g} (1/(1-p)^2 - 1)",
                      "range": "[0, inf]; p = 1 is a = inf"},
                "v": {"argument": "b = sigma_b D (back optical thickness)",
                      "grid": f"p = 1 - 1/sqrt(1 + b/{k:g})", "inverse": f"b = {k:g} (1/(1-p)^2 - 1)",
                      "range": "[0, inf]; p = 1 is b = inf"},
            },
            "texcoord": TEXCOORD,
            "channels": ["(1 + a) F(a, b)", "(1 + b) B(a, b)"],
            "reconstruct": {"F": "c0 / (1 + a)", "B": "c1 / (1 + b)",
                            "a F": "c0 a/(1+a)", "b B": "c1 b/(1+b)",
                            "part colour": "D (q_f F + q_b B)", "part opacity": "1 - exp(-(a + b)/2)"},
            "outside": "covers [0, inf]^2; the corner a, b -> inf is direction dependent and stored as the a^2 >> b limit",
        },
        "gauss": {
            "file": T.GAUSS.file, "dtype": "float32", "shape": list(T.GAUSS.shape),
            "dimension": 2, "filter": "bilinear",
            "params": dict(g),
            "axes": {
                "u": {"argument": "t >= 0 (t = A l + B, mirrored for the rising side)",
                      "grid": f"p = t / {g['t_max']:g}", "range": f"[0, {g['t_max']:g}], clamped"},
                "v": {"argument": "l = ln(P erf'(t)) = ln P + ln(2/sqrt(pi)) - t^2",
                      "grid": f"p = (l - ({g['l_min']:g})) / ({g['l_max']:g} - ({g['l_min']:g}))",
                      "range": f"[{g['l_min']:g}, {g['l_max']:g}], clamped"},
            },
            "texcoord": TEXCOORD,
            "channels": ["ln(Q / Qa)", "ln(R / Ra)"],
            "definitions": {
                "Q": "int_t^inf [exp(-P (erf x - erf t)) - exp(-P erfc t)] dx",
                "R": "int_0^t exp(-P (erf t - erf y)) dy",
                "Qa": "1 / (1 / (e^l (sqrt(pi)/2) ierfcx(t)) + e^l)",
                "Ra": "(1 - exp(-t e^l)) / e^l",
                "segment, 0 <= b <= e": "int_b^e exp(-P (erf x - erf b)) dx = Q(b) - exp(-P (erf e - erf b)) Q(e) + (e - b) exp(-P erfc b)",
                "segment, b <= e <= 0": "R(-b) - exp(-P (erf(-b) - erf(-e))) R(-e)",
                "paper": "exp(P erf B) (T(P, E) - T(P, B)) with T(P, t) = int_0^t exp(-P erf x) dx equals the above",
            },
            "outside": "l outside its range: Qa, Ra are the exact P -> 0 and P -> inf limits, so the clamped "
                       "value is exact to the stored precision; t > t_max reads the t_max column "
                       "(the Gaussian's extinction there is below exp(-t_max^2) of its peak)",
        },
        "sine": {
            "file": T.SINE.file, "dtype": "float32", "shape": list(T.SINE.shape),
            "dimension": 2, "filter": "bilinear",
            "params": dict(s),
            "axes": {
                "u": {"argument": "lobe phase th in [0, 2 pi] (th = pi at the band's peak)",
                      "grid": f"p = 1/2 + ln(((1 - tanh c) + r tanh c) / ((1 + tanh c) - r tanh c)) / (4 c), r = th/pi, c = {s['c']:g}",
                      "inverse": f"th = pi (1 + tanh(c (2p - 1)) / tanh c), c = {s['c']:g}",
                      "range": "[0, 2 pi]"},
                "v": {"argument": "l = ln k, k = sigma_max / (2 omega)",
                      "grid": f"p = (l - ({s['l_min']:g})) / ({s['l_max']:g} - ({s['l_min']:g}))",
                      "range": f"[{s['l_min']:g}, {s['l_max']:g}], clamped"},
            },
            "texcoord": TEXCOORD,
            "channels": ["ln(S / Sa)"],
            "definitions": {
                "S": "int_th^{2 pi} exp(-k (G(x) - G(th))) dx, G(x) = x - sin x",
                "Sa": "1 / (1/(2 pi - th) + k (1 - cos th) + c3 k / (1 + k)^(2/3)), c3 = 1/(Gamma(4/3) 6^(1/3))",
                "segment": "int_th0^th1 exp(-k (G - G(th0))) = S(th0) - exp(-k (G(th1) - G(th0))) S(th1)",
            },
            "outside": "k outside its range: the clamped value tends to the exact limits (S/Sa -> 1)",
        },
    }


# ---------------------------------------------------------------------------
# measurements
# ---------------------------------------------------------------------------

def measure(tabs, rng_seed=20240611):
    rng = np.random.default_rng(rng_seed)
    out = {}

    # special ---------------------------------------------------------------
    x = np.concatenate([rng.uniform(-8, 8, 200_000), 10 ** rng.uniform(-8, 4, 100_000),
                        -(10 ** rng.uniform(-8, 1.4, 100_000))])
    res = {}
    for mode, bits in WEIGHT_MODES.items():
        got = T.special_lookup(tabs["special"], x, bits)
        res[mode] = {name: _rel(got[name], getattr(S, name)(x))
                     for name in ("erfcx", "ierfcx", "dawson", "dawson1", "erf", "erfc")}
    out["special"] = {"metric": "max relative error over x in [-8, 8] and +-10^[-8, 4]", **res}

    # ramp ------------------------------------------------------------------
    res = {}
    for lim in (1e2, 1e3, 1e6):
        n = 200_000
        a = np.concatenate([rng.uniform(0, 4, n), 10 ** rng.uniform(-6, math.log10(lim), n)])
        b = np.concatenate([rng.uniform(0, 4, n), 10 ** rng.uniform(-6, math.log10(lim), n)])
        a, b = a[rng.permutation(a.size)], b[rng.permutation(b.size)]
        F, B = ramp_weights(a, b)
        for mode, bits in WEIGHT_MODES.items():
            f, g = T.ramp_lookup(tabs["ramp"], a, b, bits)
            scale = F + B
            res.setdefault(mode, {})[f"a,b<={lim:g}"] = {
                "abs_F": float(np.max(np.abs(f - F))), "abs_B": float(np.max(np.abs(g - B))),
                "rel_to_F+B": float(max(np.max(np.abs(f - F) / scale), np.max(np.abs(g - B) / scale))),
                "weighted |a dF| + |b dB|": float(np.max(np.abs(a * (f - F)) + np.abs(b * (g - B)))),
            }
    out["ramp"] = {"metric": "errors of F and B; 'weighted' is the colour error per unit rgb "
                             "with opacity-weighted emission; a, b log-uniform up to the limit", **res}

    # gauss -----------------------------------------------------------------
    gp = T.GAUSS.params
    n = 60_000
    t = rng.uniform(0, gp["t_max"], n)
    l = rng.uniform(gp["l_min"], gp["l_max"], n)
    P = T._gauss_P(t, l)
    qx = T.gauss_decay_exact(P, t)
    rx = T.gauss_rise_exact(P, t)
    res = {}
    for mode, bits in WEIGHT_MODES.items():
        q, r = T.gauss_lookup(tabs["gauss"], tabs["special"], P, t, bits)
        res[mode] = {"Q": float(np.max(np.abs(np.log(q / qx)))), "R": float(np.max(np.abs(np.log(r / rx))))}
    segs = _gauss_segments(rng)
    wx, tx = T.gaussian_segment_exact(*segs)
    for mode, bits in WEIGHT_MODES.items():
        w, tau = T.gaussian_segment(tabs["gauss"], tabs["special"], tabs["ramp"], *segs, weight_bits=bits)
        res[mode]["segment W"] = float(np.max(np.abs(w - wx) / wx))
        res[mode]["segment tau"] = float(np.max(np.abs(tau - tx) / tx))
    out["gauss"] = {"metric": "max relative error of Q, R (off-grid, whole table range) and of a "
                              "segment's colour weight W and depth tau from gaussian_segment "
                              "(random segments with |t| <= 4, peak 1e-2..1e3 and 1e1..1e4, "
                              "A 1e-6..1e2)", **res}

    # sine ------------------------------------------------------------------
    sp = T.SINE.params
    n = 60_000
    th = rng.uniform(0, 2 * np.pi, n)
    l = rng.uniform(sp["l_min"], sp["l_max"], n)
    k = np.exp(l)
    sx = T.sine_exact(k, th)
    res = {}
    for mode, bits in WEIGHT_MODES.items():
        res[mode] = {"S": float(np.max(np.abs(np.log(T.sine_lookup(tabs["sine"], k, th, bits) / sx))))}
    segs = _sine_segments(rng)
    wx, tx = T.sine_segment_exact(*segs)
    for mode, bits in WEIGHT_MODES.items():
        w, tau = T.sine_segment(tabs["sine"], *segs, weight_bits=bits)
        res[mode]["segment W"] = float(np.max(np.abs(w - wx) / wx))
        res[mode]["segment tau"] = float(np.max(np.abs(tau - tx) / np.maximum(tx, 1e-300)))
    out["sine"] = {"metric": "max relative error of S (off-grid, whole table range) and of a lobe "
                             "piece's colour weight W and depth tau from sine_segment (sigma_max "
                             "1e-2..1e3, omega 1e-2..1e2, random pieces of a lobe)", **res}

    # preintegrate_1d (not shipped) ---------------------------------------------
    pre = T.preintegrate_1d(EXAMPLE_TF["s"], EXAMPLE_TF["rgba"], 1.0, PREINT_RESOLUTION, d_max=1.0)
    n = 200_000
    sf, sb, d = rng.uniform(0, 1, n), rng.uniform(0, 1, n), rng.uniform(0, 1, n)
    ex = T.preintegrate_1d_exact(EXAMPLE_TF["s"], EXAMPLE_TF["rgba"], 1.0, sf, sb, d)
    res = {}
    for mode, bits in WEIGHT_MODES.items():
        got = T.preint_1d_lookup(pre, sf, sb, d, bits)
        res[mode] = {"rgb": float(np.max(np.abs(got[:, :3] - ex[:, :3]))),
                     "alpha": float(np.max(np.abs(got[:, 3] - ex[:, 3])))}
    out["preintegrate_1d"] = {"metric": "max absolute error of RGB and alpha, spec example transfer1d, "
                                        f"resolution {PREINT_RESOLUTION} (n_s, n_d), d_max 1, unit_distance 1",
                              **res}
    return out


def _gauss_segments(rng):
    parts = []
    for lo, hi in ((-2, 3), (1, 4)):
        n = 30_000
        peak = 10 ** rng.uniform(lo, hi, n)
        A = 10 ** rng.uniform(-3, 2, n)
        b, e = np.sort(rng.uniform(-4, 4, (2, n)), axis=0)
        parts.append((peak, A, b, (e - b) / A))
    n = 10_000
    peak = 10 ** rng.uniform(-2, 3, n)
    A = 10 ** rng.uniform(-6, -2, n)
    b = rng.uniform(-4, 4, n)
    parts.append((peak, A, b, 10 ** rng.uniform(-3, 1, n)))
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(4))


def _sine_segments(rng):
    n = 60_000
    sigma = 10 ** rng.uniform(-2, 3, n)
    omega = 10 ** rng.uniform(-2, 2, n)
    a, b = np.sort(rng.uniform(0, 2 * np.pi, (2, n)), axis=0)
    return sigma, omega, a, (b - a) / omega


def _bounds(meas):
    def walk(v):
        if isinstance(v, dict):
            return {k: walk(x) for k, x in v.items() if k != "metric"}
        return _bound(v)
    return walk(meas)


# ---------------------------------------------------------------------------

BUILDERS = {"special": T.build_special, "ramp": T.build_ramp, "gauss": T.build_gauss, "sine": T.build_sine}
SPECS = {"special": T.SPECIAL, "ramp": T.RAMP, "gauss": T.GAUSS, "sine": T.SINE}
# The entries of tables.json that a build measures or derives, beside the description.
MEASURED_KEYS = ("max_error", "error_bound", "recipe_sha256")


def build_all():
    return {name: build() for name, build in BUILDERS.items()}


# What a shipped table is compared with when it is rebuilt: numpy's exp, log and
# sin round differently with AVX2 and AVX-512 kernels (and between numpy
# versions), which moves tiny entries by their whole size (1e-8 with a relative
# difference of 1.5) yet leaves every entry within ~4e-12 of the other build.
# So the values are compared in absolute terms, against the table's scale and
# the error the table promises, and a real change of the generator is caught
# by its recipe digest instead.
REBUILD_FRACTION = 1e-3


def rebuild_tolerance(name, reference, meta_tables):
    """Per-entry absolute tolerance for a rebuild of table ``name`` on another CPU or numpy.

    One float32 ulp of the entry (the float64 value may round either way) plus
    ``REBUILD_FRACTION`` of the table's smallest positive error bound (exact
    filter weights) times its largest entry. Every table stores O(1) values,
    scaled channels or logs of a relative correction, so an absolute change
    ``d`` is a relative change of about ``d`` (at most ``2 d``) in what the
    shaders reconstruct: a thousandth of the documented error bound.
    """
    def leaves(node):
        return [v for x in node.values() for v in leaves(x)] if isinstance(node, dict) else [node]

    positive = [b for b in leaves(meta_tables[name]["error_bound"]["exact_weights"]) if b > 0]
    scale = float(np.max(np.abs(reference)))
    return np.spacing(np.abs(reference).astype(np.float32)).astype(np.float64) + \
        REBUILD_FRACTION * min(positive) * scale


def same_table(shipped, fresh, name, meta_tables):
    """Whether ``fresh`` (rebuilt here) is ``shipped`` up to rounding noise; see `rebuild_tolerance`."""
    if shipped.shape != fresh.shape or shipped.dtype != fresh.dtype:
        return False
    a, b = shipped.astype(np.float64), fresh.astype(np.float64)
    tol = np.maximum(rebuild_tolerance(name, shipped, meta_tables), rebuild_tolerance(name, fresh, meta_tables))
    return bool(np.all((a == b) | (np.abs(a - b) <= tol)))


def _code_names(code):
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):   # comprehensions, lambdas, nested functions
            names |= _code_names(const)
    return names


def recipe_digest(name):
    """SHA-256 of everything table ``name`` is computed from, independent of the CPU.

    The table's description (shape, parameters, mappings), the syntax tree of
    its builder and of every ``bivar.core`` function it reaches (comments and
    layout do not count), whole ``bivar.core`` modules it uses as modules
    (``special``'s coefficients), and the plain constants it reads (floats
    to 12 digits, since numpy computes some of them). Arrays
    computed at import (quadrature nodes from LAPACK) are left out: their bits
    depend on the BLAS; their definitions are part of the module source.
    """
    parts, seen = [json.dumps(describe()[name], sort_keys=True)], set()

    def source_tree(obj):   # the code as ast.unparse writes it: the same on Python 3.11 and 3.13
        return ast.unparse(ast.parse(textwrap.dedent(inspect.getsource(obj))))

    def visit(func):
        if func in seen:
            return
        seen.add(func)
        parts.append(source_tree(func))
        for ref in sorted(_code_names(func.__code__)):
            obj = func.__globals__.get(ref)
            if isinstance(obj, types.FunctionType) and obj.__module__.startswith("bivar.core"):
                visit(obj)
            elif isinstance(obj, types.ModuleType) and obj.__name__.startswith("bivar.core") and obj not in seen:
                seen.add(obj)
                parts.append(source_tree(obj))
            elif isinstance(obj, float):   # some are computed by numpy: 12 digits, not its last bit
                parts.append(f"{ref}={obj:.12g}")
            elif isinstance(obj, (bool, int, str, tuple, T.TableSpec)):
                parts.append(f"{ref}={obj!r}")

    visit(BUILDERS[name])
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def main(argv=None):
    ap = argparse.ArgumentParser(description="Build or check bivar's look-up tables.")
    ap.add_argument("--check", action="store_true",
                    help="rebuild in memory and compare with the shipped files; exit 1 on mismatch")
    ap.add_argument("--out", type=Path, default=HERE, help="directory to write (default: addon/lut/)")
    args = ap.parse_args(argv)

    tabs = build_all()
    desc = describe()
    if args.check:
        meta_path = HERE / "tables.json"
        if not meta_path.exists():
            print("mismatch: tables.json is missing", file=sys.stderr)
            return 1
        meta = json.loads(meta_path.read_text())
        bad = []
        for name, tab in tabs.items():
            path = HERE / SPECS[name].file
            entry = meta.get("tables", {}).get(name, {})
            if entry.get("recipe_sha256") != recipe_digest(name):
                bad.append(f"{SPECS[name].file} (its generator changed)")
            elif not path.exists() or not same_table(np.load(path), tab, name, meta["tables"]):
                bad.append(f"{SPECS[name].file} (its values differ by more than rounding)")
            shipped = {k: v for k, v in entry.items() if k not in MEASURED_KEYS}
            if shipped != json.loads(json.dumps(desc[name])):
                bad.append(f"tables.json[{name}]")
        if bad:
            print("stale: " + ", ".join(bad) + "; run python addon/lut/generate.py", file=sys.stderr)
            return 1
        print("shipped tables match the generator")
        return 0

    meas = measure(tabs)
    bounds = _bounds(meas)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, tab in tabs.items():
        np.save(args.out / SPECS[name].file, tab)
        desc[name]["max_error"] = meas[name]
        desc[name]["error_bound"] = bounds[name]
        desc[name]["recipe_sha256"] = recipe_digest(name)
    meta = {
        "format": "bivar-lut/1",
        "generator": "addon/lut/generate.py",
        "texcoord": TEXCOORD,
        "tables": desc,
        "preintegrate_1d": {"shipped": False, "built_by": "bivar.core.tables.preintegrate_1d",
                            "max_error": meas["preintegrate_1d"],
                            "error_bound": bounds["preintegrate_1d"]},
    }
    (args.out / "tables.json").write_text(json.dumps(meta, indent=2) + "\n")
    for name in list(BUILDERS) + ["preintegrate_1d"]:
        print(name, json.dumps(meas[name], indent=None))
    return 0


if __name__ == "__main__":
    sys.exit(main())
