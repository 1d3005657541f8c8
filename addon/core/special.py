"""The error-function family in float64, vectorized, with numpy only.

Pre-integration of linear extinction along a ray reduces to Gaussian
integrals, so the renderer needs ``erf``, ``erfc``, their scaled form
``erfcx`` and, for extinction that *decreases* along the ray, Dawson's
integral.  Two repeated integrals, :func:`ierfcx` and :func:`dawson1`, give the
first moment of the same integrals without cancellation (see
``bivar.core.ramp``).

Every function accepts any array-like (or scalar) and returns float64 of the
same shape (a numpy scalar for scalar input).  The target accuracy is a few
ulps of relative error over the whole real line; the tests check it against
mpmath at 50 digits.  Results that underflow into the subnormal range carry
only the precision that range has.

Method
------
On ``x >= 0`` each function is a short piecewise Chebyshev expansion of a
smooth, nearly constant function of a mapped variable (``addon/lut/fit_special.py``
derives the coefficients with mpmath and documents the maps).  Negative
arguments follow from symmetry relations in which no cancellation occurs.
Where ``exp(+-x^2)`` multiplies a scaled function, ``x^2`` is split into an
exactly representable head and a small tail, because rounding ``x^2`` alone
would cost ``x^2`` ulps (about 700 ulps near the underflow limit).
"""
from __future__ import annotations

import numpy as np

__all__ = ["erf", "erfc", "erfcx", "ierfcx", "dawson", "dawson1", "exp_x2"]

_INV_SQRT_PI = 0.56418958354775628695  # 1/sqrt(pi)
_HALF_INV_SQRT_PI = 0.28209479177387814347  # 1/(2 sqrt(pi))
# Beyond this |x| the Moebius-mapped expansions are replaced by their leading
# asymptotic term; the next term is below 1e-32 in relative size there.
_BIG = 1e16

