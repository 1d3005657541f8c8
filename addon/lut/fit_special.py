"""Derive the Chebyshev coefficients that ``bivar.core.special`` evaluates.

Run ``python addon/lut/fit_special.py`` to recompute every expansion with mpmath and
rewrite the generated block of ``addon/core/special.py``; run it with
``--check`` to recompute and only compare (exit status 1 on any difference).

Each function is split into *pieces*.  A piece maps its part of the real
half-line ``x >= 0`` onto ``t in [-1, 1]`` with one of four maps and stores the
Chebyshev coefficients of a smooth, slowly varying function ``g(t)`` from
which the wanted value follows by one multiplication or division:

``y``  ``t = 2 (x^2 - lo^2) / (hi^2 - lo^2) - 1``  (even functions near 0)
``x``  ``t = (2 x - lo - hi) / (hi - lo)``
``w``  ``t = 2 (lo / x)^2 - 1`` on ``[lo, inf)``  (asymptotic tails)
``m``  ``t = (x - lo) / (x + lo)`` on ``[0, inf)``  (a Moebius map; ``lo`` is
       its scale)

The coefficients are the discrete Chebyshev transform of ``g`` at ``N``
first-kind Chebyshev nodes, computed at 60 significant digits, and truncated
where the sum of the dropped magnitudes falls below ``2**-57`` times the
smallest ``|g|`` on the piece (so truncation costs well under one ulp).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import mpmath as mp

ROOT = Path(__file__).resolve().parents[1]
TARGET = ROOT / "addon" / "core" / "special.py"
BEGIN = "# BEGIN GENERATED CHEBYSHEV COEFFICIENTS (addon/lut/fit_special.py)\n"
END = "# END GENERATED CHEBYSHEV COEFFICIENTS\n"

NODES = 64
TOL = mp.mpf(2) ** -57


def _erfcx(x):
    return mp.exp(x * x) * mp.erfc(x)


def _dawson(x):
    return mp.sqrt(mp.pi) / 2 * mp.exp(-x * x) * mp.erfi(x)


def _dawson1(x):
    # exp(-x^2) int_0^x (x - t) exp(t^2) dt; the closed form cancels badly
    # for small and for large x, which the 60-digit working precision absorbs.
    return x * _dawson(x) - (1 - mp.exp(-x * x)) / 2


def _ierfcx(x):
    return 1 / mp.sqrt(mp.pi) - x * _erfcx(x)


# name -> list of (kind, lo, hi, g) with g(x) the function the piece stores.
PIECES = {
    "erf": [("y", 0, mp.mpf(1) / 2, lambda x: mp.erf(x) / x)],
    "erfcx": [("m", 4, None, lambda x: (x + 4) * _erfcx(x))],
    "ierfcx": [("m", 2, None, lambda x: (x + 2) ** 2 * _ierfcx(x))],
    "dawson": [
        ("y", 0, 1, lambda x: _dawson(x) / x),
        ("x", 1, 2, lambda x: x * _dawson(x)),
        ("x", 2, mp.mpf(7) / 2, lambda x: x * _dawson(x)),
        ("x", mp.mpf(7) / 2, 6, lambda x: x * _dawson(x)),
        ("w", 6, None, lambda x: x * _dawson(x)),
    ],
    "dawson1": [
        ("y", 0, 1, lambda x: _dawson1(x) / x ** 2),
        ("x", 1, 2, lambda x: x ** 2 * _dawson1(x)),
        ("x", 2, mp.mpf(7) / 2, lambda x: x ** 2 * _dawson1(x)),
        ("x", mp.mpf(7) / 2, 6, lambda x: x ** 2 * _dawson1(x)),
        ("w", 6, None, lambda x: x ** 2 * _dawson1(x)),
    ],
}


def _x_of_t(kind, lo, hi, t):
    lo = mp.mpf(lo)
    if kind == "y":
        hi = mp.mpf(hi)
        return mp.sqrt(lo ** 2 + (hi ** 2 - lo ** 2) * (t + 1) / 2)
    if kind == "x":
        hi = mp.mpf(hi)
        return lo + (hi - lo) * (t + 1) / 2
    if kind == "w":
        return lo / mp.sqrt((t + 1) / 2)
    if kind == "m":
        return lo * (1 + t) / (1 - t)
    raise ValueError(kind)


def fit_piece(kind, lo, hi, g):
    """Chebyshev coefficients (mpf) of ``g(x(t))`` on ``[-1, 1]``, truncated."""
    n = NODES
    theta = [mp.pi * (k + mp.mpf(1) / 2) / n for k in range(n)]
    vals = [g(_x_of_t(kind, lo, hi, mp.cos(th))) for th in theta]
    coef = []
    for j in range(n):
        s = mp.fsum(v * mp.cos(j * th) for v, th in zip(vals, theta))
        coef.append(2 * s / n)
    coef[0] /= 2
    gmin = min(abs(v) for v in vals)
    tail = mp.mpf(0)
    keep = n
    for j in range(n - 1, -1, -1):
        tail += abs(coef[j])
        if tail > TOL * gmin:
            keep = j + 1
            break
    if keep > n - 8:
        raise RuntimeError(f"expansion {kind} [{lo}, {hi}] does not converge in {n} nodes")
    return coef[:keep]


def _fmt(v):
    return repr(float(v))


def generate_block():
    """Source text of the generated block (deterministic)."""
    mp.mp.dps = 60
    lines = [BEGIN,
             "# (kind, lo, hi, coefficients); see addon/lut/fit_special.py for the maps.\n",
             "_PIECES = {\n"]
    for name, pieces in PIECES.items():
        lines.append(f"    {name!r}: (\n")
        for kind, lo, hi, g in pieces:
            coef = fit_piece(kind, lo, hi, g)
            his = "None" if hi is None else _fmt(hi)
            lines.append(f"        ({kind!r}, {_fmt(lo)}, {his}, (\n")
            for k in range(0, len(coef), 3):
                row = ", ".join(_fmt(c) for c in coef[k:k + 3])
                lines.append(f"            {row},\n")
            lines.append("        )),\n")
        lines.append("    ),\n")
    lines.append("}\n")
    lines.append(END)
    return "".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="recompute and compare with addon/core/special.py; change nothing")
    args = ap.parse_args(argv)
    block = generate_block()
    text = TARGET.read_text()
    i, j = text.find(BEGIN), text.find(END)
    if i < 0 or j < 0:
        print(f"{TARGET}: generated block markers not found", file=sys.stderr)
        return 2
    current = text[i:j + len(END)]
    if args.check:
        if current != block:
            print(f"{TARGET}: generated coefficients differ from a fresh fit", file=sys.stderr)
            return 1
        print("special.py coefficients match a fresh fit")
        return 0
    TARGET.write_text(text[:i] + block + text[j + len(END):])
    print(f"wrote {TARGET}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
