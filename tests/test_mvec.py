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
from sim_core.physics.mvec import asin_1, asin_4, atan2_1, atan2_4, exp_1, exp_4

ROOT = Path(__file__).resolve().parents[1]


@njit
def _one_each(Y, X, A, E, out):
    for i in range(Y.shape[0]):
        out[0, i] = atan2_1(Y[i], X[i])
        out[1, i] = asin_1(A[i])
        out[2, i] = exp_1(E[i])


@njit
def _four_each(W, n):
    # rows: 0 y, 1 x, 2 asin's input, 3 exp's input; 4-6 the results
    for k in range(0, n, 4):
        atan2_4(W, 4, 0, 1, k)
        asin_4(W, 5, 2, k)
        exp_4(W, 6, 3, k)


SPECIAL = [0.0, -0.0, 1.0, -1.0, math.inf, -math.inf, math.nan, 5e-324, -5e-324, 2.2250738585072014e-308,
           1e-300, 1e300, -1e300, 0.5, -0.5, 1.0 - 2 ** -53, -(1.0 - 2 ** -53), 1.0 + 2 ** -52, 709.78, 709.79,
           -708.3, -745.1, -745.2, 710.0, 3.0, -3.0]


def _inputs(n_random=4000, seed=7):
    """Random values in the ranges the physics uses and beyond, then every pair of special values."""
    rng = np.random.default_rng(seed)
    y = np.concatenate([rng.normal(0.0, 5.0, n_random), rng.normal(0.0, 1e-3, n_random // 4)])
    x = np.concatenate([rng.normal(30.0, 40.0, n_random), rng.normal(0.0, 1e-3, n_random // 4)])
    a = np.concatenate([rng.uniform(-1.0, 1.0, n_random), rng.uniform(-1.2, 1.2, n_random // 4)])
    e = np.concatenate([rng.uniform(-40.0, 20.0, n_random), rng.uniform(-800.0, 800.0, n_random // 4)])
    sp = np.array(SPECIAL)
    sy, sx = np.meshgrid(sp, sp)
    y, x = np.concatenate([y, sy.ravel()]), np.concatenate([x, sx.ravel()])
    m = len(y)
    a = np.resize(np.concatenate([a, sp]), m)
    e = np.resize(np.concatenate([e, sp]), m)
    n = m - m % 4
    return y[:n], x[:n], a[:n], e[:n]


def _bits_equal(p, q):
    return np.array_equal(p.view(np.int64), q.view(np.int64))


def test_a_value_gets_the_same_bits_alone_and_in_any_four_lanes():
    y, x, a, e = _inputs()
    n = len(y)
    one = np.empty((3, n))
    _one_each(y, x, a, e, one)
    # the same values in the work array, and again shuffled, so every value meets other neighbours
    for perm in (np.arange(n), np.random.default_rng(3).permutation(n)):
        W = np.zeros((7, n))
        W[0], W[1], W[2], W[3] = y[perm], x[perm], a[perm], e[perm]
        _four_each(W, n)
        for row, name in ((4, "atan2"), (5, "asin"), (6, "exp")):
            assert _bits_equal(W[row], one[row - 4][perm]), f"{name}: a lane's result depends on its neighbours"


def _ulps(got, want):
    """The distance in units in the last place (0 where both are the same special value)."""
    with np.errstate(invalid="ignore"):
        same = (got == want) | (np.isnan(got) & np.isnan(want))
        d = np.abs(got - want) / np.spacing(np.maximum(np.abs(want), np.finfo(float).tiny))
    return np.where(same, 0.0, d)


def _math(f, *args):
    try:
        return f(*args)
    except ValueError:       # math.asin outside [-1, 1]
        return math.nan
    except OverflowError:    # math.exp beyond 709.78
        return math.inf


def test_results_stay_within_a_few_ulps_of_libm_with_its_special_values():
    y, x, a, e = _inputs()
    one = np.empty((3, len(y)))
    _one_each(y, x, a, e, one)
    ref = np.array([[_math(math.atan2, yi, xi) for yi, xi in zip(y, x)], [_math(math.asin, ai) for ai in a],
                    [_math(math.exp, ei) for ei in e]])
    for row, name in enumerate(("atan2", "asin", "exp")):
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
from sim_core.physics.mvec import asin_1, asin_4, atan2_1, atan2_4, exp_1, exp_4

@njit
def one(y, x, a, e):
    return atan2_1(y, x), asin_1(a), exp_1(e)

@njit
def four(W):
    atan2_4(W, 4, 0, 1, 0)
    asin_4(W, 5, 2, 0)
    exp_4(W, 6, 3, 0)

vals = [(0.3, -2.0, 0.25, -1.5), (-1e-3, 4.0, -0.9, 700.0), (2.0, 0.0, 1.0, -30.0), (-0.0, -1.0, -1.0, 0.1)]
W = np.zeros((7, 4))
for k, v in enumerate(vals):
    W[0:4, k] = v
four(W)
same = True
for k, (y, x, a, e) in enumerate(vals):
    got = one(y, x, a, e)
    want = (math.atan2(y, x), math.asin(a), math.exp(e))
    same &= all(g == w and math.copysign(1, g) == math.copysign(1, w) for g, w in zip(got, want))
    same &= all(W[4 + j, k] == want[j] for j in range(3))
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
    y, x, a, e = _inputs(n_random=2000)
    one = np.empty((3, len(y)))
    _one_each(y, x, a, e, one)
    ref = np.array([math.atan2(yi, xi) for yi, xi in zip(y[:2000], x[:2000])])
    assert np.any(one[0, :2000] != ref)