# BEGIN GENERATED CHEBYSHEV COEFFICIENTS (addon/lut/fit_special.py)
# (kind, lo, hi, coefficients); see addon/lut/fit_special.py for the maps.
_PIECES = {
    'erf': (
        ('y', 0.0, 0.5, (
            1.083882205490613, -0.04367779108737525, 0.0008071118294133213,
            -1.191317951927046e-05, 1.440278733630302e-07, -1.467715582316901e-09,
            1.2902439604484931e-11, -9.963857180158892e-14, 6.857505850501839e-16,
        )),
    ),
    'erfcx': (
        ('m', 4.0, None, (
            1.6320978781965259, -1.5054329427054698, 0.5903214182888945,
            -0.19828527172011035, 0.0569084302284687, -0.013773973050870096,
            0.002729016733135232, -0.00041361807903024755, 3.89141838079606e-05,
            4.795485503364818e-07, -8.699107081379825e-07, 1.2116707094396558e-07,
            3.79196702608182e-09, -3.4533646779963824e-09, 2.748862570381361e-10,
            6.813959375318511e-11, -1.3568522747316355e-11, -1.0463235067416098e-12,
            4.851070321243456e-13, 8.458758172979236e-15, -1.6469363733616713e-14,
            2.5314850886802834e-16, 5.757244393379938e-16, -1.8245979193136522e-17,
            -2.135637703191254e-17,
        )),
    ),
    'ierfcx': (
        ('m', 2.0, None, (
            1.0686413714870484, -0.9832152657411574, 0.20724626437137392,
            -0.004618503093341056, -0.006727532259947604, 0.0005202753465693179,
            0.00028037286964471006, -1.825600957956038e-05, -1.467525769725971e-05,
            -1.0774995508821311e-07, 7.963959787374452e-07, 9.644814542639252e-08,
            -3.519079126245747e-08, -1.1204120006704735e-08, 4.5653146440348954e-10,
            8.29137327706302e-10, 1.2560688129434911e-10, -3.342235536975896e-11,
            -1.6267602475971665e-11, -1.1528089646890612e-12, 9.7237111521383e-13,
            3.27660436890813e-13, 5.5637578198214326e-15, -2.520989605145697e-14,
            -7.30046022949353e-15, 8.975936142536942e-17, 6.535274674759292e-16,
            1.8493010998703271e-16, -2.1591927857780608e-18, -1.7352609633197437e-17,
            -5.2884340920858395e-18,
        )),
    ),
    'dawson': (
        ('y', 0.0, 1.0, (
            0.746824132812427, -0.2294071479677387, 0.022130500939084766,
            -0.001549265453892985, 8.497327715684918e-05, -3.828266270972015e-06,
            1.4628548062501633e-07, -4.851982381825992e-09, 1.4214635777591398e-10,
            -3.7288360879205966e-12, 8.854942961778204e-14, -1.9207571313502062e-15,
            3.834325867246328e-17,
        )),
        ('x', 1.0, 2.0, (
            0.6063624664131944, 0.024849207957535292, -0.03602684665697497,
            0.007690215219185705, 1.5106670863227533e-05, -0.0002405389128781535,
            3.0107282807602943e-05, 1.7200610667638283e-06, -6.985543031790014e-07,
            3.202998226385271e-08, 7.25054502738018e-09, -8.982357121712914e-10,
            -2.5623951427434706e-11, 1.0830806445190458e-11, -3.384777515043845e-13,
            -7.95374212825102e-14, 6.570374716760913e-15, 3.2906556710320124e-16,
            -6.206052067180027e-17,
        )),
        ('x', 2.0, 3.5, (
            0.5537577522369531, -0.03826330745060605, 0.00958251059015059,
            -0.0013797864933454836, -0.00012379199350888483, 0.0001356111714458368,
            -3.851283259925806e-05, 5.0963824319925646e-06, 1.8125899750903796e-07,
            -2.1347102514133793e-07, 3.8291600452392907e-08, -1.3155660655341475e-09,
            -7.307997740467171e-10, 1.4626605889466378e-10, -6.051343820472027e-12,
            -2.059646328083154e-12, 3.7838568667906974e-13, -1.0318787389589852e-14,
            -5.005558950200346e-15, 7.0559657661476e-16, 3.2525040587923355e-19,
            -9.875509605188496e-18,
        )),
        ('x', 3.5, 6.0, (
            0.5136117469717638, -0.007817671132492003, 0.0017719063131459475,
            -0.00037447396262607917, 7.834171030020112e-05, -1.6720348833222185e-05,
            3.676996598924099e-06, -8.208596060076177e-07, 1.7801415910270702e-07,
            -3.461917812495526e-08, 5.073321910916977e-09, -1.5590113592803315e-10,
            -2.3516686611839055e-10, 1.0572288989612266e-10, -2.8712776269130373e-11,
            5.3017267094370835e-12, -4.991522060852823e-13, -7.031237711728446e-14,
            4.3070808641056114e-14, -1.0066068500155025e-14, 1.2296413610273907e-15,
            3.157322818452352e-17, -5.127916877945859e-17, 1.1836698577927008e-17,
        )),
        ('w', 6.0, None, (
            0.5035876129645751, 0.0036272895370968276, 4.043227794147476e-05,
            7.765781114870023e-07, 2.1642658791578287e-08, 8.061553832188654e-10,
            3.8293208699328153e-11, 2.253688704681202e-12, 1.6150561891539438e-13,
            1.3978659939493424e-14, 1.462595325998312e-15, 1.8626981994519345e-16,
            2.875450915602032e-17, 5.130382996476323e-18,
        )),
    ),
    'dawson1': (
        ('y', 0.0, 1.0, (
            0.34609609599541613, -0.13788053343541679, 0.014850132768975939,
            -0.0011069128073441159, 6.327012390609367e-05, -2.9361308073325364e-06,
            1.1474571822090279e-07, -3.8741278285222975e-09, 1.151550039467412e-10,
            -3.0575345672181514e-12, 7.335819569484265e-14, -1.6054248067480957e-15,
            3.229808832763919e-17,
        )),
        ('x', 1.0, 2.0, (
            0.3841794374058344, 0.11388694362966531, -0.05204454608548879,
            -0.0010441850849889093, 0.002620493978376172, -0.00018529660024741243,
            -6.942349799319498e-05, 1.038044602128206e-05, 8.443147239735176e-07,
            -2.6547516915896306e-07, 2.4726422484265786e-09, 3.954827226766346e-09,
            -2.596496124434079e-10, -3.5599201559857296e-11, 4.753873377901807e-12,
            1.47225259535242e-13, -5.260233026520212e-14, 9.109720633177268e-16,
            4.0470229070607186e-16, -2.2694201607694147e-17, -2.1665342968544803e-18,
        )),
        ('x', 2.0, 3.5, (
            0.35365929493459836, -0.07961965469482642, 0.016709640443059576,
            0.0004685366991751828, -0.0016140163367766504, 0.000513813627991964,
            -5.522816307725203e-05, -1.1763797298297114e-05, 5.129156222445215e-06,
            -6.005876340198696e-07, -6.645584911322561e-08, 3.062168182730104e-08,
            -3.0254824401787946e-09, -3.5426188737487994e-10, 1.2349684661860727e-10,
            -8.340879399776828e-12, -1.549686767151457e-12, 3.4590413690240354e-13,
            -1.017676018782129e-14, -4.897024924706321e-15, 6.612853544646155e-16,
            1.1779149396849348e-17, -1.0782193717231498e-17,
        )),
        ('x', 3.5, 6.0, (
            0.2720280618276275, -0.013541364617829517, 0.003393283117696981,
            -0.0008208066179255284, 0.00020272111791895276, -5.168216070754335e-05,
            1.3240712771236432e-05, -3.210155589215243e-06, 6.663054155067537e-07,
            -9.248055211366218e-08, -4.3177092455152725e-09, 8.371459288617427e-09,
            -3.304799718573611e-09, 8.229374555412752e-10, -1.24016318689379e-10,
            2.5869592677666235e-13, 6.231343510781848e-12, -2.034554589340597e-12,
            3.435197442587335e-13, -1.2749502210465746e-14, -1.0652232850195569e-14,
            3.3818938004683277e-15, -4.731738525510801e-16, -4.74806775765753e-18,
            1.7575084518485933e-17, -3.895091421180009e-18,
        )),
        ('w', 6.0, None, (
            0.2555043811579843, 0.005607504582845047, 0.00010592186028753369,
            2.8997201550396796e-06, 1.0594745895747209e-07, 4.927795059316321e-09,
            2.8332769925357143e-10, 1.9772776649504104e-11, 1.6587486664635702e-12,
            1.6708087374332043e-13, 2.0354281166963145e-14, 3.01960619967664e-15,
            5.344460777016186e-16, 1.0438657020213535e-16, 1.9320235205977767e-17,
            2.3264317827389903e-18,
        )),
    ),
}
# END GENERATED CHEBYSHEV COEFFICIENTS


