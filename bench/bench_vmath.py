"""Benchmark of ``sim_core.physics.vmath`` against ``math.*`` in the batch kernel's loop shape.

For each function: ns per evaluation in a compiled loop over 32 lanes (``for k in range(32)``,
the kernel's ``BATCH_BLOCK``), repeated over rows of a (64, 32) input block, with ``math.*`` and
with the v* version (medians of several runs of ``time.thread_time``); the max error in ulp of
both against a reference; and whether the v* loop's optimised LLVM IR / assembly holds vector
instructions (``<4 x double>`` / ymm, ``<8 x double>`` / zmm).

Error reference: mpmath if importable (exact), else ``math.*`` (glibc, itself within about
0.5-1 ulp, so the figure is then the distance to glibc, not the error).

    .venv/bin/python bench/bench_vmath.py [--quick]
"""
from __future__ import annotations

import argparse
import math
import re
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from sim_core.physics.vmath import (vasin, vatan2, vcos, vcos_small, vexp, vlog, vsin,  # noqa: E402
                                    vsin_small)

try:
    import mpmath
except ImportError:   # pragma: no cover - depends on the environment
    mpmath = None

_OPTS = dict(cache=False, nogil=True, error_model="numpy", _nrt=False)
LANES = 32
ROWS = 64


def _loop1(f):
    @njit(**_OPTS)
    def loop(X, acc, reps):
        for r in range(reps):
            row = r & (ROWS - 1)
            for k in range(LANES):
                acc[k] += f(X[row, k])
    return loop


def _loop2(f):
    @njit(**_OPTS)
    def loop(Y, X, acc, reps):
        for r in range(reps):
            row = r & (ROWS - 1)
            for k in range(LANES):
                acc[k] += f(Y[row, k], X[row, k])
    return loop


def _map1(f):
    @njit(**_OPTS)
    def run(x, out):
        for i in range(x.size):
            out[i] = f(x[i])
    return run


def _map2(f):
    @njit(**_OPTS)
    def run(y, x, out):
        for i in range(x.size):
            out[i] = f(y[i], x[i])
    return run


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


def _inputs(name, rng, shape):
    if name == "exp":
        return (rng.uniform(-50.0, 50.0, shape),)
    if name == "exp (full range)":
        return (rng.uniform(-745.0, 709.0, shape),)
    if name == "log":
        return (np.exp(rng.uniform(-20.0, 20.0, shape)),)
    if name == "atan2":
        return rng.standard_normal(shape), rng.standard_normal(shape)
    if name == "asin":
        return (rng.uniform(-1.0, 1.0, shape),)
    if name in ("sin", "cos", "sin_small", "cos_small"):
        return (rng.uniform(-1.0, 1.0, shape),)
    if name in ("sin (|x|<1e4)", "cos (|x|<1e4)"):
        return (rng.uniform(-1e4, 1e4, shape),)
    if name in ("sin (|x|<1e12)", "cos (|x|<1e12)"):
        return (rng.uniform(-1e12, 1e12, shape),)
    raise KeyError(name)


CASES = [   # (name, math version, v version, arity, mpmath reference)
    ("exp", _m_exp, vexp, 1, "exp"),
    ("exp (full range)", _m_exp, vexp, 1, "exp"),
    ("log", _m_log, vlog, 1, "log"),
    ("atan2", _m_atan2, vatan2, 2, "atan2"),
    ("asin", _m_asin, vasin, 1, "asin"),
    ("sin", _m_sin, vsin, 1, "sin"),
    ("cos", _m_cos, vcos, 1, "cos"),
    ("sin_small", _m_sin, vsin_small, 1, "sin"),
    ("cos_small", _m_cos, vcos_small, 1, "cos"),
    ("sin (|x|<1e4)", _m_sin, vsin, 1, "sin"),
    ("cos (|x|<1e4)", _m_cos, vcos, 1, "cos"),
    ("sin (|x|<1e12)", _m_sin, vsin, 1, "sin"),
    ("cos (|x|<1e12)", _m_cos, vcos, 1, "cos"),
]


