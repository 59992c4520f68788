"""Per-part profile of the single-aircraft RK4 step (used by ``bench_physics.py``; not a test).

Each part of the derivative is timed on its own in a compiled loop over 64 consecutive states of
a half-thrust ground roll (so nothing is loop-invariant), the same calls ``eval_lane_at`` makes;
the whole derivative and the whole step (``run_aircraft``, with and without recording at the
record rate) are timed the same way, and the rest follows by difference:

- rotations and kinematics: L_EB, earth velocity, ground and air speed;
- aerodynamics: ISA density, angles (atan2, asin, exp, sin, cos), coefficients, thrust, gravity;
- gear: each strut's turning angle and its forces and state derivatives;
- structure points: the bound that skips them, or all of them when it does not;
- rigid body, sums, flags and diagnostics: one derivative with what the step reads
  (``DIAG_STEP``, a step that records no row) and three without diagnostics (RK4's later stages,
  ``DIAG_NONE``) less the parts above (which are timed with ``DIAG_STEP``, so a little of the
  stages' saving shows here);
- RK4 bookkeeping: four stages, the event checks, the projection, less those derivatives;
- recording: rows at the record rate, with every diagnostic (``DIAG_ALL``) at their steps.

Figures are per RK4 step (four derivatives), CPU time of the thread, medians of interleaved
repeats, so that other work on the machine disturbs them less than wall time would.
"""
from __future__ import annotations

import statistics
import time

import numpy as np
from numba import njit

from sim_core.physics import layout as ix
from sim_core.physics.layout import DIAG_ALL, DIAG_NONE, DIAG_STEP
from sim_core.physics.aero import aero_angles
from sim_core.physics.atmosphere import isa_density
from sim_core.physics.gear import struts_forces_at
from sim_core.physics.kernel import (STRUCT_SKIP_M, airframe_forces, body_kinematics, eval_lane_at,
                                     extended_params, point_extent, record_width, run_aircraft,
                                     struct_bound)
from sim_core.physics.structure import structure_point

NSTATE = 64   # states cycled through (a power of two)
_P = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)


@njit(**_P)
def _kin(XS, B, n):
    acc = 0.0
    for it in range(n):
        r = body_kinematics(XS[it & (NSTATE - 1)], B, 0)
        acc += r[0] + r[12] + r[16]
    return acc


@njit(**_P)
def _aero(XS, B, U, n):
    acc = 0.0
    for it in range(n):
        X = XS[it & (NSTATE - 1)]
        r = body_kinematics(X, B, 0)
        rho = isa_density(r[16])
        V, alpha, beta, e1, e2, sa, ca = aero_angles(B, 0, r[13], r[14], r[15])
        f = airframe_forces(X, B, U, 0, r[6], r[7], r[8], r[13], r[14], r[15], rho, V, alpha, beta, e1,
                            e2, sa, ca)
        acc += f[0] + f[2] + f[4] + r[0]
    return acc


@njit(**_P)
def _gear(XS, B, S, U, dX, dS, n):
    acc = 0.0
    for it in range(n):
        X = XS[it & (NSTATE - 1)]
        r = body_kinematics(X, B, 0)
        # as eval_lane_at does: the struts part by part (turning angle, oleo, runway, forces)
        f = struts_forces_at(X.ctypes.data, 1.0, B.ctypes.data, S.ctypes.data, U.ctypes.data, dX.ctypes.data,
                             dS.ctypes.data, S.shape[0], r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8],
                             r[12], X[ix.GEAR, 0] >= 0.999, B[ix.B_RWY_ON, 0] > 0.5, DIAG_STEP)
        acc += f[0] + f[2] + f[4]
        acc += r[0]
    return acc


@njit(**_P)
def _points(XS, B, P, pmax, n, every_point):
    acc = 0.0
    for it in range(n):
        X = XS[it & (NSTATE - 1)]
        r = body_kinematics(X, B, 0)
        if every_point or struct_bound(X, 0, pmax, r[6], r[7], r[8]) >= STRUCT_SKIP_M:
            for j in range(P.shape[0]):
                f = structure_point(B, 0, P[j, 0, 0], P[j, 1, 0], P[j, 2, 0], r[0], r[1], r[2], r[3], r[4],
                                    r[5], r[6], r[7], r[8], X[ix.X_D, 0], X[ix.U, 0], X[ix.V, 0], X[ix.W, 0],
                                    X[ix.P, 0], X[ix.Q, 0], X[ix.R, 0])
                acc += f[0] + f[2]
        acc += r[0]
    return acc


@njit(inline="always", **_P)
def _deriv_loop(XS, B, S, P, U, pmax, dX, dS, dG, flags, n, diag):
    """``diag`` a constant, as in ``kernel._run_lane`` (its branches pruned)."""
    acc = 0.0
    for it in range(n):
        eval_lane_at(XS[it & (NSTATE - 1)].ctypes.data, 1.0, B.ctypes.data, S.ctypes.data, P.ctypes.data,
                     U.ctypes.data, pmax.ctypes.data, dX.ctypes.data, dS.ctypes.data, dG.ctypes.data,
                     flags.ctypes.data, S.shape[0], P.shape[0], diag)
        acc += dX[ix.U, 0] + dX[ix.R, 0]
    return acc