def _as_array(x):
    a = np.asarray(x, dtype=np.float64)
    return a, a.ndim == 0


def _ret(out, scalar):
    return out[()] if scalar else out


def _clenshaw(coef, t):
    """Sum ``coef[k] T_k(t)`` by Clenshaw's recurrence."""
    b1 = np.zeros_like(t)
    b2 = np.zeros_like(t)
    t2 = t + t
    for c in coef[:0:-1]:
        b1, b2 = c + t2 * b1 - b2, b1
    return coef[0] + t * b1 - b2


def _piece_t(kind, lo, hi, x):
    if kind == "y":
        return 2.0 * (x * x - lo * lo) / (hi * hi - lo * lo) - 1.0
    if kind == "x":
        return (2.0 * x - (lo + hi)) / (hi - lo)
    if kind == "w":
        r = lo / x
        return 2.0 * (r * r) - 1.0
    return (x - lo) / (x + lo)  # "m"


def _piece_mask(kind, lo, hi, x):
    if kind == "y":
        return x < hi
    if kind == "x":
        return (x >= lo) & (x < hi)
    if kind == "w":
        return x >= lo
    return np.isfinite(x)  # "m": the whole half-line (inf is handled by callers)


def _expansion(name, x):
    """Evaluate the stored function ``g`` of ``name`` at ``x >= 0``.

    Entries of ``x`` that no piece covers (nan) come back as nan.
    """
    g = np.full(x.shape, np.nan)
    for kind, lo, hi, coef in _PIECES[name]:
        m = _piece_mask(kind, lo, hi, x)
        if np.any(m):
            xm = x[m]
            g[m] = _clenshaw(coef, _piece_t(kind, lo, hi, xm))
    return g


