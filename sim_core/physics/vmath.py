"""Vectorisable exp, log, atan2, asin, sin and cos: pure arithmetic that LLVM can vectorise.

The batch kernel advances ``BATCH_BLOCK`` aircraft together with one loop over the lanes per part
(``kernel.py``). A loop that calls ``math.exp`` and friends stays scalar, because those are calls
into libm and numba has no vector maths library (SVML) here. The functions below compute the same
values with range reduction and polynomials, written as straight-line arithmetic with
branch-free selects (``a if cond else b`` on plain values, which LLVM turns into ``select`` and
then into vector blends), so that a ``for k in range(32)`` loop around them vectorises.

Methods (all from fdlibm / FreeBSD msun, the classic Sun algorithms, made branch-free by
computing every path and selecting; no FMA, no fastmath, no tables):

* ``vexp``: n = round(x / ln 2) by the 1.5 * 2^52 shift, r = x - n ln2_hi - n ln2_lo, the fdlibm
  rational form exp(r) = 1 - ((lo - r c / (2 - c)) - hi) with c a degree-5 minimax polynomial in
  r^2, then the scaling by 2^n as two multiplications by powers of two built from integer bits
  (so overflow, gradual underflow and 0 come out of the arithmetic; x is clamped to
  [-746, 710] first so that n stays small).
* ``vlog``: exponent and mantissa from the bits (subnormals are scaled by 2^54 first), mantissa
  normalised to [sqrt(2)/2, sqrt(2)), s = f / (2 + f), log(1 + f) = f - s (f - R(s^2)) with
  fdlibm's degree-7 polynomial R, plus k ln2_hi + k ln2_lo. Both of fdlibm's final forms are
  computed and the one fdlibm would take is selected.
* ``vatan2``: with u = |y|, v = |x| and q = min/max <= 1, fdlibm's atan reduction (base points
  0, atan(1/2), pi/4 at q = 7/16 and 11/16), the reduced argument computed from u and v
  directly (the differences are exact by Sterbenz, no quotient rounding enters twice), and for
  q < 7/16 the rounding error of the quotient u / v added back (exact residual by Dekker's
  product). The octant and quadrant offsets (pi/2 - a, pi - a) are folded into one
  double-double constant selected per case, so nothing is subtracted in double precision
  after the polynomial. Signs, zeros, infinities and NaN follow ``math.atan2``.
* ``vasin``: fdlibm's asin: x + x^3 R(x^2) (rational 6/4) for |x| < 0.5, and
  pi/2 - 2 asin(sqrt((1 - |x|) / 2)) with the split-sqrt correction above; NaN outside [-1, 1].
* ``vsin``, ``vcos``, ``vsincos``: n = round(x 2/pi), r = x - n pi/2 as a double-double by a
  three-stage Cody-Waite reduction with 33-bit pieces of pi/2 (fdlibm's, each step an error-free
  transform), which is accurate for |x| <= 2^20 pi/2 (about 1.6e6); beyond that a branch-free
  Payne-Hanek reduction (nine 24-bit chunks of 2/pi picked by the exponent, exact partial
  products, a three-double sum) is selected. Both reductions are always computed, so a loop
  stays branch-free, but the Payne-Hanek part is most of the cost: ``vsin_small``,
  ``vcos_small``, ``vsincos_small`` skip it and are for |x| <= 2^20 pi/2 only (NaN beyond, so a
  misuse shows as a non-finite state). The kernels are FreeBSD's __kernel_sin / __kernel_cos
  with the tail of r.

Accuracy: within 1 ulp of the exact result over the ranges stated in ``tests/test_vmath.py``
(which measures it); ``bench/bench_vmath.py`` prints the figures and checks the vector code.

Bit casts: numba has no scalar float <-> int bit cast, so ``_f2i`` / ``_i2f`` are intrinsics
emitting one LLVM ``bitcast`` (inlined by construction, vectorisable).
"""
from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit
from numba.core import types
from numba.extending import intrinsic