@njit(**_P)
def _deriv(XS, B, S, P, U, pmax, dX, dS, dG, flags, n):
    return _deriv_loop(XS, B, S, P, U, pmax, dX, dS, dG, flags, n, DIAG_ALL)


@njit(**_P)
def _deriv_step(XS, B, S, P, U, pmax, dX, dS, dG, flags, n):
    return _deriv_loop(XS, B, S, P, U, pmax, dX, dS, dG, flags, n, DIAG_STEP)


@njit(**_P)
def _deriv_stage(XS, B, S, P, U, pmax, dX, dS, dG, flags, n):
    return _deriv_loop(XS, B, S, P, U, pmax, dX, dS, dG, flags, n, DIAG_NONE)


def profile(sim, n: int = 20000, repeats: int = 7) -> tuple[dict[str, float], float]:
    """ns per RK4 step of each part, and of the whole step with recording, from ``sim`` (a
    Simulation rolling on its gear, advanced by NSTATE steps here)."""
    xs = []
    for _ in range(NSTATE):
        sim.advance(1)
        xs.append(sim.x.copy())
    XS = np.ascontiguousarray(np.array(xs)[:, :, None])          # (NSTATE, nx, 1)
    B, S = extended_params(sim.B, sim.S)   # lane 0, with the derived parameters, as run_aircraft does
    P = np.ascontiguousarray(sim.P[:, :, None])
    U = np.ascontiguousarray(sim.U[:, None])
    ns, npts = S.shape[0], P.shape[0]
    dX = np.zeros((XS.shape[1], 1))
    dS = np.zeros((ns, ix.N_STRUT_DIAG, 1))
    dG = np.zeros((ix.N_GLOBAL_DIAG, 1))
    fl = np.zeros((ns + npts, 1), dtype=np.int64)
    pmax = np.zeros((6, 1))   # point_extent writes rows 0..5
    point_extent(P, pmax, 0)
    flags, peaks = sim.flags.copy(), np.zeros((ns, 2))
    every = sim.scenario.record_every
    n_steps = 3000
    rec = np.empty((n_steps // every + 2, record_width(ns)))
    norec = np.empty((0, record_width(ns)))

    def step(rec_every):
        x = xs[-1].copy()
        done, reason, _ = run_aircraft(x, sim.step, n_steps, sim.dt, sim.B, sim.S, sim.P, sim.U, flags,
                                       rec_every, rec if rec_every else norec, 0, peaks, 0, 0.0, 0.0)
        assert done == n_steps, f"the profile's run stopped ({reason})"

    jobs = {
        "kin": (lambda: _kin(XS, B, n), n),
        "aero": (lambda: _aero(XS, B, U, n), n),
        "gear": (lambda: _gear(XS, B, S, U, dX, dS, n), n),
        "points": (lambda: _points(XS, B, P, pmax, n, False), n),
        "points_all": (lambda: _points(XS, B, P, pmax, n, True), n),
        "deriv": (lambda: _deriv(XS, B, S, P, U, pmax, dX, dS, dG, fl, n), n),
        "deriv_step": (lambda: _deriv_step(XS, B, S, P, U, pmax, dX, dS, dG, fl, n), n),
        "deriv_stage": (lambda: _deriv_stage(XS, B, S, P, U, pmax, dX, dS, dG, fl, n), n),
        "step": (lambda: step(0), n_steps),
        "step_rec": (lambda: step(every), n_steps),
    }
    for fn, _ in jobs.values():   # compile and warm up
        fn()
    t = {k: [] for k in jobs}
    for _ in range(repeats):      # interleaved, so a busy spell hits every part alike
        for name, (fn, count) in jobs.items():
            t0 = time.thread_time()
            fn()
            t[name].append((time.thread_time() - t0) / count * 1e9)
    m = {k: statistics.median(v) for k, v in t.items()}
    kin = m["kin"]
    parts = {
        "rotations and kinematics": 4 * kin,
        "aerodynamics, atmosphere, thrust, gravity": 4 * (m["aero"] - kin),
        f"gear ({ns} struts)": 4 * (m["gear"] - kin),
        f"structure points ({npts}, skipped by the bound)": 4 * (m["points"] - kin),
    }
    # the first stage with what the step reads (a step without a row), three without diagnostics
    derivs = m["deriv_step"] + 3 * m["deriv_stage"]
    parts["rigid body, sums, flags, diagnostics"] = derivs - sum(parts.values())
    parts["RK4 bookkeeping (stages, checks, projection)"] = m["step"] - derivs
    parts["recording (rows at the record rate)"] = m["step_rec"] - m["step"]
    parts["_structure points when not skipped"] = 4 * (m["points_all"] - kin)
    return parts, m["step_rec"]