def _time_ns(loop, args, reps, runs):
    acc = np.zeros(LANES)
    loop(*args, acc, 8)                      # compile and warm up
    times = []
    for _ in range(runs):
        t0 = time.thread_time()
        loop(*args, acc, reps)
        times.append(time.thread_time() - t0)
    return statistics.median(times) / (reps * LANES) * 1e9


def _vector_check(loop, sig):
    """(vector IR found, vector registers found) in the loop's optimised IR and assembly."""
    ir_text = loop.inspect_llvm(sig)
    asm = loop.inspect_asm(sig)
    vir = bool(re.search(r"<(4|8) x double>", ir_text))
    vasm = bool(re.search(r"v\w+pd\s+.*%(y|z)mm", asm))
    return vir, vasm


def _max_ulp(vals, ref):
    with np.errstate(all="ignore"):
        ok = np.isfinite(ref)
        sp = np.spacing(np.abs(ref[ok]).astype(np.float64))
        sp = np.where(sp == 0, 5e-324, sp)
        err = np.abs(vals[ok] - ref[ok]) / sp
    return float(err.max()) if err.size else 0.0


def _max_ulp_mpmath(vals, args, which):
    mpmath.mp.prec = 200 if which not in ("sin", "cos") else 1200
    f = dict(exp=mpmath.exp, log=mpmath.log, atan2=mpmath.atan2, asin=mpmath.asin,
             sin=mpmath.sin, cos=mpmath.cos)[which]
    worst = 0.0
    for i in range(vals.size):
        ref = f(*[mpmath.mpf(float(a[i])) for a in args])
        rf = float(ref)
        sp = float(np.spacing(abs(rf))) if rf != 0.0 else 5e-324
        worst = max(worst, abs(float((mpmath.mpf(float(vals[i])) - ref) / sp)))
    return worst


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repetitions and error samples")
    ap.add_argument("--only", default="", help="comma-separated names' prefixes (exp,log,...)")
    a = ap.parse_args(argv)
    only = [w.strip() for w in a.only.split(",") if w.strip()]
    runs = 5 if a.quick else 9
    reps = 20000 if a.quick else 100000
    n_err = 2000 if a.quick else 20000
    rng = np.random.default_rng(17)
    ref_name = "mpmath" if mpmath is not None else "math.* (glibc)"
    print(f"32-lane loop, {ROWS} rows x {LANES} lanes, median of {runs} runs of {reps} rows; "
          f"ulp errors over {n_err} points against {ref_name}")
    head = f"{'function':<16} {'math ns':>8} {'v* ns':>8} {'speedup':>8} {'math ulp':>9} {'v* ulp':>8}  vector IR / asm"
    print(head)
    print("-" * len(head))
    for name, mf, vf, arity, which in CASES:
        if only and not any(name.startswith(w) for w in only):
            continue
        args = tuple(np.ascontiguousarray(v) for v in _inputs(name, rng, (ROWS, LANES)))
        mk = _loop1 if arity == 1 else _loop2
        lm, lv = mk(mf), mk(vf)
        t_m = _time_ns(lm, args, reps, runs)
        t_v = _time_ns(lv, args, reps, runs)
        sig = lv.signatures[0]
        vir, vasm = _vector_check(lv, sig)
        mir, masm = _vector_check(lm, lm.signatures[0])
        # errors
        eargs = tuple(v.ravel() for v in _inputs(name, rng, (n_err,)))
        mapper = _map1 if arity == 1 else _map2
        vv = np.empty(n_err)
        mv = np.empty(n_err)
        mapper(vf)(*eargs, vv)
        mapper(mf)(*eargs, mv)
        if mpmath is not None:
            e_v = _max_ulp_mpmath(vv, eargs, which)
            e_m = _max_ulp_mpmath(mv, eargs, which)
        else:
            e_v = _max_ulp(vv, mv)
            e_m = 0.0
        print(f"{name:<16} {t_m:8.2f} {t_v:8.2f} {t_m / t_v:7.2f}x {e_m:9.3f} {e_v:8.3f}  "
              f"v*: {'yes' if vir else 'no'} / {'yes' if vasm else 'no'}"
              f"   (math loop: {'yes' if mir else 'no'} / {'yes' if masm else 'no'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
