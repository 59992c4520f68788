"""Accuracy and special values of ``sim_core.physics.vmath`` (vectorisable exp, log, atan2, asin,
sin, cos).

Three kinds of check:

* dense: ~10^6 points per function through a compiled loop, the distance in ulp to ``math.*``
  (glibc, itself within about 0.5-1 ulp of the exact result), measured and bounded by 2 ulp;
* exact: a few thousand points per function (and all the edge points) against a reference
  computed to 50+ digits (mpmath if importable, else ``decimal`` with the series below), the
  error in ulp of the correctly rounded result, measured and bounded by 2 ulp (the methods are
  sub-ulp; the bound is the brief's);
* special values and hypothesis: NaN, infinities, signed zeros, subnormals, the domain edges,
  identical in kind to ``math.*`` (through numba's math, which returns inf / NaN instead of
  raising).
"""
from __future__ import annotations

import math
import zlib
from decimal import Decimal, localcontext

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from sim_core.physics.vmath import (vasin, vatan2, vcos, vcos_small, vexp, vlog, vsin,
                                    vsin_small, vsincos, vsincos_small)

try:
    import mpmath
except ImportError:   # the project's venv has no mpmath: use decimal
    mpmath = None

MAX_ULP = 2.0
INF = math.inf
NAN = math.nan
_OPTS = dict(nogil=True, error_model="numpy", _nrt=False)


# --- compiled loops ---------------------------------------------------------------------------
def _map1(f):
    @njit(**_OPTS)
    def run(x, out):
        for i in range(x.size):
            out[i] = f(x[i])

    def call(x):
        x = np.ascontiguousarray(x, dtype=np.float64)
        out = np.empty_like(x)
        run(x, out)
        return out
    return call


def _map2(f):
    @njit(**_OPTS)
    def run(y, x, out):
        for i in range(x.size):
            out[i] = f(y[i], x[i])

    def call(y, x):
        y = np.ascontiguousarray(y, dtype=np.float64)
        x = np.ascontiguousarray(x, dtype=np.float64)
        out = np.empty_like(x)
        run(y, x, out)
        return out
    return call


@njit(**_OPTS)
def _m_exp(x):
    return math.exp(x)


@njit(**_OPTS)
def _m_log(x):
    return math.log(x)


@njit(**_OPTS)
def _m_atan2(y, x):
    return math.atan2(y, x)


@njit(**_OPTS)
def _m_asin(x):
    return math.asin(x)


@njit(**_OPTS)
def _m_sin(x):
    return math.sin(x)


@njit(**_OPTS)
def _m_cos(x):
    return math.cos(x)


@njit(**_OPTS)
def _sc0(x):
    return vsincos(x)[0]


@njit(**_OPTS)
def _sc1(x):
    return vsincos(x)[1]


@njit(**_OPTS)
def _scs0(x):
    return vsincos_small(x)[0]


@njit(**_OPTS)
def _scs1(x):
    return vsincos_small(x)[1]


V = {"exp": _map1(vexp), "log": _map1(vlog), "atan2": _map2(vatan2), "asin": _map1(vasin),
     "sin": _map1(vsin), "cos": _map1(vcos), "sin_small": _map1(vsin_small),
     "cos_small": _map1(vcos_small), "sincos0": _map1(_sc0), "sincos1": _map1(_sc1),
     "sincos_small0": _map1(_scs0), "sincos_small1": _map1(_scs1)}
M = {"exp": _map1(_m_exp), "log": _map1(_m_log), "atan2": _map2(_m_atan2),
     "asin": _map1(_m_asin), "sin": _map1(_m_sin), "cos": _map1(_m_cos)}


