"""Fused multiply-adds in the physics (sim_core/physics/fused.py): each is exactly rounded (the
exact a b + c, rounded once, checked against rational arithmetic), the same bits in a
vectorised loop as one at a time (so a batch lane keeps the single aircraft's bits) and on a
numba target without FMA instructions (libm's ``fma`` then)."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
from numba import njit

from sim_core.physics.fused import dot3, fma, rk4_sum

ROOT = Path(__file__).resolve().parents[1]


@njit
def _fma_each(A, B, C, out):
    for i in range(A.shape[0]):
        out[i] = fma(A[i], B[i], C[i])


@njit
def _dot3_each(M, out):
    for i in range(M.shape[1]):
        out[i] = dot3(M[0, i], M[1, i], M[2, i], M[3, i], M[4, i], M[5, i])


@njit
def _rk4_each(M, dt, out):
    for i in range(M.shape[1]):
        out[i] = rk4_sum(M[0, i], dt, M[1, i], M[2, i], M[3, i], M[4, i])


@njit
def _fma_one(a, b, c):
    return fma(a, b, c)


def exact_fma(a: float, b: float, c: float) -> float:
    """a b + c rounded once to the nearest double (Fraction to float rounds correctly)."""
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def operands(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Products near cancellation (c close to -a b), where one rounding and two differ."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4, size=n)
    b = rng.normal(size=n) * 10.0 ** rng.integers(-3, 4, size=n)
    c = -(a * b) * (1.0 + rng.normal(size=n) * 1e-9)
    return a, b, c


def test_one_rounding():
    x = 1.0 + 2.0 ** -30
    assert x * x - (1.0 + 2.0 ** -29) == 0.0           # two roundings lose the 2^-60
    assert _fma_one(x, x, -(1.0 + 2.0 ** -29)) == 2.0 ** -60
    a, b, c = operands(2000, 1)
    out = np.empty_like(a)
    _fma_each(a, b, c, out)
    exact = np.array([exact_fma(*v) for v in zip(a.tolist(), b.tolist(), c.tolist())])
    assert np.array_equal(out, exact)
    assert not np.array_equal(out, a * b + c)            # the test can tell fused from unfused


def test_the_same_bits_one_at_a_time_and_in_a_loop():
    a, b, c = operands(515, 2)                           # not a multiple of the vector width
    out = np.empty_like(a)
    _fma_each(a, b, c, out)
    assert [_fma_one(*v) for v in zip(a.tolist(), b.tolist(), c.tolist())] == out.tolist()


def test_dot3_and_rk4_sum_are_their_stated_fused_sums():
    rng = np.random.default_rng(3)
    M = rng.normal(size=(6, 300)) * 10.0 ** rng.integers(-2, 3, size=(6, 300))
    got = np.empty(300)
    _dot3_each(M, got)
    for i in range(300):
        a0, a1, a2, b0, b1, b2 = M[:, i].tolist()
        assert got[i] == exact_fma(a0, b0, exact_fma(a1, b1, a2 * b2))
    dt = 1e-3
    _rk4_each(M, dt, got)
    for i in range(300):
        x, k1, k2, k3, k4 = M[:5, i].tolist()
        assert got[i] == exact_fma(dt / 6.0, k1 + 2.0 * k2 + 2.0 * k3 + k4, x)


def test_the_same_bits_on_a_target_without_fma():
    """A numba target without FMA instructions (``NUMBA_CPU_NAME=generic``) computes libm's
    ``fma``: the same, exactly rounded, bits."""
    a, b, c = operands(400, 4)
    out = np.empty_like(a)
    _fma_each(a, b, c, out)
    code = (
        "import json, sys, numpy as np\n"
        "from numba import njit\n"
        "from sim_core.physics.fused import fma\n"
        "@njit\n"
        "def f(A, B, C, out):\n"
        "    for i in range(A.shape[0]):\n"
        "        out[i] = fma(A[i], B[i], C[i])\n"
        "a, b, c = (np.array(v) for v in json.loads(sys.stdin.read()))\n"
        "out = np.empty_like(a)\n"
        "f(a, b, c, out)\n"
        "print(json.dumps([out.tolist(), 'vfmadd' in f.inspect_asm(f.signatures[0])]))\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_CPU")}
    env["NUMBA_CPU_NAME"] = "generic"
    p = subprocess.run([sys.executable, "-c", code], input=json.dumps([a.tolist(), b.tolist(), c.tolist()]),
                       capture_output=True, text=True, cwd=ROOT, env=env, timeout=600)
    assert p.returncode == 0, p.stderr
    values, used_fma_instruction = json.loads(p.stdout.splitlines()[-1])
    assert not used_fma_instruction
    assert values == out.tolist()
