"""glibc's vector maths in the physics (sim_core/physics/mvec.py): a value's result does not depend
on the lanes it shares a call with (so a batch lane keeps the single aircraft's bits), the
results stay within a few ulps of libm's with libm's special values, and the fallback to libm
gives libm's own bits."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from sim_core.physics import mvec
from sim_core.physics.mvec import atan2_1, atan2_2, atan2_4, exp_1, exp_4

ROOT = Path(__file__).resolve().parents[1]


@njit
def _one_each(Y, X, Y2, X2, E, out):
    for i in range(Y.shape[0]):
        out[0, i] = atan2_1(Y[i], X[i])
        out[1, i], out[2, i] = atan2_2(Y[i], X[i], Y2[i], X2[i])   # two pairs in one call
        out[3, i] = atan2_1(Y2[i], X2[i])
        out[4, i] = exp_1(E[i])


@njit
def _four_each(W, n):
    # rows: 0 y, 1 x, 2 the second atan2's y, 3 its x, 4 exp's input; 5-7 the results
    for k in range(0, n, 4):
        atan2_4(W, 5, 0, 1, k)
        atan2_4(W, 6, 2, 3, k)
        exp_4(W, 7, 4, k)


SPECIAL = [0.0, -0.0, 1.0, -1.0, math.inf, -math.inf, math.nan, 5e-324, -5e-324, 2.2250738585072014e-308,
           1e-300, 1e300, -1e300, 0.5, -0.5, 1.0 - 2 ** -53, -(1.0 - 2 ** -53), 1.0 + 2 ** -52, 709.78, 709.79,
           -708.3, -745.1, -745.2, 710.0, 3.0, -3.0]


def _inputs(n_random=4000, seed=7):
    """Random values in the ranges the physics uses and beyond, then every pair of special values:
    (y, x) for alpha's atan2, (y2, x2) for beta's (x2 = |(ua, wa)| >= 0 in the physics; negative
    ones here too), exp's input."""
    rng = np.random.default_rng(seed)
    y = np.concatenate([rng.normal(0.0, 5.0, n_random), rng.normal(0.0, 1e-3, n_random // 4)])
    x = np.concatenate([rng.normal(30.0, 40.0, n_random), rng.normal(0.0, 1e-3, n_random // 4)])
    y2 = np.concatenate([rng.normal(0.0, 3.0, n_random), rng.normal(0.0, 1e-6, n_random // 4)])
    x2 = np.concatenate([np.abs(rng.normal(40.0, 30.0, n_random)), rng.normal(0.0, 1e-3, n_random // 4)])
    e = np.concatenate([rng.uniform(-40.0, 20.0, n_random), rng.uniform(-800.0, 800.0, n_random // 4)])
    sp = np.array(SPECIAL)
    sy, sx = np.meshgrid(sp, sp)
    y, x = np.concatenate([y, sy.ravel()]), np.concatenate([x, sx.ravel()])
    m = len(y)
    y2 = np.resize(np.concatenate([y2, sx.ravel()]), m)   # the special pairs again, turned about
    x2 = np.resize(np.concatenate([x2, sy.ravel()]), m)
    e = np.resize(np.concatenate([e, sp]), m)
    n = m - m % 4
    return y[:n], x[:n], y2[:n], x2[:n], e[:n]


def _bits_equal(p, q):
    return np.array_equal(p.view(np.int64), q.view(np.int64))


def test_a_value_gets_the_same_bits_alone_and_in_any_four_lanes():
    """atan2 of one pair, of two pairs in one call (``atan2_2``: the single aircraft's alpha and
    beta) and of four lanes, and exp of one value and of four lanes: the same bits for a value
    whatever it shares a call with."""
    y, x, y2, x2, e = _inputs()
    n = len(y)
    one = np.empty((5, n))
    _one_each(y, x, y2, x2, e, one)
    assert _bits_equal(one[1], one[0]), "atan2_2's first result is not atan2_1's"
    assert _bits_equal(one[2], one[3]), "atan2_2's second result is not atan2_1's"
    # the same values in the work array, and again shuffled, so every value meets other neighbours
    for perm in (np.arange(n), np.random.default_rng(3).permutation(n)):
        W = np.zeros((8, n))
        W[0], W[1], W[2], W[3], W[4] = y[perm], x[perm], y2[perm], x2[perm], e[perm]
        _four_each(W, n)
        for row, ref, name in ((5, 0, "atan2"), (6, 3, "atan2 (second pair)"), (7, 4, "exp")):
            assert _bits_equal(W[row], one[ref][perm]), f"{name}: a lane's result depends on its neighbours"


def _ulps(got, want):
    """The distance in units in the last place (0 where both are the same special value)."""
    with np.errstate(invalid="ignore"):
        same = (got == want) | (np.isnan(got) & np.isnan(want))
        d = np.abs(got - want) / np.spacing(np.maximum(np.abs(want), np.finfo(float).tiny))
    return np.where(same, 0.0, d)


def _math(f, *args):
    try:
        return f(*args)
    except OverflowError:    # math.exp beyond 709.78
        return math.inf


def test_results_stay_within_a_few_ulps_of_libm_with_its_special_values():
    y, x, y2, x2, e = _inputs()
    one = np.empty((5, len(y)))
    _one_each(y, x, y2, x2, e, one)
    ref = np.array([[_math(math.atan2, yi, xi) for yi, xi in zip(y, x)],
                    [_math(math.atan2, yi, xi) for yi, xi in zip(y2, x2)],
                    [_math(math.exp, ei) for ei in e]])
    one = one[[1, 2, 4]]   # atan2_2's two results, exp_1's
    for row, name in enumerate(("atan2", "atan2 (second pair)", "exp")):
        got, want = one[row], ref[row]
        assert np.array_equal(np.isnan(got), np.isnan(want)), f"{name}: NaN differs from libm's"
        assert np.array_equal(np.isinf(got), np.isinf(want)), f"{name}: inf differs from libm's"
        fin = np.isfinite(want) & (np.abs(want) >= np.finfo(float).tiny)   # normal results
        assert np.max(_ulps(got[fin], want[fin])) <= 4.0, f"{name}: more than 4 ulp from libm"
        # signed zeros and the subnormal range: the same value, or as close as the last place there
        small = np.isfinite(want) & ~fin
        assert np.all(np.abs(got[small] - want[small]) <= 4 * 5e-324), f"{name}: differs near zero"
        assert np.array_equal(np.signbit(got[want == 0.0]), np.signbit(want[want == 0.0])), f"{name}: sign of zero"


_FALLBACK_PROBE = r"""
import json, math, sys
import numba
import numpy as np
from numba import njit
from sim_core import numba_cache
from sim_core.physics import mvec
from sim_core.physics.mvec import atan2_1, atan2_2, atan2_4, exp_1, exp_4

@njit
def one(y, x, y2, x2, e):
    return atan2_1(y, x), atan2_2(y, x, y2, x2), exp_1(e)

@njit
def four(W):
    atan2_4(W, 5, 0, 1, 0)
    atan2_4(W, 6, 2, 3, 0)
    exp_4(W, 7, 4, 0)

vals = [(0.3, -2.0, 0.25, 3.0, -1.5), (-1e-3, 4.0, -0.9, 0.0, 700.0), (2.0, 0.0, 1.0, 1e-3, -30.0),
        (-0.0, -1.0, -1.0, 2.0, 0.1)]
W = np.zeros((8, 4))
for k, v in enumerate(vals):
    W[0:5, k] = v
four(W)
same = True
for k, (y, x, y2, x2, e) in enumerate(vals):
    a1, (a2, b2), e1 = one(y, x, y2, x2, e)
    got = (a1, a2, b2, e1)
    want = (math.atan2(y, x), math.atan2(y, x), math.atan2(y2, x2), math.exp(e))
    same &= all(g == w and math.copysign(1, g) == math.copysign(1, w) for g, w in zip(got, want))
    same &= all(W[5 + j, k] == w for j, w in enumerate((want[0], want[2], want[3])))
print(json.dumps({"backend": mvec.BACKEND, "same_as_libm": bool(same), "cache": numba.config.CACHE_DIR,
                  "key": numba_cache.physics_key()}))
"""


def test_the_fallback_gives_libms_own_bits_and_a_cache_folder_of_its_own(tmp_path):
    env = dict(os.environ, LGS_LIBMVEC="0", XDG_CACHE_HOME=str(tmp_path / "xdg"), PYTHONPATH=str(ROOT))
    env.pop("NUMBA_CACHE_DIR", None)
    p = subprocess.run([sys.executable, "-c", _FALLBACK_PROBE], capture_output=True, text=True, env=env,
                       cwd=tmp_path, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert (out["backend"], out["same_as_libm"]) == ("libm", True)
    # code compiled against libm never shares a folder with code that calls libmvec
    assert Path(out["cache"]) == tmp_path / "xdg" / "landing-gear-station" / "numba" / f"{out['key']}-libm"


@pytest.mark.skipif(mvec.BACKEND != "libmvec", reason="glibc's vector maths is not in use here")
def test_the_vector_library_is_really_called():
    """Not libm under another name: some of the random values come out different in the last bit."""
    y, x, y2, x2, e = _inputs(n_random=2000)
    one = np.empty((5, len(y)))
    _one_each(y, x, y2, x2, e, one)
    ref = np.array([math.atan2(yi, xi) for yi, xi in zip(y[:2000], x[:2000])])
    assert np.any(one[0, :2000] != ref)
    assert np.any(one[1, :2000] != ref)
