"""Per-part profile of the batch kernel's lanes (a block of ``BATCH_BLOCK`` aircraft; not a test).

``step_profile.py`` does this for the single aircraft. Here each loop over lanes of
``kernel._eval_block`` is timed on its own, in a compiled loop over a full block of a half-thrust
ground roll (the lanes' states spread over 32 consecutive steps of it, so that no two lanes are
the same), the same calls on the same arrays; then the whole derivative (``eval_block``, with
every diagnostic, ``eval_block_step``, with what the step reads, and ``eval_block_stage``, without)
and the whole step (``run_batch`` with every
aircraft in one block, one thread). The parts are:

- kinematics: L_EB, earth velocity, ground and air speed (``body_kinematics``);
- the density and the flow angles (``block_angles``: ``isa_density``, ``aero_angles``' parts, its
  atan2, asin and exp four lanes per call of glibc's vector maths);
- airframe forces: coefficients, thrust, gravity (``airframe_forces``);
- each strut's turning angle and oleo-pneumatic force (``block_strut_inputs``: ``strut_turn`` and
  ``oleo_pneumatic`` where they need a transcendental function);
- each strut's forces and state derivatives (``block_strut_forces``: ``strut_core``), with and
  without diagnostics;
- the structure points' bound (``struct_bound``; the points themselves are skipped on the roll);
- the rigid body (``rigid_body``).

Figures are ns per lane (one aircraft), thread CPU time, medians of interleaved repeats. Each
timed loop also writes to its outputs, as the kernel does; a loop that the kernel shares with
others (its W array's traffic) costs a little more or less alone, so the parts need not add up
exactly to the derivative: the rest is printed as what remains.

    .venv/bin/python bench/block_profile.py [--repeats 9]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from numba import njit
from numba.np.arrayobj import reshape_unchecked

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim_core.physics import layout as ix  # noqa: E402
from sim_core.physics.layout import DIAG_ALL, DIAG_NONE  # noqa: E402
from sim_core.physics.kernel import (BATCH_BLOCK, N_W, W_ALPHA, W_BETA, W_CA, W_CPSI, W_E1, W_E2, W_F,  # noqa: E402
                                     W_FIMP, W_FPN, W_GS, W_H, W_MASS, W_PSI, W_RHO, W_SA, W_SKIP, W_SPSI,
                                     W_THRUST, W_UA, W_V, W_VA, W_VED, W_VEE, W_VEN, W_WA, airframe_forces,
                                     block_angles, block_strut_forces, block_strut_inputs, body_kinematics,
                                     derive_params, eval_block, eval_block_stage, eval_block_step, point_extent, project_body,
                                     project_strut, rigid_body, run_batch, struct_bound)
from sim_core.scenario import load_scenario  # noqa: E402
from sim_core.simulation import Simulation  # noqa: E402

_P = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)
_BLK = BATCH_BLOCK


@njit(inline="always", **_P)
def _views(X_, B_, S_, U_, dX_, dS_, W_):
    """The arrays with the lane count and strides as compile-time constants, as
    ``kernel._eval_block`` has them (without, the strut loop stays scalar)."""
    return (reshape_unchecked(X_, (X_.shape[0], _BLK), (_BLK * 8, 8)),
            reshape_unchecked(B_, (B_.shape[0], _BLK), (_BLK * 8, 8)),
            reshape_unchecked(S_, (S_.shape[0], S_.shape[1], _BLK), (S_.shape[1] * _BLK * 8, _BLK * 8, 8)),
            reshape_unchecked(U_, (U_.shape[0], _BLK), (_BLK * 8, 8)),
            reshape_unchecked(dX_, (dX_.shape[0], _BLK), (_BLK * 8, 8)),
            reshape_unchecked(dS_, (dS_.shape[0], dS_.shape[1], _BLK), (dS_.shape[1] * _BLK * 8, _BLK * 8, 8)),
            reshape_unchecked(W_, (N_W, _BLK), (_BLK * 8, 8)))


@njit(**_P)
def _kin(X_, B_, S_, U_, dX_, dS_, W_, P, pmax, n, m):
    X, B, S, U, dX, dS, W = _views(X_, B_, S_, U_, dX_, dS_, W_)
    for _ in range(n):
        for k in range(m):
            (W[0, k], W[1, k], W[2, k], W[3, k], W[4, k], W[5, k], W[6, k], W[7, k], W[8, k], W[W_VEN, k],
             W[W_VEE, k], W[W_VED, k], W[W_GS, k], W[W_UA, k], W[W_VA, k], W[W_WA, k],
             W[W_H, k]) = body_kinematics(X, B, k)


@njit(**_P)
def _trans(X_, B_, S_, U_, dX_, dS_, W_, P, pmax, n, m):
    X, B, S, U, dX, dS, W = _views(X_, B_, S_, U_, dX_, dS_, W_)
    for _ in range(n):
        block_angles(W, B, m)


@njit(**_P)
def _airframe(X_, B_, S_, U_, dX_, dS_, W_, P, pmax, n, m):
    X, B, S, U, dX, dS, W = _views(X_, B_, S_, U_, dX_, dS_, W_)
    for _ in range(n):
        for k in range(m):
            (W[W_F, k], W[W_F + 1, k], W[W_F + 2, k], W[W_F + 3, k], W[W_F + 4, k], W[W_F + 5, k],
             W[W_THRUST, k]) = airframe_forces(
                X, B, U, k, W[6, k], W[7, k], W[8, k], W[W_UA, k], W[W_VA, k], W[W_WA, k], W[W_RHO, k],
                W[W_V, k], W[W_ALPHA, k], W[W_BETA, k], W[W_E1, k], W[W_E2, k], W[W_SA, k], W[W_CA, k])


@njit(**_P)
def _turn(X_, B_, S_, U_, dX_, dS_, W_, P, pmax, n, m, T):
    X, B, S, U, dX, dS, W = _views(X_, B_, S_, U_, dX_, dS_, W_)
    for _ in range(n):
        for i in range(S.shape[0]):
            block_strut_inputs(X, B, S, U, W, T, 0.0, i, ix.N_BODY_STATES + ix.STRUT_STATES * i, m, DIAG_NONE)


@njit(**_P)
def _struts(X_, B_, S_, U_, dX_, dS_, W_, P, pmax, n, m):
    _struts_loop(X_, B_, S_, U_, dX_, dS_, W_, n, m, DIAG_ALL)


@njit(**_P)
def _struts_stage(X_, B_, S_, U_, dX_, dS_, W_, P, pmax, n, m):
    _struts_loop(X_, B_, S_, U_, dX_, dS_, W_, n, m, DIAG_NONE)


@njit(inline="always", **_P)
def _struts_loop(X_, B_, S_, U_, dX_, dS_, W_, n, m, diag):
    """``diag`` a constant, as in ``kernel._eval_block`` (its branches pruned)."""
    X, B, S, U, dX, dS, W = _views(X_, B_, S_, U_, dX_, dS_, W_)
    for _ in range(n):
        for i in range(S.shape[0]):
            block_strut_forces(X, B, S, U, W, dX, dS, i, ix.N_BODY_STATES + ix.STRUT_STATES * i, m, diag)


@njit(**_P)
def _bound(X_, B_, S_, U_, dX_, dS_, W_, P, pmax_, n, m):
    X, B, S, U, dX, dS, W = _views(X_, B_, S_, U_, dX_, dS_, W_)
    pmax = reshape_unchecked(pmax_, (6, _BLK), (_BLK * 8, 8))
    for _ in range(n):
        for k in range(m):
            W[W_SKIP, k] = struct_bound(X, k, pmax, W[6, k], W[7, k], W[8, k])


@njit(**_P)
def _rigid(X_, B_, S_, U_, dX_, dS_, W_, P, pmax, n, m):
    X, B, S, U, dX, dS, W = _views(X_, B_, S_, U_, dX_, dS_, W_)
    for _ in range(n):
        for k in range(m):
            rigid_body(X, B, U, k, dX, W[W_F, k], W[W_F + 1, k], W[W_F + 2, k], W[W_F + 3, k],
                       W[W_F + 4, k], W[W_F + 5, k], W[W_MASS, k], W[W_VEN, k], W[W_VEE, k], W[W_VED, k],
                       True)


@njit(**_P)
def _project(X_, B_, S_, U_, dX_, dS_, W_, P, pmax, n, m):
    """The step's projections, as ``kernel._run_block`` makes them on every lane still going (on a
    copy of the state in ``dX``, so that the state itself does not drift)."""
    X, B, S, U, dX, dS, W = _views(X_, B_, S_, U_, dX_, dS_, W_)
    for _ in range(n):
        for j in range(X.shape[0]):
            for k in range(m):
                dX[j, k] = X[j, k]
        for k in range(m):
            project_body(dX, k)
        for s in range(S.shape[0]):
            for k in range(m):
                project_strut(dX, k, S, s, B, dS)


@njit(**_P)
def _copy(X_, B_, S_, U_, dX_, dS_, W_, P, pmax, n, m):
    """``_project``'s copy alone."""
    X, B, S, U, dX, dS, W = _views(X_, B_, S_, U_, dX_, dS_, W_)
    for _ in range(n):
        for j in range(X.shape[0]):
            for k in range(m):
                dX[j, k] = X[j, k]