_LANE = dict(cache=True, nogil=True, error_model="numpy", _nrt=False, inline="always")

# helpers left to LLVM's inliner (numba's own inlining of many nested calls is slow to compile)
_LLVM_INLINE = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)

_INF = math.inf
_NAN = math.nan
_SHIFT = 6755399441055744.0          # 1.5 * 2^52: adding it rounds to an integer in the low bits
_SHIFT_BITS = 0x4338000000000000      # its bits


@intrinsic
def _f2i(typingctx, x):
    """The bits of a float64 as an int64."""
    if x != types.float64:
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def _i2f(typingctx, i):
    """The float64 whose bits are the int64 ``i``."""
    if not isinstance(i, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        v = args[0]
        if v.type.width != 64:
            v = builder.sext(v, ir.IntType(64)) if signature.args[0].signed \
                else builder.zext(v, ir.IntType(64))
        return builder.bitcast(v, ir.DoubleType())

    return types.float64(i), codegen


# ---------------------------------------------------------------------------------------------
# exp
# ---------------------------------------------------------------------------------------------
_INVLN2 = 1.44269504088896338700e+00
_LN2_HI = 6.93147180369123816490e-01     # 0x3fe62e42fee00000: n * _LN2_HI exact for |n| < 2^21
_LN2_LO = 1.90821492927058770002e-10
_EP1 = 1.66666666666666019037e-01
_EP2 = -2.77777777770155933842e-03
_EP3 = 6.61375632143793436117e-05
_EP4 = -1.65339022054652515390e-06
_EP5 = 4.13813679705723846039e-08


@njit(**_LANE)
def vexp(x):
    """exp(x) for a float64 x: within 1 ulp; 0 below -745.14, inf above 709.78, NaN for NaN."""
    # clamp so that n stays small (the results there are 0 or inf anyway); NaN passes through
    xc = 710.0 if x > 710.0 else x
    xc = -746.0 if xc < -746.0 else xc
    t = xc * _INVLN2 + _SHIFT
    n = _f2i(t) - _SHIFT_BITS               # round(x / ln 2) as an integer, |n| <= 1077
    fn = t - _SHIFT                         # the same as a float (exact)
    hi = xc - fn * _LN2_HI                  # exact
    lo = fn * _LN2_LO
    r = hi - lo
    z = r * r
    c = r - z * (_EP1 + z * (_EP2 + z * (_EP3 + z * (_EP4 + z * _EP5))))
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    # y * 2^n as y * 2^n1 * 2^n2 with n1, n2 in [-539, 512]: the first product is exact and the
    # second rounds once, also into the subnormals, to 0 or to inf
    n1 = n >> 1
    n2 = n - n1
    return (y * _i2f((n1 + 1023) << 52)) * _i2f((n2 + 1023) << 52)


# ---------------------------------------------------------------------------------------------
# log
# ---------------------------------------------------------------------------------------------
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01
_TWO54 = 18014398509481984.0
_MIN_NORMAL = 2.2250738585072014e-308


@njit(**_LANE)
def vlog(x):
    """Natural log of a float64 x: within 1 ulp for x > 0 (subnormals included); -inf at +-0,
    NaN below 0 and for NaN, inf at inf."""
    sub = x < _MIN_NORMAL
    xs = x * _TWO54 if sub else x
    hx = _f2i(xs)
    # exponent field as a float, minus the bias (and the 54 of the subnormal scaling)
    kf = (_i2f((hx >> 52) + _SHIFT_BITS) - _SHIFT) - (1077.0 if sub else 1023.0)
    m = hx & 0x000FFFFFFFFFFFFF
    # the mantissa in [sqrt(2)/2, sqrt(2)): i is 2^52 when the mantissa is above sqrt(2)
    i = (m + 0x00095F6400000000) & 0x0010000000000000
    xn = _i2f(m | (i ^ 0x3FF0000000000000))
    kf = kf + (1.0 if i != 0 else 0.0)
    f = xn - 1.0
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    R = t2 + t1
    hfsq = 0.5 * f * f
    a = kf * _LN2_HI - ((hfsq - (s * (hfsq + R) + kf * _LN2_LO)) - f)
    b = kf * _LN2_HI - ((s * (f - R) - kf * _LN2_LO) - f)
    mh = m >> 32                             # fdlibm's 20 mantissa bits of the high word
    r = a if (mh >= 0x6147A and mh <= 0x6B851) else b
    r = r if x > 0.0 else (-_INF if x == 0.0 else _NAN)
    return x if x == _INF else r


# ---------------------------------------------------------------------------------------------
# atan2
# ---------------------------------------------------------------------------------------------
_AT0 = 3.33333333333329318027e-01
_AT1 = -1.99999999998764832476e-01
_AT2 = 1.42857142725034663711e-01
_AT3 = -1.11111104054623557880e-01
_AT4 = 9.09088713343650656196e-02
_AT5 = -7.69187620504482999495e-02
_AT6 = 6.66107313738753120669e-02
_AT7 = -5.83357013379057348645e-02
_AT8 = 4.97687799461593236017e-02
_AT9 = -3.65315727442169155270e-02
_AT10 = 1.62858201153657823623e-02

# double-double angles (hi + lo), from a 300-bit evaluation
_ATAN_HALF_HI = float.fromhex('0x1.dac670561bb4fp-2')
_ATAN_HALF_LO = float.fromhex('0x1.a2b7f222f65e2p-56')
_PI_4_HI = float.fromhex('0x1.921fb54442d18p-1')
_PI_4_LO = float.fromhex('0x1.1a62633145c07p-55')
_PI_2_HI = float.fromhex('0x1.921fb54442d18p+0')
_PI_2_LO = float.fromhex('0x1.1a62633145c07p-54')
_ATAN_2_HI = float.fromhex('0x1.1b6e192ebbe44p+0')
_ATAN_2_LO = float.fromhex('0x1.b1b466a88828ep-54')
_PI_3_4_HI = float.fromhex('0x1.2d97c7f3321d2p+1')
_PI_3_4_LO = float.fromhex('0x1.a79394c9e8a0ap-54')
_PI_M_ATAN_HALF_HI = float.fromhex('0x1.56c6e7397f5aep+1')
_PI_M_ATAN_HALF_LO = float.fromhex('0x1.660b64ece6f4bp-53')
_PI_2_P_ATAN_HALF_HI = float.fromhex('0x1.0468a8ace4df6p+1')
_PI_2_P_ATAN_HALF_LO = float.fromhex('0x1.0620bf7406affp-55')
_PI_HI = float.fromhex('0x1.921fb54442d18p+1')
_PI_LO = float.fromhex('0x1.1a62633145c07p-53')

_SPLIT = 134217729.0                      # 2^27 + 1, Veltkamp's splitter
_TINY_Q = 2.0 ** -500


@njit(**_LANE)
def _prod_err(a, b, p):
    """a * b - p exactly, for p = fl(a * b) (Dekker; |a|, |b| < 2^995)."""
    ca = _SPLIT * a
    ah = ca - (ca - a)
    al = a - ah
    cb = _SPLIT * b
    bh = cb - (cb - b)
    bl = b - bh
    return ((ah * bh - p) + ah * bl + al * bh) + al * bl


@njit(**_LANE)
def vatan2(y, x):
    """atan2(y, x) for float64 y, x: within 1 ulp; signed zeros, infinities and NaN as
    ``math.atan2``."""
    u = abs(y)
    v = abs(x)
    xneg = math.copysign(1.0, x) < 0.0
    swap = u > v
    n = v if swap else u
    d = u if swap else v
    both_inf = (u == _INF) and (v == _INF)
    both_zero = (u == 0.0) and (v == 0.0)
    n = 1.0 if both_inf else (0.0 if both_zero else n)
    d = 1.0 if (both_inf or both_zero) else d
    q = n / d
    # n and d scaled by the same power of two so that d is in [1, 2) (or [2^-51, 2) if d is
    # subnormal; [2, 4) in the top binade): exact wherever it is used (q >= 7/16, or q > 2^-500)
    scb = 2046 - (_f2i(d) >> 52)
    sc = _i2f((1 if scb < 1 else scb) << 52)    # 2^-1022 for the top binade: ds in [2, 4)
    ns = n * sc
    ds = d * sc
    # the rounding error of q = n / d, for the first interval
    res = (ns - q * ds) - _prod_err(q, ds, q * ds)
    dq = res / ds if q > _TINY_Q else 0.0
    i1 = q >= 0.4375
    i2 = q >= 0.6875
    # reduced argument: q, (2q - 1) / (2 + q) or (q - 1) / (q + 1), from n and d
    num = (ns - ds) if i2 else ((2.0 * ns - ds) if i1 else q)
    den = (ns + ds) if i2 else ((2.0 * ds + ns) if i1 else 1.0)
    t = num / den if i1 else q
    dq = 0.0 if i1 else dq
    z = t * t
    w = z * z
    s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
    s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
    pw = t * (s1 + s2) - (dq - dq * z)       # atan(t + dq) = t - pw
    # the angle is H + L + sg (t - pw): the base angle folded with pi/2 - a and pi - a
    h0 = _PI_2_HI if swap else (_PI_HI if xneg else 0.0)
    l0 = _PI_2_LO if swap else (_PI_LO if xneg else 0.0)
    h1 = (_PI_2_P_ATAN_HALF_HI if xneg else _ATAN_2_HI) if swap else \
        (_PI_M_ATAN_HALF_HI if xneg else _ATAN_HALF_HI)
    l1 = (_PI_2_P_ATAN_HALF_LO if xneg else _ATAN_2_LO) if swap else \
        (_PI_M_ATAN_HALF_LO if xneg else _ATAN_HALF_LO)
    h2 = _PI_3_4_HI if xneg else _PI_4_HI
    l2 = _PI_3_4_LO if xneg else _PI_4_LO
    H = h2 if i2 else (h1 if i1 else h0)
    L = l2 if i2 else (l1 if i1 else l0)
    sg = 1.0 if swap == xneg else -1.0
    a = H - ((sg * pw - L) - sg * t)
    a = math.copysign(a, y)
    return (x + y) if (x != x or y != y) else a


# ---------------------------------------------------------------------------------------------
# asin
# ---------------------------------------------------------------------------------------------
_PS0 = 1.66666666666666657415e-01
_PS1 = -3.25565818622400915405e-01
_PS2 = 2.01212532134862925881e-01
_PS3 = -4.00555345006794114027e-02
_PS4 = 7.91534994289814532176e-04
_PS5 = 3.47933107596021167570e-05
_QS1 = -2.40339491173441421878e+00
_QS2 = 2.02094576023350569471e+00
_QS3 = -6.88283971605453293030e-01
_QS4 = 7.70381505559019352791e-02
_PIO2_HI = 1.57079632679489655800e+00
_PIO2_LO = 6.12323399573676603587e-17
_PIO4_HI = 7.85398163397448278999e-01


@njit(**_LANE)
def vasin(x):
    """asin(x) for a float64 x: within 1 ulp on [-1, 1]; NaN outside and for NaN."""
    ax = abs(x)
    small = ax < 0.5
    t = x * x if small else (1.0 - ax) * 0.5
    p = t * (_PS0 + t * (_PS1 + t * (_PS2 + t * (_PS3 + t * (_PS4 + t * _PS5)))))
    q = 1.0 + t * (_QS1 + t * (_QS2 + t * (_QS3 + t * _QS4)))
    rr = p / q
    r_small = x + x * rr
    s = math.sqrt(t)
    # |x| > 0.975
    r_edge = _PIO2_HI - (2.0 * (s + s * rr) - _PIO2_LO)
    # 0.5 <= |x| <= 0.975: s split as w (high 21 bits) + c
    wh = _i2f(_f2i(s) & -4294967296)
    c = (t - wh * wh) / (s + wh)
    pp = 2.0 * s * rr - (_PIO2_LO - 2.0 * c)
    qq = _PIO4_HI - 2.0 * wh
    r_mid = _PIO4_HI - (pp - qq)
    r_big = r_edge if ax >= 0.975 else r_mid
    r_big = math.copysign(r_big, x)
    r = r_small if small else r_big
    return _NAN if ax > 1.0 else r


# ---------------------------------------------------------------------------------------------
# sin, cos
# ---------------------------------------------------------------------------------------------
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e+00     # 33 bits
_PIO2_2 = 6.07710050630396597660e-11     # 33 bits
_PIO2_3 = 2.02226624871116645580e-21     # 33 bits
_PIO2_3T = 8.47842766036889956997e-32
_CW_LIMIT = 1647099.3291652855           # 2^20 pi / 2: Cody-Waite is exact up to here

_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11

# 2/pi in 24-bit chunks: _TWO_OVER_PI[j] * 2^(-24 (j + 1)) summed over j is 2/pi (1200 bits)
_TWO_OVER_PI = np.array([
    0xA2F983, 0x6E4E44, 0x1529FC, 0x2757D1, 0xF534DD, 0xC0DB62, 0x95993C, 0x439041, 0xFE5163,
    0xABDEBB, 0xC561B7, 0x246E3A, 0x424DD2, 0xE00649, 0x2EEA09, 0xD1921C, 0xFE1DEB, 0x1CB129,
    0xA73EE8, 0x8235F5, 0x2EBB44, 0x84E99C, 0x7026B4, 0x5F7E41, 0x3991D6, 0x398353, 0x39F49C,
    0x845F8B, 0xBDF928, 0x3B1FF8, 0x97FFDE, 0x05980F, 0xEF2F11, 0x8B5A0A, 0x6D1F6D, 0x367ECF,
    0x27CB09, 0xB74F46, 0x3F669E, 0x5FEA2D, 0x7527BA, 0xC7EBE5, 0xF17B3D, 0x0739F7, 0x8A5292,
    0xEA6BFB, 0x5FB11F, 0x8D5D08, 0x560330, 0x46FC7B, 0x6BABF0, 0xCFBC20, 0x9AF436, 0x1DA9E3,
    0x91615E, 0xE61B08, 0x659985, 0x5F14A0, 0x68408D, 0xFFD880, 0x4D7327, 0x310606, 0x1556CA,
    0x73A8C9, 0x60E27B, 0xC08C6B,
], dtype=np.float64)


@njit(**_LANE)
def _floor(v):
    """floor(v) for a finite v, branch-free and without libm (|v| >= 2^52 is an integer)."""
    r = (v + _SHIFT) - _SHIFT
    r = r - 1.0 if r > v else r
    return v if abs(v) >= 4503599627370496.0 else r


@njit(**_LANE)
def _two_sum(a, b):
    """(s, e) with s = fl(a + b) and s + e = a + b exactly (Knuth)."""
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


@njit(**_LLVM_INLINE)
def _ph_term(a_hi, a_mid, a_lo, j, w, m1, m0, reduce):
    """Add M C_j 2^w to the three-double sum (a_hi, a_mid, a_lo), M = M1 2^27 + M0: both
    partial products are exact (<= 51 bits times a power of two). With ``reduce`` (a
    compile-time constant) they are first reduced modulo 4, exactly; the later chunks' products
    are below 4 and need no reduction."""
    cj = _TWO_OVER_PI[j]
    sj = _i2f((1023 + w) << 52)              # 2^w, a normal number here
    p1 = (m1 * cj) * (sj * 134217728.0)
    p0 = (m0 * cj) * sj
    if reduce:
        p1 = p1 - 4.0 * _floor(p1 * 0.25)
        p0 = p0 - 4.0 * _floor(p0 * 0.25)
    a_hi, er = _two_sum(a_hi, p1)
    a_mid, er = _two_sum(a_mid, er)
    a_lo += er
    a_hi, er = _two_sum(a_hi, p0)
    a_mid, er = _two_sum(a_mid, er)
    a_lo += er
    return a_hi, a_mid, a_lo


@njit(**_LANE)
def _reduce_cw(x):
    """(n, r_hi, r_lo) with x = n pi/2 + r by Cody-Waite with fdlibm's 33-bit pieces of pi/2:
    each product is exact for |n| < 2^20 and each step an error-free sum (Knuth's two-sum, no
    ordering condition), 152 bits of pi/2 in all: accurate for |x| <= _CW_LIMIT."""
    t = x * _INVPIO2 + _SHIFT
    n_cw = _f2i(t) - _SHIFT_BITS
    fn = t - _SHIFT
    r0 = x - fn * _PIO2_1                    # exact
    s1, e1 = _two_sum(r0, -(fn * _PIO2_2))
    s2, e2 = _two_sum(s1, -(fn * _PIO2_3))
    tail = (e1 + e2) - fn * _PIO2_3T
    hi_cw = s2 + tail
    lo_cw = tail - (hi_cw - s2)
    return n_cw, hi_cw, lo_cw


@njit(**_LANE)
def _reduce_pio2(x):
    """(n mod 4, r_hi, r_lo) with x = n pi/2 + r, |r| <= ~pi/4 and r = r_hi + r_lo: Cody-Waite
    for |x| <= _CW_LIMIT, Payne-Hanek above (both computed, one selected: no branch)."""
    ax = abs(x)
    n_cw, hi_cw, lo_cw = _reduce_cw(x)
    # --- Payne-Hanek for |x| > _CW_LIMIT (exponent e >= 20): |x| = M 2^(e-52) with the 53-bit
    # integer M = M1 2^27 + M0; |x| 2/pi = sum_j M C_j 2^(e - 52 - 24 (j + 1)). Chunks below j0
    # give multiples of 4 and are dropped; each partial product (<= 50 bits times a power of
    # two) is exact and is reduced modulo 4 exactly; the sum is kept in three doubles.
    axh = ax if ax > _CW_LIMIT else _CW_LIMIT + 1.0     # keep the unused path finite
    axh = axh if axh < _INF else 1.0e300                # inf, nan: the CW path gives NaN
    hb = _f2i(axh)
    e = (hb >> 52) - 1023                    # 20 <= e <= 996
    j0 = e - 54
    j0 = ((0 if j0 < 0 else j0) * 2731) >> 16   # (e - 54) // 24, clamped at 0 (exact here)
    m = _i2f((hb & 0x000FFFFFFFFFFFFF) | 0x4330000000000000)   # M = 2^52 + mantissa
    m1 = _floor(m * (1.0 / 134217728.0))
    m0 = m - m1 * 134217728.0
    w = e - 52 - 24 * (j0 + 1)               # the weight of chunk j0's unit, times 2^-w
    # chunk j0 + i gives products below 2^(79 - 24 i) (M1 part) and 2^(53 - 24 i) (M0 part):
    # reduce modulo 4 for i <= 3; the sum stays below 36, a_hi is reduced once at the end.
    # Nine chunks: the dropped tail is below 2^(79 - 24 * 9) = 2^-137.
    a_hi, a_mid, a_lo = _ph_term(0.0, 0.0, 0.0, j0, w, m1, m0, True)
    a_hi, a_mid, a_lo = _ph_term(a_hi, a_mid, a_lo, j0 + 1, w - 24, m1, m0, True)
    a_hi, a_mid, a_lo = _ph_term(a_hi, a_mid, a_lo, j0 + 2, w - 48, m1, m0, True)
    a_hi, a_mid, a_lo = _ph_term(a_hi, a_mid, a_lo, j0 + 3, w - 72, m1, m0, True)
    a_hi, a_mid, a_lo = _ph_term(a_hi, a_mid, a_lo, j0 + 4, w - 96, m1, m0, False)
    a_hi, a_mid, a_lo = _ph_term(a_hi, a_mid, a_lo, j0 + 5, w - 120, m1, m0, False)
    a_hi, a_mid, a_lo = _ph_term(a_hi, a_mid, a_lo, j0 + 6, w - 144, m1, m0, False)
    a_hi, a_mid, a_lo = _ph_term(a_hi, a_mid, a_lo, j0 + 7, w - 168, m1, m0, False)
    a_hi, a_mid, a_lo = _ph_term(a_hi, a_mid, a_lo, j0 + 8, w - 192, m1, m0, False)
    a_hi = a_hi - 4.0 * _floor(a_hi * 0.25)  # exact
    nq = _floor(a_hi + 0.5)
    f, er = _two_sum(a_hi - nq, a_mid)       # a_hi - nq is exact
    er = er + a_lo
    f_hi = f + er
    f_lo = er - (f_hi - f)
    # r = f pi/2 in double-double
    ph = f_hi * _PI_2_HI
    pl = _prod_err(f_hi, _PI_2_HI, ph) + (f_hi * _PI_2_LO + f_lo * _PI_2_HI)
    hi_ph = ph + pl
    lo_ph = pl - (hi_ph - ph)
    n_ph = _f2i(nq + _SHIFT) - _SHIFT_BITS
    neg = x < 0.0
    hi_ph = -hi_ph if neg else hi_ph
    lo_ph = -lo_ph if neg else lo_ph
    n_ph = -n_ph if neg else n_ph
    big = ax > _CW_LIMIT and ax < _INF
    hi = hi_ph if big else hi_cw
    lo = lo_ph if big else lo_cw
    nn = n_ph if big else n_cw
    return nn & 3, hi, lo


@njit(**_LANE)
def _ksin(x, y):
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@njit(**_LANE)
def _kcos(x, y):
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@njit(**_LANE)
def vsincos(x):
    """(sin x, cos x) for a float64 x: within 1 ulp for every finite x (Payne-Hanek above
    2^20 pi/2, always computed: about 10 times the cost of ``vsincos_small``); NaN for inf and
    NaN."""
    n, hi, lo = _reduce_pio2(x)
    s, c = _sincos_kernel(n, hi, lo)
    return (x if x == 0.0 else s), c         # sin(-0) = -0


@njit(**_LANE)
def vsincos_small(x):
    """(sin x, cos x) for |x| <= 2^20 pi/2 (about 1.647e6) only, within 1 ulp there (the
    Cody-Waite reduction alone, the cheap path for angles); NaN beyond, for inf and NaN."""
    n, hi, lo = _reduce_cw(x)
    s, c = _sincos_kernel(n, hi, lo)
    ok = abs(x) <= _CW_LIMIT
    s = x if x == 0.0 else s                 # sin(-0) = -0
    return (s if ok else _NAN), (c if ok else _NAN)


@njit(**_LANE)
def _sincos_kernel(n, hi, lo):
    sr = _ksin(hi, lo)
    cr = _kcos(hi, lo)
    s = sr if (n & 1) == 0 else cr
    c = cr if (n & 1) == 0 else sr
    s = -s if (n & 2) != 0 else s
    c = -c if ((n + 1) & 2) != 0 else c
    return s, c


@njit(**_LANE)
def vsin(x):
    """sin x for a float64 x: within 1 ulp for finite x; NaN for inf and NaN."""
    return vsincos(x)[0]


@njit(**_LANE)
def vcos(x):
    """cos x for a float64 x: within 1 ulp for finite x; NaN for inf and NaN."""
    return vsincos(x)[1]


@njit(**_LANE)
def vsin_small(x):
    """sin x for |x| <= 2^20 pi/2 (see ``vsincos_small``); NaN beyond."""
    return vsincos_small(x)[0]


@njit(**_LANE)
def vcos_small(x):
    """cos x for |x| <= 2^20 pi/2 (see ``vsincos_small``); NaN beyond."""
    return vsincos_small(x)[1]