def exp_x2(x, sign=1.0):
    """``exp(sign * x**2)`` to about one ulp, also where ``x**2`` is large.

    Parameters
    ----------
    x : array_like
    sign : {1.0, -1.0}
        ``+1`` for ``exp(x^2)``, ``-1`` for ``exp(-x^2)``.

    Returns
    -------
    ndarray or float
        Overflows to ``inf`` (``sign = 1``) or underflows to 0 only where the
        exact value does.
    """
    a, scalar = _as_array(x)
    # Past |x| = 40 the result is inf or 0 anyway; clipping keeps the split
    # below exact and the exponents finite.
    ax = np.minimum(np.abs(a), 40.0)
    # head has at most 6 + 20 significant bits, so head*head is exact.
    head = np.floor(ax * 1048576.0) / 1048576.0
    tail = ax - head  # exact (Sterbenz)
    with np.errstate(over="ignore", under="ignore"):
        out = np.exp(sign * (head * head)) * np.exp(sign * (tail * (ax + head)))
    out = np.where(np.isnan(a), np.nan, out)
    return _ret(out, scalar)


def _erfcx_pos(ax):
    """erfcx on ``ax >= 0`` (inf and nan allowed)."""
    g = _expansion("erfcx", ax)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = g / (ax + 4.0)
        big = ax > _BIG
        out[big] = _INV_SQRT_PI / ax[big]
    return out


def erfcx(x):
    """Scaled complementary error function ``exp(x^2) erfc(x)``.

    Parameters
    ----------
    x : array_like

    Returns
    -------
    ndarray or float
        Decreases from ``inf`` at ``-inf`` through 1 at 0 to ``~1/(sqrt(pi) x)``
        for large ``x``.  It is ``inf`` only where ``2 exp(x^2)`` exceeds the
        float64 range (``x < -26.628...``).
    """
    a, scalar = _as_array(x)
    a = np.atleast_1d(a)
    ax = np.abs(a)
    out = _erfcx_pos(ax)
    neg = a < 0
    if np.any(neg):
        # erfcx(-x) = 2 exp(x^2) - erfcx(x); the subtrahend is at most half
        # the minuend, so nothing cancels.
        with np.errstate(over="ignore", invalid="ignore"):
            out[neg] = 2.0 * exp_x2(ax[neg]) - out[neg]
    return _ret(out.reshape(np.shape(x)), scalar)


def erfc(x):
    """Complementary error function ``1 - erf(x)``, accurate for large ``x``.

    Parameters
    ----------
    x : array_like

    Returns
    -------
    ndarray or float
        In ``[0, 2]``; underflows to 0 past ``x ~ 27.2``.
    """
    a, scalar = _as_array(x)
    a = np.atleast_1d(a)
    ax = np.abs(a)
    out = np.full(a.shape, np.nan)
    small = ax < 0.5
    if np.any(small):
        # erf <= 0.53 here, so 1 - erf loses at most one bit.
        out[small] = 1.0 - a[small] * _expansion("erf", ax[small])
    large = ax >= 0.5
    if np.any(large):
        axl = ax[large]
        with np.errstate(invalid="ignore"):
            e = exp_x2(axl, -1.0) * _erfcx_pos(axl)
        e[np.isinf(axl)] = 0.0
        out[large] = np.where(a[large] > 0, e, 2.0 - e)
    return _ret(out.reshape(np.shape(x)), scalar)