@njit(**_P)
def _deriv(X, T, B, S, P, U, pmax, dX, dS, dG, flags, thr, W, n):
    for _ in range(n):
        eval_block(X, T, 0.0, B, S, P, U, pmax, dX, dS, dG, flags, thr, W, _BLK)


@njit(**_P)
def _deriv_step(X, T, B, S, P, U, pmax, dX, dS, dG, flags, thr, W, n):
    for _ in range(n):
        eval_block_step(X, T, 0.0, B, S, P, U, pmax, dX, dS, dG, flags, thr, W, _BLK)


@njit(**_P)
def _deriv_stage(X, T, B, S, P, U, pmax, dX, dS, dG, flags, thr, W, n):
    for _ in range(n):
        eval_block_stage(X, T, 0.0, B, S, P, U, pmax, dX, dS, dG, flags, thr, W, _BLK)


def profile(repeats: int = 9, n: int = 2000) -> dict[str, float]:
    """ns per lane of each part of one derivative, of the derivatives, and of the whole RK4 step."""
    sim = Simulation(load_scenario(ROOT / "assets" / "scenarios" / "half_thrust.toml"))
    sim.advance(100)   # past the first touchdown event, rolling on all three struts
    xs = []
    for _ in range(_BLK):
        sim.advance(1)
        xs.append(sim.x.copy())
    nx, ns, npts = sim.x.shape[0], sim.S.shape[0], sim.P.shape[0]
    X = np.ascontiguousarray(np.array(xs).T)                                   # (nx, BLK)
    B = np.empty((ix.N_BODY_EXT, _BLK))
    S = np.empty((ns, ix.N_STRUT_EXT, _BLK))
    B[:ix.N_BODY_PARAMS] = sim.B[:, None]
    S[:, :ix.N_STRUT_PARAMS] = sim.S[:, :, None]
    P = np.ascontiguousarray(np.repeat(sim.P[:, :, None], _BLK, axis=2))
    U = np.ascontiguousarray(np.repeat(sim.U[:, None], _BLK, axis=1))
    pmax = np.zeros((6, _BLK))
    for k in range(_BLK):
        derive_params(B, S, k)
        point_extent(P, pmax, k)
    T = np.full(_BLK, sim.t)
    dX = np.zeros((nx, _BLK))
    dS = np.zeros((ns, ix.N_STRUT_DIAG, _BLK))
    dG = np.zeros((ix.N_GLOBAL_DIAG, _BLK))
    flags = np.zeros((ns + npts, _BLK), dtype=np.int64)
    thr = np.zeros(_BLK, dtype=np.int64)
    W = np.zeros((N_W, _BLK))
    _deriv(X, T, B, S, P, U, pmax, dX, dS, dG, flags, thr, W, 1)   # fills W as the parts need it
    assert np.all(np.isfinite(dX)) and np.all(dS[:, ix.D_WOW] > 0.5), "the block is not rolling on its gear"

    # the whole step: every aircraft of the block in one block, one thread
    K, n_steps = _BLK, n // 4
    Xk = np.ascontiguousarray(X.T)
    Bk, Sk = np.tile(sim.B, (K, 1)), np.tile(sim.S, (K, 1, 1))
    Pk, Uk = np.tile(sim.P, (K, 1, 1)), np.tile(sim.U, (K, 1))
    flk = np.tile(sim.flags, (K, 1))
    rec = np.empty((K, 0, 1))
    peaks, out = np.zeros((K, ns, 2)), np.zeros((K, 3), dtype=np.int64)
    no_ev = (np.zeros((K, 64), dtype=np.int64), np.zeros((K, 64, flk.shape[1]), dtype=np.int64),
             np.zeros((K, 64, nx)), np.zeros(K, dtype=np.int64))

    Xsame = np.tile(xs[0], (K, 1))

    def step(x0=Xk):
        no_ev[3][:] = 0
        run_batch(x0.copy(), np.full(K, sim.step, dtype=np.int64), np.full(K, n_steps, dtype=np.int64), sim.dt,
                  Bk, Sk, Pk, Uk, flk.copy(), 0, rec, np.zeros(K, dtype=np.int64), peaks, out, *no_ev, 0.0, 1)
        assert np.all(out[:, 0] == n_steps), "the profile's block stopped early"

    arrays = (X, B, S, U, dX, dS, W, P, pmax)
    jobs = {
        "kin": lambda: _kin(*arrays, n, _BLK),
        "trans": lambda: _trans(*arrays, n, _BLK),
        "airframe": lambda: _airframe(*arrays, n, _BLK),
        "turn": lambda: _turn(*arrays, n, _BLK, T),
        "struts": lambda: _struts(*arrays, n, _BLK),
        "struts_stage": lambda: _struts_stage(*arrays, n, _BLK),
        "bound": lambda: _bound(*arrays, n, _BLK),
        "rigid": lambda: _rigid(*arrays, n, _BLK),
        "project": lambda: _project(*arrays, n, _BLK),
        "copy": lambda: _copy(*arrays, n, _BLK),
        "deriv": lambda: _deriv(X, T, B, S, P, U, pmax, dX, dS, dG, flags, thr, W, n),
        "deriv_step": lambda: _deriv_step(X, T, B, S, P, U, pmax, dX, dS, dG, flags, thr, W, n),
        "deriv_stage": lambda: _deriv_stage(X, T, B, S, P, U, pmax, dX, dS, dG, flags, thr, W, n),
        "step": step,
        "step_same": lambda: step(Xsame),
    }
    for fn in jobs.values():   # compile and warm up
        fn()
    t = {k: [] for k in jobs}
    for _ in range(repeats):      # interleaved, so a busy spell hits every part alike
        for name, fn in jobs.items():
            t0 = time.thread_time()
            fn()
            count = K * n_steps if name.startswith("step") else _BLK * n
            t[name].append((time.thread_time() - t0) / count * 1e9)
    return {k: statistics.median(v) for k, v in t.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args(argv)
    m = profile(args.repeats)
    stage_parts = {
        "kinematics": m["kin"],
        "density and flow angles (block_angles)": m["trans"],
        "airframe forces": m["airframe"],
        "struts: turning angle and oleo force": m["turn"],
        "struts: forces and derivatives": m["struts_stage"],
        "structure points' bound": m["bound"],
        "rigid body": m["rigid"],
    }
    print(f"batch lanes, ns per lane (block of {_BLK}, half-thrust roll), medians of {args.repeats}:")
    print(f"  one derivative without diagnostics (RK4 stages 2-4): {m['deriv_stage']:7.1f}")
    for name, v in stage_parts.items():
        print(f"    {name:40s} {v:7.1f}  ({100 * v / m['deriv_stage']:4.1f} %)")
    rest = m["deriv_stage"] - sum(stage_parts.values())
    print(f"    {'what remains (sums, W traffic, calls)':40s} {rest:7.1f}  ({100 * rest / m['deriv_stage']:4.1f} %)")
    print(f"  one derivative with every diagnostic (stage 1 of a step that records a row): {m['deriv']:7.1f}   "
          f"(struts with diagnostics {m['struts']:.1f} against {m['struts_stage']:.1f})")
    print(f"  one derivative with what the step reads (stage 1 of the other steps): {m['deriv_step']:7.1f}")
    derivs = m["deriv_step"] + 3 * m["deriv_stage"]
    print(f"  the whole RK4 step (run_batch, one block, one thread, no rows): {m['step']:7.1f}")
    print(f"    the same with every lane in the same state (as bench_physics.py's batch): {m['step_same']:7.1f}")
    print(f"    of which the projections (project_body, project_strut on every strut): "
          f"{m['project'] - m['copy']:7.1f}")
    print(f"    four derivatives {derivs:7.1f} ({100 * derivs / m['step']:4.1f} %), "
          f"bookkeeping (stages, events, peaks, projection) {m['step'] - derivs:7.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