def ulp_diff(v, ref):
    """|v - ref| in units of the spacing of ref (the smallest subnormal at 0); 0 where both are
    the same non-finite value or both NaN, inf where only one is non-finite or NaN."""
    v = np.asarray(v, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    with np.errstate(all="ignore"):
        sp = np.spacing(np.abs(ref))
        sp = np.where(sp == 0.0, 5e-324, sp)
        d = np.abs(v - ref) / sp
        same = (v == ref) | (np.isnan(v) & np.isnan(ref))
        d = np.where(same, 0.0, d)
        d = np.where(~same & ~(np.isfinite(v) & np.isfinite(ref)), np.inf, d)
    return d


# --- the exact reference ----------------------------------------------------------------------
_PREC = 60
_PI_CACHE = {}


def _d_atan_small(z):
    """atan z for 0 <= z <= 1 (Decimal): argument halving, then the Taylor series."""
    halvings = 0
    while z > Decimal("0.05"):
        z = z / (1 + (1 + z * z).sqrt())
        halvings += 1
    z2 = z * z
    term = z
    total = z
    n = 1
    eps = Decimal(10) ** -(_PREC + 5)
    while abs(term) > eps * abs(total) and term != 0:
        term = -term * z2
        n += 2
        total += term / n
    return total * (2 ** halvings)


def _d_pi(prec):
    if prec not in _PI_CACHE:
        with localcontext() as c:
            c.prec = prec + 10
            one = Decimal(1)

            def acot(k):   # atan(1/k) by its series
                x = one / k
                x2 = x * x
                t = x
                s = x
                n = 1
                eps = Decimal(10) ** -(prec + 8)
                while abs(t) > eps:
                    t = -t * x2
                    n += 2
                    s += t / n
                return s
            _PI_CACHE[prec] = 16 * acot(5) - 4 * acot(239)
    return _PI_CACHE[prec]


def _d_atan(z):
    if z < 0:
        return -_d_atan(-z)
    if z > 1:
        return _d_pi(_PREC) / 2 - _d_atan_small(1 / z)
    return _d_atan_small(z)


def _d_sin_cos(x):
    """(sin x, cos x) of the float x to ~_PREC digits: exact reduction by pi/2 with enough
    digits of pi for x up to 1.8e308, then Taylor series."""
    X = Decimal(x)
    need = _PREC + max(0, X.adjusted()) + 10
    with localcontext() as c:
        c.prec = need
        pio2 = _d_pi(need + 10) / 2
        n = (X / pio2).to_integral_value()
        r = X - n * pio2
    with localcontext() as c:
        c.prec = _PREC + 10
        r = +r
        r2 = r * r
        s = r
        t = r
        k = 1
        eps = Decimal(10) ** -(_PREC + 10)
        while abs(t) > eps:
            t = -t * r2 / ((k + 1) * (k + 2))
            k += 2
            s += t
        co = Decimal(1)
        t = Decimal(1)
        k = 0
        while abs(t) > eps:
            t = -t * r2 / ((k + 1) * (k + 2))
            k += 2
            co += t
    q = int(n) % 4
    return [(s, co), (co, -s), (-s, -co), (-co, s)][q]


def exact(name, *args):
    """The function at the float arguments to ~50 digits, as a Decimal (None where the result
    is not a finite non-zero real: those are checked as special values)."""
    if mpmath is not None:
        mpmath.mp.prec = 2300 if name in ("sin", "cos") else 200
        f = dict(exp=mpmath.exp, log=mpmath.log, atan2=mpmath.atan2, asin=mpmath.asin,
                 sin=mpmath.sin, cos=mpmath.cos)[name]
        return Decimal(mpmath.nstr(f(*[mpmath.mpf(float(a)) for a in args]), 60,
                                   min_fixed=-1, max_fixed=-1, strip_zeros=False))
    with localcontext() as c:
        c.prec = _PREC
        a = [Decimal(float(x)) for x in args]
        if name == "exp":
            return a[0].exp()
        if name == "log":
            return a[0].ln()
        if name == "asin":
            x = a[0]
            if abs(x) == 1:
                return _d_pi(_PREC) / 2 * (1 if x > 0 else -1)
            return _d_atan(x / (1 - x * x).sqrt())
        if name == "atan2":
            y, x = a
            if x > 0:
                return _d_atan(y / x)
            if x == 0:
                return _d_pi(_PREC) / 2 * (1 if y > 0 else -1)
            base = _d_atan(abs(y) / -x)
            r = _d_pi(_PREC) - base
            return r if math.copysign(1.0, float(args[0])) > 0 else -r
    if name == "sin":
        return _d_sin_cos(float(args[0]))[0]
    if name == "cos":
        return _d_sin_cos(float(args[0]))[1]
    raise KeyError(name)


def exact_ulp_errors(name, v, *args):
    """The error of v in ulp of the correctly rounded result, per point."""
    errs = []
    for i in range(len(v)):
        ref = exact(name, *[a[i] for a in args])
        rf = float(ref)
        if rf == 0.0 or not math.isfinite(rf):
            sp = 5e-324 if rf == 0.0 else math.inf
        else:
            sp = float(np.spacing(abs(rf)))
        errs.append(float(abs(Decimal(float(v[i])) - ref) / Decimal(sp)))
    return np.array(errs)


# --- samples ----------------------------------------------------------------------------------
def _logspace_signed(rng, n, lo, hi):
    return np.exp2(rng.uniform(lo, hi, n)) * rng.uniform(1.0, 2.0, n) * rng.choice([-1.0, 1.0], n)


def samples(name, rng, n):
    if name == "exp":
        return (np.concatenate([rng.uniform(-745.13, 709.78, n // 2), rng.uniform(-2.0, 2.0, n // 4),
                                _logspace_signed(rng, n - n // 2 - n // 4, -60, 0)]),)
    if name == "log":
        pos = rng.integers(1, 0x7FEFFFFFFFFFFFFF, n // 2).view(np.float64)   # all positive doubles
        return (np.concatenate([pos, 1.0 + rng.uniform(-0.3, 0.45, n // 4),
                                1.0 + _logspace_signed(rng, n - n // 2 - n // 4, -60, -2)]),)
    if name == "atan2":
        k = n // 4
        y = np.concatenate([rng.standard_normal(k), _logspace_signed(rng, k, -1074, 1023),
                            rng.uniform(-1, 1, k)])
        x = np.concatenate([rng.standard_normal(k), _logspace_signed(rng, k, -1074, 1023),
                            rng.uniform(-1, 1, k)])
        m = n - 3 * k   # ratios at the reduction's break points
        q = rng.choice([7 / 16, 11 / 16, 1.0, 16 / 7, 16 / 11], m) * (1 + rng.uniform(-1e-3, 1e-3, m))
        y2 = rng.uniform(0.1, 10.0, m) * rng.choice([-1.0, 1.0], m)
        return np.concatenate([y, y2]), np.concatenate([x, np.abs(y2) / q * rng.choice([-1.0, 1.0], m)])
    if name == "asin":
        k = n // 4
        return (np.concatenate([rng.uniform(-1, 1, k), 1 - np.abs(_logspace_signed(rng, k, -53, -1)),
                                rng.choice([0.5, -0.975], k) * (1 + rng.uniform(-1e-3, 1e-3, k)),
                                _logspace_signed(rng, n - 3 * k, -60, -1)]),)
    if name in ("sin", "cos"):
        k = n // 4
        return (np.concatenate([rng.uniform(-1.0, 1.0, k), rng.uniform(-1.6e6, 1.6e6, k),
                                np.round(rng.uniform(-1e6, 1e6, k)) * (np.pi / 2),
                                _logspace_signed(rng, n - 3 * k, 20, 1023)]),)
    if name in ("sin_small", "cos_small"):
        k = n // 2
        return (np.concatenate([rng.uniform(-1.0, 1.0, k), rng.uniform(-1.64e6, 1.64e6, n - k)]),)
    raise KeyError(name)


# --- dense comparison with math.* -------------------------------------------------------------
@pytest.mark.parametrize("name", ["exp", "log", "atan2", "asin", "sin", "cos", "sin_small",
                                  "cos_small"])
def test_dense_against_math(name):
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    args = samples(name, rng, 1_000_000 if not name.startswith(("sin", "cos")) or
                   name.endswith("small") else 400_000)
    ref = M[name.split("_")[0]](*args)
    d = ulp_diff(V[name](*args), ref)
    worst = float(d.max())
    assert worst <= MAX_ULP, (name, worst, [a[int(np.argmax(d))] for a in args])


def test_sincos_matches_sin_and_cos():
    x = samples("sin", np.random.default_rng(5), 100_000)[0]
    assert np.array_equal(V["sincos0"](x), V["sin"](x))
    assert np.array_equal(V["sincos1"](x), V["cos"](x))
    xs = samples("sin_small", np.random.default_rng(6), 100_000)[0]
    assert np.array_equal(V["sincos_small0"](xs), V["sin"](xs))
    assert np.array_equal(V["sincos_small1"](xs), V["cos"](xs))
    assert np.array_equal(V["sin_small"](xs), V["sin"](xs))


# --- against the exact value ------------------------------------------------------------------
EDGE = {
    "exp": [0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, -1e-300, 5e-324, 709.78, 709.782712893383,
            -708.39, -745.1332191019411, -744.0, 0.6931471805599453, 1e-16, 2.0 ** -30, 100.0],
    "log": [1.0, 2.0, 0.5, 5e-324, 1e-310, 2.2250738585072014e-308, 1.7976931348623157e308,
            math.e, 1.0 + 2.0 ** -52, 1.0 - 2.0 ** -53, 1.4142135623730951, 0.7071067811865476,
            10.0, 1e300, 3.0],
    "asin": [0.0, -0.0, 1.0, -1.0, 0.5, -0.5, 0.975, 0.9749999999999999, 1e-300, 5e-324,
             1.0 - 2.0 ** -53, 0.49999999999999994, 0.7071067811865476],
    "sin": [0.0, 1.0, -1.0, 1.5707963267948966, 3.141592653589793, 1e-300, 5e-324,
            1647099.3291652855, 1647099.3291652857, 1e22, 6381956970095103 * 2.0 ** 797,
            1.7976931348623157e308, 2.0 ** 1023, 710.0, 0.7853981633974483],
}
EDGE["cos"] = EDGE["sin"]
EDGE_ATAN2 = [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (1.0, 2.0), (2.0, 1.0), (1e-300, 1e300),
              (1e300, 1e-300), (5e-324, 1.0), (1.0, 5e-324), (5e-324, -1.0), (3.0, 7.0),
              (7.0, 16.0), (11.0, 16.0), (16.0, 7.0), (1.7976931348623157e308, 1.0),
              (1.7976931348623157e308, 1.7976931348623157e308), (5e-324, 5e-324),
              (1e-310, 3e-310), (-2.0, 1e-17)]


@pytest.mark.parametrize("name", ["exp", "log", "atan2", "asin", "sin", "cos"])
def test_exact_error(name):
    rng = np.random.default_rng(1000 + len(name))
    n = 1500 if name in ("sin", "cos") else 3000
    args = samples(name, rng, n)
    if name == "atan2":
        args = (np.concatenate([args[0], [p[0] for p in EDGE_ATAN2]]),
                np.concatenate([args[1], [p[1] for p in EDGE_ATAN2]]))
    else:
        args = (np.concatenate([args[0], EDGE[name]]),)
    v = V[name](*args)
    errs = exact_ulp_errors(name, v, *args)
    worst = float(errs.max())
    assert worst <= MAX_ULP, (name, worst, [a[int(np.argmax(errs))] for a in args])
    # the methods are sub-ulp: most results are the correctly rounded ones
    assert np.mean(errs > 0.5) < 0.1, (name, float(np.mean(errs > 0.5)))


# --- special values ---------------------------------------------------------------------------
def _same(a, b):
    """Identical floats, NaN equal to NaN and the sign of zero compared."""
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b and math.copysign(1.0, a) == math.copysign(1.0, b)


SPECIAL = [0.0, -0.0, 5e-324, -5e-324, 1e-310, -1e-310, 1.0, -1.0, INF, -INF, NAN,
           1.7976931348623157e308, -1.7976931348623157e308, 1e-300, -1e-300]


@pytest.mark.parametrize("x", SPECIAL)
def test_special_one_arg(x):
    assert _same(vexp(x), _m_exp(x)) or ulp_diff(vexp(x), _m_exp(x)) <= 1, x
    assert _same(vlog(x), _m_log(x)) or ulp_diff(vlog(x), _m_log(x)) <= 1, x
    assert _same(vasin(x), _m_asin(x)) or ulp_diff(vasin(x), _m_asin(x)) <= 1, x
    assert _same(vsin(x), _m_sin(x)) or ulp_diff(vsin(x), _m_sin(x)) <= 1, x
    assert _same(vcos(x), _m_cos(x)) or ulp_diff(vcos(x), _m_cos(x)) <= 1, x


def test_exact_points():
    assert vexp(0.0) == 1.0 and vexp(-0.0) == 1.0
    assert vlog(1.0) == 0.0 and math.copysign(1.0, vlog(1.0)) == 1.0
    assert vlog(0.0) == -INF and vlog(-0.0) == -INF and vlog(INF) == INF
    assert math.isnan(vlog(-1.0)) and math.isnan(vlog(-INF)) and math.isnan(vlog(-5e-324))
    assert vexp(INF) == INF and vexp(-INF) == 0.0 and vexp(710.0) == INF
    assert vexp(-746.0) == 0.0 and vexp(-745.0) == 5e-324 and vexp(1e308) == INF
    assert math.isnan(vexp(NAN)) and math.isnan(vlog(NAN))
    assert vasin(1.0) == math.asin(1.0) and vasin(-1.0) == -math.asin(1.0)
    assert _same(vasin(-0.0), -0.0) and math.isnan(vasin(1.0000000000000002))
    assert math.isnan(vasin(-1.0000000000000002)) and math.isnan(vasin(INF))
    assert _same(vsin(-0.0), -0.0) and vcos(-0.0) == 1.0
    assert _same(vsin_small(-0.0), -0.0) and vcos_small(0.0) == 1.0
    assert math.isnan(vsin(INF)) and math.isnan(vcos(-INF)) and math.isnan(vsin(NAN))
    # the cheap path is for |x| <= 2^20 pi/2: NaN beyond (a misuse shows as a non-finite state)
    assert math.isnan(vsin_small(1.7e6)) and math.isnan(vcos_small(-1e300))
    assert vsin_small(1.6e6) == vsin(1.6e6)


ATAN2_VALUES = [0.0, -0.0, 1.0, -1.0, 5e-324, -5e-324, INF, -INF, NAN, 2.5, -1e300, 1e-310]


@pytest.mark.parametrize("y", ATAN2_VALUES)
@pytest.mark.parametrize("x", ATAN2_VALUES)
def test_atan2_special(y, x):
    a, b = vatan2(y, x), math.atan2(y, x)
    assert _same(a, b) or (math.isfinite(b) and abs(a - b) <= 2 * np.spacing(abs(b))), (y, x, a, b)
    if math.isfinite(a):   # the sign of the result is the sign of y, zeros included
        assert math.copysign(1.0, a) == math.copysign(1.0, y)


# --- hypothesis -------------------------------------------------------------------------------
_floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


def _close(a, b):
    return _same(a, b) or float(ulp_diff(a, b)) <= MAX_ULP


@settings(max_examples=600, deadline=None)
@given(_floats)
def test_hypothesis_one_arg(x):
    assert _close(vexp(x), _m_exp(x)), x
    assert _close(vlog(x), _m_log(x)), x
    assert _close(vasin(x), _m_asin(x)), x
    assert _close(vsin(x), _m_sin(x)), x
    assert _close(vcos(x), _m_cos(x)), x
    s, c = vsincos(x)
    assert _same(s, vsin(x)) and _same(c, vcos(x))
    if abs(x) <= 1647099.3291652855:
        assert _same(vsin_small(x), vsin(x)) and _same(vcos_small(x), vcos(x))
    else:
        assert math.isnan(vsin_small(x)) and math.isnan(vcos_small(x))


@settings(max_examples=600, deadline=None)
@given(st.floats(min_value=-745.5, max_value=710.0), st.floats(min_value=-1.0, max_value=1.0))
def test_hypothesis_in_range(x, a):
    assert _close(vexp(x), _m_exp(x)), x
    assert _close(vasin(a), _m_asin(a)), a
    assert _close(vlog(abs(x) + 1e-300), _m_log(abs(x) + 1e-300)), x


@settings(max_examples=600, deadline=None)
@given(_floats, _floats)
def test_hypothesis_atan2(y, x):
    assert _close(vatan2(y, x), _m_atan2(y, x)), (y, x)