def erf(x):
    """Error function ``2/sqrt(pi) int_0^x exp(-t^2) dt``.

    Parameters
    ----------
    x : array_like

    Returns
    -------
    ndarray or float
        Odd, in ``[-1, 1]``; keeps full relative accuracy for tiny ``x``.
    """
    a, scalar = _as_array(x)
    a = np.atleast_1d(a)
    ax = np.abs(a)
    out = np.full(a.shape, np.nan)
    small = ax < 0.5
    if np.any(small):
        out[small] = a[small] * _expansion("erf", ax[small])
    large = ax >= 0.5
    if np.any(large):
        axl = ax[large]
        with np.errstate(invalid="ignore"):
            e = exp_x2(axl, -1.0) * _erfcx_pos(axl)
        e[np.isinf(axl)] = 0.0
        # erfc(|x|) <= 0.48 here, so 1 - erfc keeps full relative accuracy.
        out[large] = np.copysign(1.0 - e, a[large])
    return _ret(out.reshape(np.shape(x)), scalar)


def ierfcx(x):
    """Scaled first repeated integral of erfc, ``exp(x^2) int_x^inf erfc(t) dt``.

    Equal to ``1/sqrt(pi) - x erfcx(x)`` and to
    ``(2/sqrt(pi)) exp(x^2) int_x^inf (t - x) exp(-t^2) dt``; the direct
    formula cancels for large ``x`` (where the value is about
    ``1/(2 sqrt(pi) x^2)``), this evaluation does not.

    Parameters
    ----------
    x : array_like

    Returns
    -------
    ndarray or float
        Positive and decreasing; ``inf`` where ``x < -26.628...`` (overflow).
    """
    a, scalar = _as_array(x)
    a = np.atleast_1d(a)
    ax = np.abs(a)
    g = _expansion("ierfcx", ax)
    with np.errstate(invalid="ignore", divide="ignore", under="ignore"):
        out = g / (ax + 2.0) / (ax + 2.0)
        big = ax > _BIG
        out[big] = _HALF_INV_SQRT_PI / ax[big] / ax[big]
    neg = a < 0
    if np.any(neg):
        # Both terms are positive for x < 0.
        with np.errstate(over="ignore", invalid="ignore"):
            out[neg] = _INV_SQRT_PI + ax[neg] * erfcx(a[neg])
    return _ret(out.reshape(np.shape(x)), scalar)


def dawson(x):
    """Dawson's integral ``D(x) = exp(-x^2) int_0^x exp(t^2) dt``.

    Equal to ``sqrt(pi)/2 exp(-x^2) erfi(x)``; it carries the integrals of an
    extinction that falls linearly along the ray without the overflow of
    ``erfi``.

    Parameters
    ----------
    x : array_like

    Returns
    -------
    ndarray or float
        Odd; ``~x`` near 0, maximum 0.541 at ``x = 0.924``, ``~1/(2x)`` for
        large ``x``.
    """
    a, scalar = _as_array(x)
    a = np.atleast_1d(a)
    ax = np.abs(a)
    g = _expansion("dawson", ax)
    # The first piece stores D(x)/x, the others x D(x).
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(ax < 1.0, ax * g, g / np.where(ax < 1.0, 1.0, ax))
    out = np.copysign(out, a)
    return _ret(out.reshape(np.shape(x)), scalar)


def dawson1(x):
    """First repeated Dawson integral ``exp(-x^2) int_0^x (x - t) exp(t^2) dt``.

    Equal to ``x D(x) - (1 - exp(-x^2))/2``, which cancels for small and
    for large ``|x|``; this evaluation keeps full relative accuracy.

    Parameters
    ----------
    x : array_like

    Returns
    -------
    ndarray or float
        Even, positive; ``~x^2/2`` near 0 and ``~1/(4 x^2)`` for large ``x``.
    """
    a, scalar = _as_array(x)
    a = np.atleast_1d(a)
    ax = np.abs(a)
    g = _expansion("dawson1", ax)
    # The first piece stores H(x)/x^2, the others x^2 H(x).
    with np.errstate(invalid="ignore", divide="ignore", under="ignore", over="ignore"):
        d = np.where(ax < 1.0, 1.0, ax)
        out = np.where(ax < 1.0, (ax * ax) * g, g / d / d)
    return _ret(out.reshape(np.shape(x)), scalar)
