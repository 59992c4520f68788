"""The compiled hot path: the pure derivative, the RK4 step and the stepping loops.

``eval_lane_at`` is the derivative ``dx = f(x, t, params, inputs)`` of MODEL.md [2.11-2.16]: it sums
aerodynamics, thrust, gravity, the struts and the structure contacts, and has no side effects
other than writing its outputs (the derivative, diagnostics and contact flags) into the arrays it
is given. Each RK4 step integrates one fixed step with classical RK4 and then applies the
projections that belong to the step, not to the derivative: unit quaternion, actuator limits,
the oleo stops and the friction bristle limit (see ``gear.py``).

``run_aircraft`` loops over steps for one aircraft, recording rows every ``rec_every`` steps and
stopping early (before taking the step) when a weight-on-wheels or structure-contact flag
changes or a pilot-caused threshold is exceeded, so that events and triggers are handled by
ordinary Python at the exact step. ``run_batch`` runs the same loop for many aircraft on all
cores. Everything is ``nogil``: the station's sim thread runs it without holding the GIL.

Layout and speed (issue 17)
---------------------------
Inside the kernel every array has the aircraft last ("structure of arrays"): the state is
``X[j, k]`` for state j of aircraft ("lane") k, the parameters ``B[j, k]``, ``S[i, j, k]``,
``P[j, c, k]``, the inputs ``U[j, k]``. One aircraft is one lane (K = 1, views of its own arrays);
``run_batch`` copies blocks of up to ``BATCH_BLOCK`` aircraft (a block's lanes in groups of
four, ``block_width``) into this layout and advances a whole block together, stage by stage,
with one loop over the lanes around each part (kinematics, aerodynamics, each strut, each
structure point, rigid body, RK4 sums), so that the compiler
vectorises those loops (4 lanes per AVX2 instruction here). Only aircraft with steps to take get
a lane, and a block whose lanes have mostly stopped (events) hands the last few to the
one-aircraft loop, so idle lanes cost little. ``plan_batch`` decides which aircraft run in
blocks and which alone, and shares them out so that the cores finish together. The
transcendental functions (``atan2``, ``asin``, ``exp``, ``sin``, ``cos``, ``pow``) sit in loops of
their own (``block_angles``, ``block_strut_inputs``), so the arithmetic loops have no calls; the
flow angles' ``atan2``, ``asin`` and ``exp`` come from glibc's vector maths, four lanes a call in
the batch and one value a call in the single aircraft, with the same bits either way
(``mvec.py``, twelfth round). Both paths call the same physics functions in the same order with
the same operations, and nothing is compiled with fastmath, so a lane of the batch gives the
bytes of the single aircraft (``tests/test_sweep.py``).

Second round (issue 17): the kernel's entry points (``run_aircraft``, ``diagnostics``,
``_batch_block``) copy the parameters with derived ones appended (``derive_params``:
reciprocals of constant parameters, the stall blend's e1 e2, the struts' y axes), so the
derivative multiplies where it divided; the aerodynamics take sin and cos of alpha from ratios
and one exponential from the other (``aero.aero_angles``). These change the last bits of the
results (within 1e-9 of each quantity's scale: ``tests/test_golden_tolerance.py``); both paths
make the same rewrites, so a batch lane still gives the single aircraft's bytes. RK4's stages
2-4 call the derivative without the diagnostics nobody reads (``diag`` ``DIAG_NONE``: the same
derivative), and the first stage fills every diagnostic only at a step that records a row
(``DIAG_ALL``); at the others only what the step reads (``DIAG_STEP``: the flags, the threshold
forces and peaks, the friction limits; eighteenth round).
The step passes the derivative its arrays by address (``eval_lane_at``, tenth round): a call with
ten arrays as arguments cost more than a tenth of the step.

The hot functions are compiled with ``_nrt=False`` (no reference counting: nothing in them
allocates) and the physics helpers are inlined into them: numba's reference counting of array
arguments (atomic operations at every call) cost more than the physics did. Structure points
are skipped for a lane when a cheap bound puts all of them above the runway (``_struct_bound``).

Record row layout (``record_width``): t, the state, the global diagnostics, the strut
diagnostics (strut-major), the inputs.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from numba.np.arrayobj import reshape_unchecked

from . import layout as ix
from .layout import DIAG_ALL, DIAG_NONE, DIAG_STEP
from .aero import aero_angles, aero_coeffs, angle_inputs, angles_finish, blend_input
from .atmosphere import ISA_LAST, isa_clamp, isa_density, isa_polynomial, isa_position
from .fused import dot3, fma, rk4_sum
from .gear import (fold_cos, lane_views, oleo_pneumatic, steering_psi, strut_core, strut_runway, strut_turn,
                   struts_forces_at, turn_is_plain)
from .mvec import asin_1, asin_4, atan2_1, atan2_4, exp_1, exp_4
from .rotations import dcm_values
from .structure import structure_point
from .views import f64_view, i64_view

_LANE = dict(cache=True, nogil=True, error_model="numpy", _nrt=False, inline="always")
_NORC = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)

# A lane's structure points are skipped while the bound on their depth is below this [m]: far
# more than the rounding of the bound, far less than any contact.
STRUCT_SKIP_M = -1e-6
# ``project_strut`` skips its bristle clamps for a bristle whose spring force is below this
# fraction of each limit (and of the limit of their sum): then the clamps, computed exactly,
# would leave it as it is; 1e-9 is some 10^6 times the relative rounding of either side
BRISTLE_INSIDE = 1.0 - 1e-9

# Aircraft per block of the batch kernel: a compile-time constant (a multiple of the vector
# width), so that the rows of a block's arrays lie a known distance apart and the compiler can
# vectorise the loops over lanes without run-time overlap checks (it gives up after a handful
# of those). A block of fewer aircraft runs on fewer lanes (``block_width``: its loops stop at
# its width), its last lanes idle up to a multiple of LANE_GROUP.
BATCH_BLOCK = 32
_BLK = BATCH_BLOCK
# A block's lanes come in groups of this many (AVX2's doubles per instruction): a block of m
# aircraft runs on block_width(m) lanes, its loops over lanes without a scalar remainder.
LANE_GROUP = 4


@njit(cache=True, nogil=True)
def block_width(m):
    """The lanes a block of ``m`` aircraft (1 to ``BATCH_BLOCK``) runs on: ``m`` rounded up to
    a multiple of ``LANE_GROUP``."""
    return min(_BLK, -(-m // LANE_GROUP) * LANE_GROUP)


def record_width(n_struts: int) -> int:
    return 1 + ix.state_size(n_struts) + ix.N_GLOBAL_DIAG + n_struts * ix.N_STRUT_DIAG + ix.N_INPUTS


# --- the physics of one lane, in parts ---------------------------------------------------------
@njit(**_LANE)
def body_kinematics(X, B, k):
    """L_EB (nine numbers, row by row), the velocity in earth axes, the ground speed, the
    air-relative body velocity and the altitude above sea level of lane ``k``."""
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = dcm_values(X[ix.Q0, k], X[ix.Q1, k], X[ix.Q2, k],
                                                             X[ix.Q3, k])
    u, v, w = X[ix.U, k], X[ix.V, k], X[ix.W, k]
    ven = dot3(R00, R01, R02, u, v, w)
    vee = dot3(R10, R11, R12, u, v, w)
    ved = dot3(R20, R21, R22, u, v, w)
    gs = math.sqrt(fma(ven, ven, vee * vee))
    wn, we, wd = B[ix.B_WIND_N, k], B[ix.B_WIND_E, k], B[ix.B_WIND_D, k]
    ua = u - dot3(R00, R10, R20, wn, we, wd)
    va = v - dot3(R01, R11, R21, wn, we, wd)
    wa = w - dot3(R02, R12, R22, wn, we, wd)
    h = B[ix.B_RWY_ELEV, k] - X[ix.X_D, k]
    return R00, R01, R02, R10, R11, R12, R20, R21, R22, ven, vee, ved, gs, ua, va, wa, h


@njit(**_LANE)
def airframe_forces(X, B, U, k, R20, R21, R22, ua, va, wa, rho, V, alpha, beta, e1, e2, sa, ca):
    """Aerodynamics, thrust along body x on the thrust line [VI.A2] and gravity on the airframe
    (the wheels' weight comes in through the struts) [2.14]: (Fx, Fy, Fz, Mx, My, Mz, thrust)."""
    Fx, Fy, Fz, Mx, My, Mz = aero_coeffs(
        B, k, ua, va, wa, X[ix.P, k], X[ix.Q, k], X[ix.R, k], U[ix.IN_ELEVATOR, k], U[ix.IN_AILERON, k],
        U[ix.IN_RUDDER, k], X[ix.FLAP, k], X[ix.GEAR, k], rho, V, alpha, beta, e1, e2, sa, ca)
    thrust = X[ix.ENG, k] * B[ix.B_THRUST_MAX, k]
    ey, ez = B[ix.B_ENG_Y, k], B[ix.B_ENG_Z, k]
    Fx += thrust
    My = fma(ez, thrust, My)
    Mz = fma(-ey, thrust, Mz)
    mass = B[ix.B_MASS_BODY, k]
    g = B[ix.B_G, k]
    Fx = fma(mass * R20, g, Fx)
    Fy = fma(mass * R21, g, Fy)
    Fz = fma(mass * R22, g, Fz)
    return Fx, Fy, Fz, Mx, My, Mz, thrust


@njit(**_LANE)
def over_threshold(S, i, k, dS):
    """A pilot-caused threshold force of strut ``i`` exceeded."""
    return (dS[i, ix.D_F_TIRE, k] > S[i, ix.SP_TH_TIRE, k] or dS[i, ix.D_F_OLEO, k] > S[i, ix.SP_TH_JAM, k]
            or dS[i, ix.D_F_OLEO, k] > S[i, ix.SP_TH_SEVER, k])


@njit(**_LANE)
def struct_bound(X, k, pmax, R20, R21, R22):
    """An upper bound of the depth below the runway of every structure point of lane ``k``:
    the deepest corner of the box round its points (``pmax[c, k]`` the largest coordinate c,
    ``pmax[3 + c, k]`` the smallest). A box, not the largest |coordinate|: the fin top far above
    the CG must not keep the wheels' rollout computing every point."""
    return (X[ix.X_D, k] + max(R20 * pmax[0, k], R20 * pmax[3, k]) + max(R21 * pmax[1, k], R21 * pmax[4, k])
            + max(R22 * pmax[2, k], R22 * pmax[5, k]))


@njit(**_LANE)
def rigid_body(X, B, U, k, dX, Fx, Fy, Fz, Mx, My, Mz, mass, ven, vee, ved, any_wow):
    """The body's derivatives into ``dX[:16, k]``."""
    p, q, r = X[ix.P, k], X[ix.Q, k], X[ix.R, k]
    u, v, w = X[ix.U, k], X[ix.V, k], X[ix.W, k]
    # conservation of linear momentum in body axes [2.11]; the mass includes the wheels, whose
    # motion along their struts is accounted for through the strut forces (see gear.py)
    inv_mass = 1.0 / mass
    udot = fma(Fx, inv_mass, -fma(q, w, -r * v))
    vdot = fma(Fy, inv_mass, -fma(r, u, -p * w))
    wdot = fma(Fz, inv_mass, -fma(p, v, -q * u))
    # conservation of angular momentum with the full inertia tensor [2.12]
    I0 = ix.B_I
    Ii = ix.B_IINV
    hx = dot3(B[I0, k], B[I0 + 1, k], B[I0 + 2, k], p, q, r)
    hy = dot3(B[I0 + 3, k], B[I0 + 4, k], B[I0 + 5, k], p, q, r)
    hz = dot3(B[I0 + 6, k], B[I0 + 7, k], B[I0 + 8, k], p, q, r)
    tx = Mx - fma(q, hz, -r * hy)
    ty = My - fma(r, hx, -p * hz)
    tz = Mz - fma(p, hy, -q * hx)
    dX[ix.P, k] = dot3(B[Ii, k], B[Ii + 1, k], B[Ii + 2, k], tx, ty, tz)
    dX[ix.Q, k] = dot3(B[Ii + 3, k], B[Ii + 4, k], B[Ii + 5, k], tx, ty, tz)
    dX[ix.R, k] = dot3(B[Ii + 6, k], B[Ii + 7, k], B[Ii + 8, k], tx, ty, tz)
    dX[ix.U, k] = udot
    dX[ix.V, k] = vdot
    dX[ix.W, k] = wdot
    # earth position [2.15] and attitude kinematics (quaternion instead of [2.13])
    q0, q1, q2, q3 = X[ix.Q0, k], X[ix.Q1, k], X[ix.Q2, k], X[ix.Q3, k]
    dX[ix.X_N, k] = ven
    dX[ix.X_E, k] = vee
    dX[ix.X_D, k] = ved
    dX[ix.Q0, k] = -0.5 * dot3(q1, q2, q3, p, q, r)
    dX[ix.Q1, k] = 0.5 * fma(q0, p, fma(q2, r, -q3 * q))
    dX[ix.Q2, k] = 0.5 * fma(q0, q, fma(-q1, r, q3 * p))
    dX[ix.Q3, k] = 0.5 * fma(q0, r, fma(q1, q, -q2 * p))
    # actuators: engine spool lag, gear (squat switch: no retraction with weight on wheels), flaps
    dX[ix.ENG, k] = (min(1.0, max(0.0, U[ix.IN_THROTTLE, k])) - X[ix.ENG, k]) * B[ix.BD_INV_ENG_TAU, k]
    gear_pos = X[ix.GEAR, k]
    gear_cmd = 1.0 if U[ix.IN_GEAR, k] >= 0.5 else 0.0
    if gear_cmd < 0.5 and any_wow:
        dX[ix.GEAR, k] = 0.0
    else:
        dX[ix.GEAR, k] = B[ix.B_GEAR_RATE, k] * min(1.0, max(-1.0, (gear_cmd - gear_pos) * 100.0))
    flap = X[ix.FLAP, k]
    flap_cmd = min(1.0, max(0.0, U[ix.IN_FLAP, k]))
    dX[ix.FLAP, k] = B[ix.B_FLAP_RATE, k] * min(1.0, max(-1.0, (flap_cmd - flap) * 100.0))


@njit(**_LANE)
def global_diagnostics(dX, dG, k, gfx, gfy, gfz, gmx, gmy, gmz, n_touch, thrust, alpha, beta, tas, rho):
    """The global diagnostics of lane ``k`` into ``dG[:, k]`` (after ``rigid_body``: the CG
    accelerations are its ``dX`` of u, v, w)."""
    dG[ix.G_FX, k] = gfx
    dG[ix.G_FY, k] = gfy
    dG[ix.G_FZ, k] = gfz
    dG[ix.G_MX, k] = gmx
    dG[ix.G_MY, k] = gmy
    dG[ix.G_MZ, k] = gmz
    dG[ix.G_STRUCT_N, k] = n_touch
    dG[ix.G_THRUST, k] = thrust
    dG[ix.G_ALPHA, k] = alpha
    dG[ix.G_BETA, k] = beta
    dG[ix.G_TAS, k] = tas
    dG[ix.G_RHO, k] = rho
    dG[ix.G_AX, k] = dX[ix.U, k]
    dG[ix.G_AY, k] = dX[ix.V, k]
    dG[ix.G_AZ, k] = dX[ix.W, k]


# The single aircraft's derivative is a function of its own, not inlined into ``_run_lane``
# (tried: the step's code grew and it got slower), called with its arrays' addresses: ten arrays
# as arguments cost about 95 words pushed on each call (``views``), the addresses and the two
# counts that give every shape 13 (issue 17, tenth round). It is not built by inlining a derivative function into
# two wrappers (with and without the diagnostics): numba's inlining copies the callee block by
# block, each block with the callee's whole scope, and for a function this size that took
# minutes (``gear``'s note above ``STRUT_CHUNK``). ``diag`` is a literal argument instead, so
# numba compiles the body once for each value, the branches of the other pruned.
@njit(**_NORC)
def eval_lane_at(x_at, t, b_at, s_at, p_at, u_at, pmax_at, dx_at, ds_at, dg_at, flags_at, ns, npts, diag):
    """The derivative of one aircraft (its arrays by address, C-contiguous, aircraft last with
    K = 1, as ``run_aircraft`` lays them out; ``ns`` struts, ``npts`` structure points). Fills
    ``dX``, the strut diagnostics ``dS``, the global diagnostics ``dG`` and the contact
    ``flags`` (weight on wheels per strut, then touching per structure point). Returns True if a
    pilot-caused threshold force is exceeded. ``diag`` says how much besides ``dX`` is filled:
    ``DIAG_ALL`` everything; ``DIAG_STEP`` what the stepping loop reads (the flags, the result,
    and of ``dS`` the weight on wheels, the oleo and tire forces and the friction limits);
    ``DIAG_NONE`` (RK4's later stages) only ``dS``'s weight on wheels, and the result is False.
    The derivative is the same. ``diag`` must be a compile-time constant (a literal in the
    caller: from Python, call ``eval_one``, ``eval_one_step`` or ``eval_one_stage``)."""
    X, B, S, P, U, pmax, dX, dS, dG, flags = _one_at(x_at, b_at, s_at, p_at, u_at, pmax_at, dx_at, ds_at,
                                                   dg_at, flags_at, ns, npts)
    k = 0
    (R00, R01, R02, R10, R11, R12, R20, R21, R22, ven, vee, ved, gs, ua, va, wa,
     h) = body_kinematics(X, B, k)
    rho = isa_density(h)
    V, alpha, beta, e1, e2, sa, ca = aero_angles(B, k, ua, va, wa)
    Fx, Fy, Fz, Mx, My, Mz, thrust = airframe_forces(X, B, U, k, R20, R21, R22, ua, va, wa, rho, V,
                                                     alpha, beta, e1, e2, sa, ca)
    mass = B[ix.B_MASS_BODY, k]
    xd = X[ix.X_D, k]
    u, v, w = X[ix.U, k], X[ix.V, k], X[ix.W, k]
    p, q, r = X[ix.P, k], X[ix.Q, k], X[ix.R, k]
    deployed = X[ix.GEAR, k] >= 0.999
    any_wow = False
    threshold = False
    rwy = B[ix.B_RWY_ON, k] > 0.5   # a runway condition other than dry (docs/runway.md)
    # the struts part by part, a few at a time (``gear.struts_forces_at``: the same operations as
    # ``strut_core`` strut after strut, so that their long dependent chains overlap)
    gfx, gfy, gfz, gmx, gmy, gmz = struts_forces_at(x_at, t, b_at, s_at, u_at, dx_at, ds_at, ns, R00, R01, R02,
                                                    R10, R11, R12, R20, R21, R22, gs, deployed, rwy, diag)
    for i in range(ns):
        if S[i, ix.SP_ATTACHED, k] > 0.5:
            mass += S[i, ix.SP_M2, k]
        wow = dS[i, ix.D_WOW, k] > 0.5
        any_wow = any_wow or wow
        if diag >= DIAG_STEP:
            flags[i, k] = 1 if wow else 0
            if over_threshold(S, i, k, dS):
                threshold = True
    Fx += gfx
    Fy += gfy
    Fz += gfz
    Mx += gmx
    My += gmy
    Mz += gmz

    n_touch = 0
    if struct_bound(X, k, pmax, R20, R21, R22) < STRUCT_SKIP_M:
        if diag >= DIAG_STEP:
            for j in range(npts):
                flags[ns + j, k] = 0
    else:
        for j in range(npts):
            cfx, cfy, cfz, cmx, cmy, cmz, touching = structure_point(
                B, k, P[j, 0, k], P[j, 1, k], P[j, 2, k], R00, R01, R02, R10, R11, R12, R20, R21, R22,
                xd, u, v, w, p, q, r)
            Fx += cfx
            Fy += cfy
            Fz += cfz
            Mx += cmx
            My += cmy
            Mz += cmz
            if diag >= DIAG_STEP:
                flags[ns + j, k] = 1 if touching else 0
            if touching:
                n_touch += 1
    rigid_body(X, B, U, k, dX, Fx, Fy, Fz, Mx, My, Mz, mass, ven, vee, ved, any_wow)
    if diag == DIAG_ALL:
        global_diagnostics(dX, dG, k, gfx, gfy, gfz, gmx, gmy, gmz, n_touch, thrust, alpha, beta, V, rho)
    return threshold


@njit(**_NORC)
def eval_one(X_, t, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_):
    """``eval_lane_at`` of one aircraft's arrays, with its diagnostics (for callers outside the
    stepping loop: ``diagnostics``, tests, benchmarks)."""
    return _eval_arrays(X_, t, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_, DIAG_ALL)


@njit(**_NORC)
def eval_one_step(X_, t, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_):
    """``eval_one`` with only what the step reads (``DIAG_STEP``: a first stage that records no
    row): the same ``dX``, flags and result."""
    return _eval_arrays(X_, t, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_, DIAG_STEP)


@njit(**_NORC)
def eval_one_stage(X_, t, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_):
    """``eval_one`` without the diagnostics (RK4's stages 2-4): the same ``dX``."""
    return _eval_arrays(X_, t, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_, DIAG_NONE)


@njit(**_LANE)
def _eval_arrays(X_, t, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_, diag):
    """``eval_lane_at`` of the arrays, checked (``diag`` a literal, as there)."""
    _check_one(X_, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_)
    return eval_lane_at(X_.ctypes.data, t, B_.ctypes.data, S_.ctypes.data, P_.ctypes.data, U_.ctypes.data,
                        pmax_.ctypes.data, dX_.ctypes.data, dS_.ctypes.data, dG_.ctypes.data, flags_.ctypes.data,
                        S_.shape[0], P_.shape[0], diag)


@njit(**_LANE)
def _check_one(X_, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_):
    """The arrays ``eval_lane_at`` will rebuild from their addresses (``_one_at``) have those
    shapes and are C-contiguous (else ``AssertionError``: a view of other memory would be
    read)."""
    ns, npts = S_.shape[0], P_.shape[0]
    nx = ix.N_BODY_STATES + ix.STRUT_STATES * ns
    assert (X_.shape == (nx, 1) and B_.shape == (ix.N_BODY_EXT, 1) and S_.shape == (ns, ix.N_STRUT_EXT, 1)
            and P_.shape == (npts, 3, 1) and U_.shape == (ix.N_INPUTS, 1) and pmax_.shape == (6, 1)
            and dX_.shape == (nx, 1) and dS_.shape == (ns, ix.N_STRUT_DIAG, 1)
            and dG_.shape == (ix.N_GLOBAL_DIAG, 1) and flags_.shape == (ns + npts, 1)), \
        "the derivative's arrays: shapes"
    assert (_is_c(X_) and _is_c(B_) and _is_c(S_) and _is_c(P_) and _is_c(U_) and _is_c(pmax_) and _is_c(dX_)
            and _is_c(dS_) and _is_c(dG_) and _is_c(flags_)), "the derivative's arrays must be C-contiguous"


@njit(**_LANE)
def _is_c(a):
    """Whether ``a`` is C-contiguous, as numpy decides it (an empty array is; a dimension of
    length 1 may have any stride); ``a.flags`` would need reference counting."""
    if a.size == 0:
        return True
    expect = a.itemsize
    for i in range(a.ndim - 1, -1, -1):
        if a.shape[i] != 1 and a.strides[i] != expect:
            return False
        expect *= a.shape[i]
    return True


@njit(**_LANE)
def _one_at(x, b, s, p, u, pmax, dx, ds, dg, flags, ns, npts):
    """One aircraft's arrays (K = 1) from their addresses and the strut and point counts."""
    X, B, S, U, dX, dS = lane_views(x, b, s, u, dx, ds, ns)
    return (X, B, S, f64_view(p, (npts, 3, 1)), U, f64_view(pmax, (6, 1)), dX, dS,
            f64_view(dg, (ix.N_GLOBAL_DIAG, 1)), i64_view(flags, (ns + npts, 1)))


@njit(**_LANE)
def derive_params(B, S, k):
    """The derived parameters of lane ``k`` (``layout.BD_*`` of ``B``, ``layout.SD_*`` of ``S``)
    from its packed ones: reciprocals of constant parameters and the stall blend's e1 e2, so
    that the derivative multiplies where it divided (issue 17)."""
    m = 1.0 / B[ix.B_STALL_BLEND, k]
    B[ix.BD_INV_BLEND, k] = m
    B[ix.BD_E12, k] = math.exp(2.0 * m * B[ix.B_ALPHA_STALL, k])
    B[ix.BD_INV_SIGMA, k] = 1.0 / B[ix.B_FR_SIGMA, k]
    B[ix.BD_INV_RELAX, k] = 1.0 / B[ix.B_FR_RELAX, k]
    B[ix.BD_INV_ENG_TAU, k] = 1.0 / B[ix.B_ENG_TAU, k]
    for i in range(S.shape[0]):
        S[i, ix.SD_INV_M2, k] = 1.0 / S[i, ix.SP_M2, k]
        sx, sy, sz = S[i, ix.SP_DX, k], S[i, ix.SP_DY, k], S[i, ix.SP_DZ, k]
        xsx, xsy, xsz = S[i, ix.SP_XX, k], S[i, ix.SP_XY, k], S[i, ix.SP_XZ, k]
        S[i, ix.SD_YSX, k] = sy * xsz - sz * xsy
        S[i, ix.SD_YSY, k] = sz * xsx - sx * xsz
        S[i, ix.SD_YSZ, k] = sx * xsy - sy * xsx


@njit(cache=True, nogil=True, error_model="numpy")
def extended_params(B, S):
    """One aircraft's packed parameters B (N_BODY_PARAMS,) and S (n_struts, N_STRUT_PARAMS) as
    the kernel's lane 0 with the derived parameters appended: new arrays (N_BODY_EXT, 1) and
    (n_struts, N_STRUT_EXT, 1). The kernel's entry points call this on every call, so a strut
    row changed by a failure is always derived afresh."""
    nb = ix.N_BODY_PARAMS
    nsp = ix.N_STRUT_PARAMS
    ns = S.shape[0]
    Bl = np.empty((ix.N_BODY_EXT, 1))
    for j in range(nb):
        Bl[j, 0] = B[j]
    Sl = np.empty((ns, ix.N_STRUT_EXT, 1))
    for i in range(ns):
        for j in range(nsp):
            Sl[i, j, 0] = S[i, j]
    derive_params(Bl, Sl, 0)
    return Bl, Sl


@njit(**_LANE)
def point_extent(P, pmax, k):
    """``pmax[c, k]`` / ``pmax[3 + c, k]`` = the largest / smallest coordinate c of lane k's
    structure points (0 when it has none)."""
    for c in range(3):
        hi = 0.0
        lo = 0.0
        for j in range(P.shape[0]):
            v = P[j, c, k]
            if j == 0 or v > hi:
                hi = v
            if j == 0 or v < lo:
                lo = v
        pmax[c, k] = hi
        pmax[3 + c, k] = lo


# --- the step's projections ---------------------------------------------------------------------
@njit(**_LANE)
def project_body(X, k):
    """Unit quaternion and actuator ranges after a step."""
    n = math.sqrt(X[ix.Q0, k] ** 2 + X[ix.Q1, k] ** 2 + X[ix.Q2, k] ** 2 + X[ix.Q3, k] ** 2)
    inv_n = 1.0 / n
    X[ix.Q0, k] *= inv_n
    X[ix.Q1, k] *= inv_n
    X[ix.Q2, k] *= inv_n
    X[ix.Q3, k] *= inv_n
    X[ix.ENG, k] = min(1.0, max(0.0, X[ix.ENG, k]))
    X[ix.GEAR, k] = min(1.0, max(0.0, X[ix.GEAR, k]))
    X[ix.FLAP, k] = min(1.0, max(0.0, X[ix.FLAP, k]))


@njit(**_LANE)
def project_strut(X, k, S, i, B, dS):
    """The oleo stops of strut ``i`` (inelastic: velocity into a stop is removed) and the friction
    bristle limit, using the friction limits of the step's first stage ``dS``; after
    ``project_body``."""
    deployed = X[ix.GEAR, k] >= 0.999
    off = ix.N_BODY_STATES + ix.STRUT_STATES * i
    if not (deployed and S[i, ix.SP_ACTIVE, k] > 0.5):
        X[off + ix.S_L, k] = S[i, ix.SP_L0, k]
        X[off + ix.S_LD, k] = 0.0
        return
    if S[i, ix.SP_JAMMED, k] > 0.5:
        l_hi = S[i, ix.SP_LJAM, k]
        l_lo = l_hi
    else:
        l_hi = S[i, ix.SP_L0, k]
        l_lo = S[i, ix.SP_LMIN, k]
    L = X[off + ix.S_L, k]
    if L >= l_hi:
        X[off + ix.S_L, k] = l_hi
        if X[off + ix.S_LD, k] > 0.0:
            X[off + ix.S_LD, k] = 0.0
    if L <= l_lo:
        X[off + ix.S_L, k] = l_lo
        if X[off + ix.S_LD, k] < 0.0:
            X[off + ix.S_LD, k] = 0.0
    mu_x, mu_y = dS[i, ix.D_MU_X, k], dS[i, ix.D_MU_Y, k]
    if mu_y > 0.0:
        # the spring part of the friction within the same limits as the force (gear.py)
        kappa = B[ix.B_FR_KAPPA, k]
        # a bristle well inside both limits (by a margin, BRISTLE_INSIDE, far beyond the rounding
        # of the exact test below) is left as it is: the clamps below would give it back bit for
        # bit, and they cost two divisions and a square root a strut (issue 17, eighteenth round:
        # the struts' projection was 7 % of a batch lane-step). A NaN takes the exact path.
        kzx = kappa * X[off + ix.S_ZX, k]
        kzy = kappa * X[off + ix.S_ZY, k]
        if (abs(kzx) < BRISTLE_INSIDE * mu_x and abs(kzy) < BRISTLE_INSIDE * mu_y
                and fma(kzx, kzx, kzy * kzy) < BRISTLE_INSIDE * (mu_y * mu_y)):
            return
        zx = min(mu_x / kappa, max(-mu_x / kappa, X[off + ix.S_ZX, k]))
        zy = min(mu_y / kappa, max(-mu_y / kappa, X[off + ix.S_ZY, k]))
        mag = kappa * math.sqrt(zx * zx + zy * zy)
        if mag > mu_y:
            zx *= mu_y / mag
            zy *= mu_y / mag
        X[off + ix.S_ZX, k] = zx
        X[off + ix.S_ZY, k] = zy


@njit(**_LANE)
def record_row(rec, a, n, t, X, k, dG, dS, U):
    """Row ``rec[a, n]``: t, the state, the global and the strut diagnostics, the inputs."""
    c = 1
    rec[a, n, 0] = t
    for j in range(X.shape[0]):
        rec[a, n, c] = X[j, k]
        c += 1
    for j in range(dG.shape[0]):
        rec[a, n, c] = dG[j, k]
        c += 1
    for s in range(dS.shape[0]):
        for j in range(dS.shape[1]):
            rec[a, n, c] = dS[s, j, k]
            c += 1
    for j in range(U.shape[0]):
        rec[a, n, c] = U[j, k]
        c += 1


# --- one aircraft ---------------------------------------------------------------------------------
@njit(**_LANE)
def flags_changed(flags, flags_prev, nf):
    """Whether any of the ``nf`` contact flags of lane 0 (``flags[j, 0]``) differs from
    ``flags_prev[j]``: one pass without a branch (it vectorises), so that the step looks for the
    flag that changed only when one did (issue 17: the loop that stops at the first difference
    cost the single aircraft's step about 2 %)."""
    d = 0
    for j in range(nf):
        d |= flags[j, 0] ^ flags_prev[j]
    return d != 0


@njit(**_NORC)
def _run_lane(X, step0, n_steps, dt, B, S, P, U, flags_prev, rec_every, rec, n_rec0, peaks, edge_every,
              edge_x_m, edge_y_m, k1, k2, k3, k4, xt, x_prev, dS, dS_tmp, dG, dG_tmp, flags, flags_tmp, pmax):
    """``run_aircraft``'s loop on lane 0 of arrays with the aircraft last (K = 1)."""
    nx = X.shape[0]
    ns = S.shape[0]
    nf = flags.shape[0]
    # K = 1 as a compile-time constant (cheaper indexing), as in ``eval_lane_at``
    X = reshape_unchecked(X, (nx, 1), (8, 8))
    k1 = reshape_unchecked(k1, (nx, 1), (8, 8))
    k2 = reshape_unchecked(k2, (nx, 1), (8, 8))
    k3 = reshape_unchecked(k3, (nx, 1), (8, 8))
    k4 = reshape_unchecked(k4, (nx, 1), (8, 8))
    xt = reshape_unchecked(xt, (nx, 1), (8, 8))
    x_prev = reshape_unchecked(x_prev, (nx, 1), (8, 8))
    dS = reshape_unchecked(dS, (ns, dS.shape[1], 1), (dS.shape[1] * 8, 8, 8))
    n_rec = n_rec0
    half = 0.5 * dt
    point_extent(P, pmax, 0)
    # the derivative's arrays by address (``eval_lane_at``): each C-contiguous, of the shapes
    # ``_one_at`` rebuilds
    npts = P.shape[0]
    _check_one(X, B, S, P, U, pmax, k1, dS, dG, flags)
    _check_one(xt, B, S, P, U, pmax, k2, dS_tmp, dG_tmp, flags_tmp)
    _check_one(xt, B, S, P, U, pmax, k3, dS_tmp, dG_tmp, flags_tmp)
    _check_one(xt, B, S, P, U, pmax, k4, dS_tmp, dG_tmp, flags_tmp)
    a_x, a_b, a_s, a_p, a_u, a_pmax = (X.ctypes.data, B.ctypes.data, S.ctypes.data, P.ctypes.data,
                                       U.ctypes.data, pmax.ctypes.data)
    a_k1, a_k2, a_k3, a_k4, a_xt = k1.ctypes.data, k2.ctypes.data, k3.ctypes.data, k4.ctypes.data, xt.ctypes.data
    a_ds, a_ds_tmp, a_dg, a_dg_tmp = dS.ctypes.data, dS_tmp.ctypes.data, dG.ctypes.data, dG_tmp.ctypes.data
    a_flags, a_flags_tmp = flags.ctypes.data, flags_tmp.ctypes.data
    to_edge_check = edge_every
    # step % rec_every, kept by counting (-1: no recording): an integer division a step cost
    # (issue 17, fourteenth round: single step x0.984-0.994, batch lane x0.97 at rest without it)
    rec_phase = step0 % rec_every if rec_every > 0 else -1
    for i in range(n_steps):
        step = step0 + i
        t = step * dt
        row = rec_phase == 0 and n_rec < rec.shape[1]
        if row:   # every diagnostic for the row; else what the step reads (layout.DIAG_STEP)
            threshold = eval_lane_at(a_x, t, a_b, a_s, a_p, a_u, a_pmax, a_k1, a_ds, a_dg, a_flags, ns, npts,
                                     DIAG_ALL)
        else:
            threshold = eval_lane_at(a_x, t, a_b, a_s, a_p, a_u, a_pmax, a_k1, a_ds, a_dg, a_flags, ns, npts,
                                     DIAG_STEP)
        if threshold:
            return i, ix.STOP_THRESHOLD, n_rec
        if flags_changed(flags, flags_prev, nf):
            for j in range(nf):
                if flags[j, 0] != flags_prev[j]:
                    return i, (ix.STOP_WOW if j < ns else ix.STOP_STRUCT), n_rec
        for s in range(ns):
            if dS[s, ix.D_F_OLEO, 0] > peaks[s, 0]:
                peaks[s, 0] = dS[s, ix.D_F_OLEO, 0]
            if dS[s, ix.D_F_TIRE, 0] > peaks[s, 1]:
                peaks[s, 1] = dS[s, ix.D_F_TIRE, 0]
        if row:
            record_row(rec, 0, n_rec, t, X, 0, dG, dS, U)
            n_rec += 1
        if rec_phase >= 0:
            rec_phase = rec_phase + 1 if rec_phase + 1 < rec_every else 0
        for j in range(nx):
            x_prev[j, 0] = X[j, 0]
            xt[j, 0] = fma(half, k1[j, 0], X[j, 0])
        eval_lane_at(a_xt, t + half, a_b, a_s, a_p, a_u, a_pmax, a_k2, a_ds_tmp, a_dg_tmp, a_flags_tmp, ns,
                     npts, DIAG_NONE)
        for j in range(nx):
            xt[j, 0] = fma(half, k2[j, 0], X[j, 0])
        eval_lane_at(a_xt, t + half, a_b, a_s, a_p, a_u, a_pmax, a_k3, a_ds_tmp, a_dg_tmp, a_flags_tmp, ns,
                     npts, DIAG_NONE)
        for j in range(nx):
            xt[j, 0] = fma(dt, k3[j, 0], X[j, 0])
        eval_lane_at(a_xt, t + dt, a_b, a_s, a_p, a_u, a_pmax, a_k4, a_ds_tmp, a_dg_tmp, a_flags_tmp, ns,
                     npts, DIAG_NONE)
        total = 0.0
        for j in range(nx):
            X[j, 0] = rk4_sum(X[j, 0], dt, k1[j, 0], k2[j, 0], k3[j, 0], k4[j, 0])
            total += X[j, 0]
        project_body(X, 0)
        for s in range(ns):
            project_strut(X, 0, S, s, B, dS)
        if not math.isfinite(total):
            for j in range(nx):
                X[j, 0] = x_prev[j, 0]
            return i, ix.STOP_NONFINITE, n_rec
        to_edge_check -= 1
        if to_edge_check == 0:   # an excursion check (edge_every > 0): the centre off the runway
            to_edge_check = edge_every
            xn, ye = X[ix.X_N, 0], X[ix.X_E, 0]
            if (xn > edge_x_m or xn < 0.0 or abs(ye) > edge_y_m) and i + 1 < n_steps:
                return i + 1, ix.STOP_EDGE, n_rec
    return n_steps, ix.STOP_DONE, n_rec


@njit(cache=True, nogil=True, error_model="numpy")
def run_aircraft(x, step0, n_steps, dt, B, S, P, U, flags_prev, rec_every, rec, n_rec0, peaks, edge_every,
                 edge_x_m, edge_y_m):
    """Advance one aircraft by up to ``n_steps`` RK4 steps of ``dt`` from step number ``step0``.

    Before each step the derivative is evaluated at the current state; if a contact flag differs
    from ``flags_prev`` or a threshold is exceeded, the loop stops there (the step not taken) so
    that the caller can handle the event. Rows are recorded into ``rec`` at steps that are
    multiples of ``rec_every`` (0: no recording); ``peaks`` (n_struts x 2) keeps the largest strut
    and tire forces seen at any step. A step that produces a non-finite state is undone and
    reported. Every ``edge_every`` steps (0: never) the loop looks at the centre: off the runway
    (north position above ``edge_x_m`` or below 0, or east position beyond +-``edge_y_m``) it
    stops there (``STOP_EDGE``) for the caller's runway excursion check; the caller had stopped
    the loop at each of those steps before (issue 17: a call per 0.1 s on the ground cost about
    6 % of the single aircraft's speed), and the loop's state does not depend on where a call
    ends. Returns (steps taken, stop reason, rows recorded in total).
    """
    nx = x.shape[0]
    ns = S.shape[0]
    nf = ns + P.shape[0]
    # the aircraft as lane 0 of the kernel's layout: views, x is advanced in place
    X = x.reshape((nx, 1))
    Bl, Sl = extended_params(B, S)   # copies, with the derived parameters
    Pl = np.ascontiguousarray(P).reshape((P.shape[0], P.shape[1], 1))
    Ul = np.ascontiguousarray(U).reshape((U.shape[0], 1))
    rec3 = rec.reshape((1, rec.shape[0], rec.shape[1]))
    return _run_lane(X, step0, n_steps, dt, Bl, Sl, Pl, Ul, flags_prev, rec_every, rec3, n_rec0, peaks,
                     edge_every, edge_x_m, edge_y_m, np.empty((nx, 1)), np.empty((nx, 1)), np.empty((nx, 1)), np.empty((nx, 1)),
                     np.empty((nx, 1)), np.empty((nx, 1)), np.zeros((ns, ix.N_STRUT_DIAG, 1)),
                     np.zeros((ns, ix.N_STRUT_DIAG, 1)), np.zeros((ix.N_GLOBAL_DIAG, 1)),
                     np.zeros((ix.N_GLOBAL_DIAG, 1)), np.zeros((nf, 1), dtype=np.int64),
                     np.zeros((nf, 1), dtype=np.int64), np.zeros((6, 1)))


@njit(cache=True, nogil=True, error_model="numpy")
def diagnostics(x, t, B, S, P, U, dx, dS, dG, flags):
    """The derivative and diagnostics at one state, for callers outside the loop (snapshots,
    initial flags, tests). Returns whether a threshold is exceeded."""
    nx = x.shape[0]
    ns = S.shape[0]
    Pl = np.ascontiguousarray(P).reshape((P.shape[0], P.shape[1], 1))
    pmax = np.zeros((6, 1))
    point_extent(Pl, pmax, 0)
    Bl, Sl = extended_params(B, S)
    return eval_one(np.ascontiguousarray(x).reshape((nx, 1)), t, Bl, Sl, Pl,
                     np.ascontiguousarray(U).reshape((U.shape[0], 1)), pmax, dx.reshape((nx, 1)),
                     dS.reshape((ns, dS.shape[1], 1)), dG.reshape((dG.shape[0], 1)),
                     flags.reshape((flags.shape[0], 1)))


# --- a block of aircraft side by side ---------------------------------------------------------------
# rows of the block's work array W (one value per lane)
W_R = 0                                           # 9: L_EB row by row
W_VEN, W_VEE, W_VED, W_GS, W_UA, W_VA, W_WA, W_H = 9, 10, 11, 12, 13, 14, 15, 16
W_RHO, W_V, W_ALPHA, W_BETA, W_E1, W_E2, W_SA, W_CA = 17, 18, 19, 20, 21, 22, 23, 24
W_F = 25                                          # 6: Fx .. Mz on the airframe
W_G = 31                                          # 6: gear force and moment
W_MASS, W_THRUST, W_PSI, W_CPSI, W_SPSI, W_FIMP, W_NTOUCH, W_WOW, W_SKIP = 37, 38, 39, 40, 41, 42, 43, 44, 45
W_FPN = 46                                        # oleo-pneumatic strut force (gear.oleo_pneumatic)
W_FOLD = 47                                       # a retracted wheel's fold (gear.fold_cos)
W_SB, W_XE = 48, 49                               # the inputs of asin (beta) and exp (e1)
W_PLAIN = 50                                      # 1: the strut's turn needs no call (gear.turn_is_plain)
W_CALL = 51                                       # 1: the lane's angles need angles_finish's calls
N_W = 52


@njit(**_NORC)
def eval_block(X_, T_, toff, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_, thr_, W_, m):
    """``eval_lane_at`` for the first ``m`` lanes of a block (arrays of ``BATCH_BLOCK`` lanes; ``m``
    at most that, best a multiple of the vector width) at times ``T + toff``, part by part: one
    loop over the lanes per part (the arithmetic ones vectorise), intermediate values in ``W``;
    the same operations in the same order per lane. ``thr[k]``: 1 if a threshold is
    exceeded."""
    _eval_block(X_, T_, toff, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_, thr_, W_, m, DIAG_ALL)


@njit(**_NORC)
def eval_block_step(X_, T_, toff, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_, thr_, W_, m):
    """``eval_block`` with only what the step reads (``DIAG_STEP``, as ``eval_one_step``: a first
    stage at which no lane records a row): the same ``dX``, flags and thresholds."""
    _eval_block(X_, T_, toff, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_, thr_, W_, m, DIAG_STEP)


@njit(**_NORC)
def eval_block_stage(X_, T_, toff, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_, thr_, W_, m):
    """``eval_block`` without the diagnostics (RK4's stages 2-4, as ``eval_one_stage``): the same
    ``dX``; the flags, thresholds and diagnostics are not filled (``dS``'s weight on wheels
    is)."""
    _eval_block(X_, T_, toff, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_, thr_, W_, m, DIAG_NONE)


@njit(**_LANE)
def _eval_block(X_, T_, toff, B_, S_, P_, U_, pmax_, dX_, dS_, dG_, flags_, thr_, W_, m, diag):
    """The body of ``eval_block`` (``diag``: a constant, as in ``eval_lane_at``)."""
    # the same arrays with the lane count as a compile-time constant (see BATCH_BLOCK)
    X = reshape_unchecked(X_, (X_.shape[0], _BLK), (_BLK * 8, 8))
    B = reshape_unchecked(B_, (B_.shape[0], _BLK), (_BLK * 8, 8))
    S = reshape_unchecked(S_, (S_.shape[0], S_.shape[1], _BLK), (S_.shape[1] * _BLK * 8, _BLK * 8, 8))
    P = reshape_unchecked(P_, (P_.shape[0], 3, _BLK), (3 * _BLK * 8, _BLK * 8, 8))
    U = reshape_unchecked(U_, (U_.shape[0], _BLK), (_BLK * 8, 8))
    pmax = reshape_unchecked(pmax_, (6, _BLK), (_BLK * 8, 8))
    dX = reshape_unchecked(dX_, (dX_.shape[0], _BLK), (_BLK * 8, 8))
    dS = reshape_unchecked(dS_, (dS_.shape[0], dS_.shape[1], _BLK), (dS_.shape[1] * _BLK * 8, _BLK * 8, 8))
    dG = reshape_unchecked(dG_, (dG_.shape[0], _BLK), (_BLK * 8, 8))
    flags = reshape_unchecked(flags_, (flags_.shape[0], _BLK), (_BLK * 8, 8))
    thr = reshape_unchecked(thr_, (_BLK,), (8,))
    T = reshape_unchecked(T_, (_BLK,), (8,))
    W = reshape_unchecked(W_, (N_W, _BLK), (_BLK * 8, 8))
    ns = S.shape[0]
    npts = P.shape[0]
    for k in range(m):
        (W[0, k], W[1, k], W[2, k], W[3, k], W[4, k], W[5, k], W[6, k], W[7, k], W[8, k], W[W_VEN, k],
         W[W_VEE, k], W[W_VED, k], W[W_GS, k], W[W_UA, k], W[W_VA, k], W[W_WA, k],
         W[W_H, k]) = body_kinematics(X, B, k)
    block_angles(W, B, m)
    for k in range(m):
        (W[W_F, k], W[W_F + 1, k], W[W_F + 2, k], W[W_F + 3, k], W[W_F + 4, k], W[W_F + 5, k],
         W[W_THRUST, k]) = airframe_forces(
            X, B, U, k, W[6, k], W[7, k], W[8, k], W[W_UA, k], W[W_VA, k], W[W_WA, k], W[W_RHO, k],
            W[W_V, k], W[W_ALPHA, k], W[W_BETA, k], W[W_E1, k], W[W_E2, k], W[W_SA, k], W[W_CA, k])
        W[W_MASS, k] = B[ix.B_MASS_BODY, k]
        for c in range(6):
            W[W_G + c, k] = 0.0
        W[W_WOW, k] = 0.0
        thr[k] = 0
    for i in range(ns):
        off = ix.N_BODY_STATES + ix.STRUT_STATES * i
        block_strut_inputs(X, B, S, U, W, T, toff, i, off, m, diag)
        block_strut_forces(X, B, S, U, W, dX, dS, i, off, m, diag)
        if diag >= DIAG_STEP:   # a loop of its own: the one above writes to no more arrays than it must
            for k in range(m):
                flags[i, k] = 1 if dS[i, ix.D_WOW, k] > 0.5 else 0
                if over_threshold(S, i, k, dS):
                    thr[k] = 1
    n_skip = 0
    for k in range(m):
        for c in range(6):
            W[W_F + c, k] += W[W_G + c, k]
        W[W_NTOUCH, k] = 0.0
        skip = struct_bound(X, k, pmax, W[6, k], W[7, k], W[8, k]) < STRUCT_SKIP_M
        W[W_SKIP, k] = 1.0 if skip else 0.0
        n_skip += 1 if skip else 0
    if n_skip == m:
        if diag >= DIAG_STEP:
            for j in range(npts):
                for k in range(m):
                    flags[ns + j, k] = 0
    else:
        for j in range(npts):
            for k in range(m):
                cfx, cfy, cfz, cmx, cmy, cmz, touching = structure_point(
                    B, k, P[j, 0, k], P[j, 1, k], P[j, 2, k], W[0, k], W[1, k], W[2, k], W[3, k], W[4, k],
                    W[5, k], W[6, k], W[7, k], W[8, k], X[ix.X_D, k], X[ix.U, k], X[ix.V, k], X[ix.W, k],
                    X[ix.P, k], X[ix.Q, k], X[ix.R, k])
                if W[W_SKIP, k] > 0.5:
                    if diag >= DIAG_STEP:
                        flags[ns + j, k] = 0
                else:
                    add_wrench(W, W_F, k, cfx, cfy, cfz, cmx, cmy, cmz)
                    if diag >= DIAG_STEP:
                        flags[ns + j, k] = 1 if touching else 0
                        if touching:
                            W[W_NTOUCH, k] += 1.0
    for k in range(m):
        rigid_body(X, B, U, k, dX, W[W_F, k], W[W_F + 1, k], W[W_F + 2, k], W[W_F + 3, k],
                   W[W_F + 4, k], W[W_F + 5, k], W[W_MASS, k], W[W_VEN, k], W[W_VEE, k], W[W_VED, k],
                   W[W_WOW, k] > 0.5)
        if diag == DIAG_ALL:
            global_diagnostics(dX, dG, k, W[W_G, k], W[W_G + 1, k], W[W_G + 2, k], W[W_G + 3, k],
                               W[W_G + 4, k], W[W_G + 5, k], W[W_NTOUCH, k], W[W_THRUST, k],
                               W[W_ALPHA, k], W[W_BETA, k], W[W_V, k], W[W_RHO, k])


@njit(**_LANE)
def add_wrench(W, r, k, fx, fy, fz, mx, my, mz):
    """Add a force and moment to the six work rows ``W[r:r+6, k]`` of lane ``k``."""
    W[r, k] += fx
    W[r + 1, k] += fy
    W[r + 2, k] += fz
    W[r + 3, k] += mx
    W[r + 4, k] += my
    W[r + 5, k] += mz


@njit(**_LANE)
def block_strut_inputs(X, B, S, U, W, T, toff, i, off, m, diag):
    """What ``strut_core`` of strut ``i`` takes besides the state, for the first ``m`` lanes of a
    block, into the work rows ``W_PSI`` .. ``W_FPN`` (and ``W_FOLD`` if ``diag`` is ``DIAG_ALL``): the turning angle
    and the oleo force, first where they need no transcendental function (``gear.turn_is_plain``:
    no steering angle, shimmy or blowout, a linear oleo), in a loop that vectorises, then with
    ``strut_turn`` and ``oleo_pneumatic`` for the other lanes; on a runway other than dry, the
    friction in effect (``strut_runway``). The values are those of the single aircraft's
    ``gear._contact_of``."""
    for k in range(m):   # the turning angle and oleo force where they need no call (vectorises)
        psi_s = steering_psi(S, i, k, U[ix.IN_STEERING, k], W[W_GS, k])
        W[W_PSI, k] = psi_s
        W[W_CPSI, k] = 1.0
        W[W_SPSI, k] = 0.0
        W[W_FIMP, k] = 0.0
        W[W_FPN, k] = 0.0
        W[W_PLAIN, k] = 1.0 if turn_is_plain(S, i, k, T[k] + toff, psi_s) else 0.0
    for k in range(m):   # the transcendental functions, for the lanes that need them
        if W[W_PLAIN, k] < 0.5:
            W[W_PSI, k], W[W_CPSI, k], W[W_SPSI, k], W[W_FIMP, k] = strut_turn(
                S, i, k, U[ix.IN_STEERING, k], W[W_GS, k], T[k] + toff)
            W[W_FPN, k] = oleo_pneumatic(S, i, k, X[off + ix.S_L, k], X[off + ix.S_LD, k])
        if diag == DIAG_ALL:
            W[W_FOLD, k] = fold_cos(S, i, k, X, X[ix.GEAR, k] >= 0.999)
        if B[ix.B_RWY_ON, k] > 0.5:   # a runway condition other than dry (docs/runway.md)
            strut_runway(X, B, S, i, k, W[0, k], W[1, k], W[2, k], W[3, k], W[4, k], W[5, k])


@njit(**_LANE)
def block_strut_forces(X, B, S, U, W, dX, dS, i, off, m, diag):
    """``strut_core`` of strut ``i`` for the first ``m`` lanes of a block (one loop over the lanes,
    which vectorises: ``diag`` a constant), from ``block_strut_inputs``' work rows: its forces
    added to the gear's sums ``W_G``, its derivatives into ``dX``, its diagnostics into ``dS``; an
    attached wheel's mass added to ``W_MASS``, weight on wheels to ``W_WOW``."""
    for k in range(m):
        sfx, sfy, sfz, smx, smy, smz = strut_core(
            S, i, k, X, off, W[0, k], W[1, k], W[2, k], W[3, k], W[4, k], W[5, k], W[6, k], W[7, k],
            W[8, k], B, U, X[ix.GEAR, k] >= 0.999, W[W_PSI, k], W[W_CPSI, k], W[W_SPSI, k],
            W[W_FIMP, k], W[W_FPN, k], W[W_FOLD, k] if diag == DIAG_ALL else 1.0, dX, dS, diag)
        add_wrench(W, W_G, k, sfx, sfy, sfz, smx, smy, smz)
        if S[i, ix.SP_ATTACHED, k] > 0.5:
            W[W_MASS, k] += S[i, ix.SP_M2, k]
        if dS[i, ix.D_WOW, k] > 0.5:
            W[W_WOW, k] = 1.0


@njit(**_LANE)
def block_angles(W, B, m):
    """The density and ``aero_angles`` for the first ``m`` lanes of a block, from the work rows
    ``W_H``, ``W_UA``, ``W_VA``, ``W_WA`` into ``W_RHO``, ``W_V`` .. ``W_CA``: aero_angles' parts
    in its order, each a loop over the lanes, the transcendental functions four lanes per call of
    glibc's vector maths (``mvec``: a lane's result does not depend on the others', so each lane
    gets the single aircraft's bits). A lane whose V is below 1e-9 or that has no aerodynamics
    gets the angles and exponentials computed anyway; the last two loops then choose its values
    as ``angles_finish`` (and so ``aero_angles``) does."""
    # the density: where every lane's altitude lies in the table interval of the first lane's
    # (a sweep's or a study's aircraft on one runway nearly always do: the intervals are 25 m
    # wide; a lane in another one sends the block down the other path), that interval's polynomial
    # in one loop over the lanes, which vectorises (issue 17, twenty-first round: the table's
    # loads lane by lane kept the loop scalar, some 4 % of a stage); else isa_density lane by
    # lane. The same operations on each lane as isa_density, so the same bits.
    x0 = isa_position(isa_clamp(W[W_H, 0]))
    n_out = m
    j0 = 0
    if x0 >= 0.0:   # (not NaN)
        j0 = min(ISA_LAST, int(x0))
        lo = float(j0)
        n_out = 0
        for k in range(m):   # int(x) == j0 exactly where j0 <= x < j0 + 1 (x >= 0; NaN is out)
            x = isa_position(isa_clamp(W[W_H, k]))
            n_out += 0 if (x >= lo) & (x < lo + 1.0) else 1
    if n_out == 0:
        for k in range(m):
            W[W_RHO, k] = isa_polynomial(j0, isa_clamp(W[W_H, k]))
    else:
        for k in range(m):
            W[W_RHO, k] = isa_density(W[W_H, k])
    for k in range(m):
        W[W_V, k], W[W_SB, k] = angle_inputs(W[W_UA, k], W[W_VA, k], W[W_WA, k])
    m4 = m - m % 4
    for k in range(0, m4, 4):
        atan2_4(W, W_ALPHA, W_WA, W_UA, k)
        asin_4(W, W_BETA, W_SB, k)
    for k in range(m4, m):
        W[W_ALPHA, k] = atan2_1(W[W_WA, k], W[W_UA, k])
        W[W_BETA, k] = asin_1(W[W_SB, k])
    for k in range(m):
        W[W_XE, k] = blend_input(B, k, W[W_ALPHA, k])
    for k in range(0, m4, 4):
        exp_4(W, W_E1, W_XE, k)
    for k in range(m4, m):
        W[W_E1, k] = exp_1(W[W_XE, k])
    # angles_finish in two loops (issue 17, twenty-first round: its branches and calls kept the
    # loop scalar, some 4 % of a stage): its usual path on every lane, without a branch (it
    # vectorises), the other lanes' values chosen as it chooses them; then angles_finish itself
    # for the lanes that need a call (e1 or exp(2 m a0) near the ends of their range, or
    # alpha = atan2(+-0, +-0)), from the angles left unchanged for them. The same operations on
    # each lane, so the same bits.
    for k in range(m):
        V, alpha, beta, e1 = W[W_V, k], W[W_ALPHA, k], W[W_BETA, k], W[W_E1, k]
        ua, wa = W[W_UA, k], W[W_WA, k]
        e12 = B[ix.BD_E12, k]
        e2 = e12 / e1
        hxz = math.sqrt(ua * ua + wa * wa)
        inv = 1.0 / hxz
        sa = wa * inv
        ca = ua * inv
        still = V < 1e-9
        plain = B[ix.B_HAS_AERO, k] < 0.5
        usual = (e1 > 1e-250) & (e1 < 1e250) & (e12 < 1e250) & (hxz > 0.0)
        W[W_CALL, k] = 0.0 if still | plain | usual else 1.0
        keep = not (still | plain)
        W[W_V, k] = 0.0 if still else V
        W[W_ALPHA, k] = 0.0 if still else alpha
        W[W_BETA, k] = 0.0 if still else beta
        W[W_E1, k] = e1 if keep else 0.0
        W[W_E2, k] = e2 if keep else 0.0
        W[W_SA, k] = sa if keep else 0.0
        W[W_CA, k] = ca if keep else 0.0
    for k in range(m):
        if W[W_CALL, k] > 0.5:
            (W[W_V, k], W[W_ALPHA, k], W[W_BETA, k], W[W_E1, k], W[W_E2, k], W[W_SA, k],
             W[W_CA, k]) = angles_finish(B, k, W[W_UA, k], W[W_WA, k], W[W_V, k], W[W_ALPHA, k], W[W_BETA, k],
                                         W[W_E1, k])


@njit(**_NORC)
def _run_block(X_, step0, n_steps, dt, B, S, P, U, flags_prev, rec_every, rec, which, n_rec, peaks, done,
               reason, k1_, k2_, k3_, k4_, xt_, x_prev_, dS, dS_tmp, dG, dG_tmp, flags, flags_tmp, thr,
               thr_tmp, W, T, act_, total_, chg_, ph_, pmax, min_active, ev_step, ev_flags, ev_x, n_ev, m):
    """``run_aircraft``'s loop for the block's lanes, all advancing together: lane k is aircraft
    ``which[k]`` of ``rec`` and ``peaks``; a lane that stops (its steps done, an event, a
    non-finite state) keeps its state and the others go on. Fills ``done``, ``reason`` and
    ``n_rec`` per lane. Every array has ``BATCH_BLOCK`` lanes, of which the first ``m`` (a
    multiple of 4, the vector width of AVX2, at most ``BATCH_BLOCK``) are the block's: the loops
    over lanes run over those only, so a narrow block costs in proportion to its width (issue
    17: 100 variants on two cores as four blocks of 24-28 lanes, not three full blocks and one of
    4 lanes that costs as much). Once fewer than ``min_active`` lanes are still going, the block
    stops: those lanes get ``reason`` -1 ("paused", after
    ``done`` steps) and the caller finishes them one by one.

    Contact events (a weight-on-wheels or structure-contact flag change) are kept in the
    event buffers of aircraft ``a = which[k]`` while there is room (``n_ev[a] <
    ev_step.shape[1]``): the step, the new flags and the state before the step, and the lane's
    ``flags_prev`` takes the new flags and goes on, as it would after the caller handled the stop
    and relaunched it (the same operations on the same state, so the same bytes). With no room,
    the lane stops there as ``run_aircraft`` does."""
    nx = X_.shape[0]
    X = reshape_unchecked(X_, (nx, _BLK), (_BLK * 8, 8))
    k1 = reshape_unchecked(k1_, (nx, _BLK), (_BLK * 8, 8))
    k2 = reshape_unchecked(k2_, (nx, _BLK), (_BLK * 8, 8))
    k3 = reshape_unchecked(k3_, (nx, _BLK), (_BLK * 8, 8))
    k4 = reshape_unchecked(k4_, (nx, _BLK), (_BLK * 8, 8))
    xt = reshape_unchecked(xt_, (nx, _BLK), (_BLK * 8, 8))
    x_prev = reshape_unchecked(x_prev_, (nx, _BLK), (_BLK * 8, 8))
    act = reshape_unchecked(act_, (_BLK,), (8,))
    total = reshape_unchecked(total_, (_BLK,), (8,))
    chg = reshape_unchecked(chg_, (_BLK,), (8,))
    ph = reshape_unchecked(ph_, (_BLK,), (8,))
    ns = S.shape[0]
    nf = flags.shape[0]
    half = 0.5 * dt
    longest = 0
    for k in range(m):
        point_extent(P, pmax, k)
        # (step0 + i) % rec_every, kept by counting (-1: no recording; see _run_lane)
        ph[k] = step0[k] % rec_every if rec_every > 0 else -1
        act[k] = 1 if n_steps[k] > 0 else 0
        done[k] = 0
        reason[k] = ix.STOP_DONE
        longest = max(longest, n_steps[k])
    n_rows = rec.shape[1]
    for i in range(longest):
        n_act = 0
        rows = 0   # lanes that record a row at this step
        for k in range(m):
            if act[k] == 1 and i >= n_steps[k]:
                act[k] = 0
                done[k] = n_steps[k]
            n_act += act[k]
            T[k] = (step0[k] + i) * dt
            if act[k] == 1 and ph[k] == 0 and n_rec[k] < n_rows:
                rows += 1
        if n_act == 0:
            break
        if n_act < min_active:
            for k in range(m):
                if act[k] == 1:
                    act[k] = 0
                    done[k] = i
                    reason[k] = -1
            break
        if rows > 0:   # every diagnostic, for the rows; else what the step reads (layout.DIAG_STEP)
            eval_block(X_, T, 0.0, B, S, P, U, pmax, k1_, dS, dG, flags, thr, W, m)
        else:
            eval_block_step(X_, T, 0.0, B, S, P, U, pmax, k1_, dS, dG, flags, thr, W, m)
        # which lanes' contact flags changed, for all lanes at once (branch-free: it vectorises;
        # issue 17: the lane-by-lane search below, run on every lane, cost the step about 2 %)
        for k in range(m):
            chg[k] = 0
        for j in range(nf):
            for k in range(m):
                chg[k] |= flags[j, k] ^ flags_prev[j, k]
        n_act = 0
        for k in range(m):   # events, peaks and recording, lane by lane
            if act[k] == 0:
                continue
            if thr[k] == 1:
                act[k] = 0
                done[k] = i
                reason[k] = ix.STOP_THRESHOLD
                continue
            a = which[k]
            if chg[k] != 0:
                for j in range(nf):
                    if flags[j, k] != flags_prev[j, k]:
                        e = n_ev[a]
                        if e < ev_step.shape[1]:   # keep the event and go on (docstring)
                            ev_step[a, e] = step0[k] + i
                            for jj in range(nf):
                                ev_flags[a, e, jj] = flags[jj, k]
                                flags_prev[jj, k] = flags[jj, k]
                            for jj in range(nx):
                                ev_x[a, e, jj] = X[jj, k]
                            n_ev[a] = e + 1
                        else:
                            act[k] = 0
                            done[k] = i
                            reason[k] = ix.STOP_WOW if j < ns else ix.STOP_STRUCT
                        break
            if act[k] == 0:
                continue
            n_act += 1
            for s in range(ns):
                if dS[s, ix.D_F_OLEO, k] > peaks[a, s, 0]:
                    peaks[a, s, 0] = dS[s, ix.D_F_OLEO, k]
                if dS[s, ix.D_F_TIRE, k] > peaks[a, s, 1]:
                    peaks[a, s, 1] = dS[s, ix.D_F_TIRE, k]
            if ph[k] == 0 and n_rec[k] < n_rows:
                record_row(rec, a, n_rec[k], T[k], X, k, dG, dS, U)
                n_rec[k] += 1
            if ph[k] >= 0:
                ph[k] = ph[k] + 1 if ph[k] + 1 < rec_every else 0
        if n_act == 0:
            break
        for j in range(nx):
            for k in range(m):
                x_prev[j, k] = X[j, k]
                xt[j, k] = fma(half, k1[j, k], X[j, k])
        eval_block_stage(xt_, T, half, B, S, P, U, pmax, k2_, dS_tmp, dG_tmp, flags_tmp, thr_tmp, W, m)
        for j in range(nx):
            for k in range(m):
                xt[j, k] = fma(half, k2[j, k], X[j, k])
        eval_block_stage(xt_, T, half, B, S, P, U, pmax, k3_, dS_tmp, dG_tmp, flags_tmp, thr_tmp, W, m)
        for j in range(nx):
            for k in range(m):
                xt[j, k] = fma(dt, k3[j, k], X[j, k])
        eval_block_stage(xt_, T, dt, B, S, P, U, pmax, k4_, dS_tmp, dG_tmp, flags_tmp, thr_tmp, W, m)
        # the step and its projections on every lane, stopped ones too, whose states are then
        # put back from x_prev (issue 17: without a branch per lane the loops vectorise with no
        # masked loads and stores, which are slow on AMD's processors; a stopped lane's
        # derivatives may be anything, and error_model="numpy" raises nothing on them)
        for k in range(m):
            total[k] = 0.0
        for j in range(nx):
            for k in range(m):
                X[j, k] = rk4_sum(X[j, k], dt, k1[j, k], k2[j, k], k3[j, k], k4[j, k])
                total[k] += X[j, k]
        for k in range(m):
            project_body(X, k)
        for s in range(ns):
            for k in range(m):
                project_strut(X, k, S, s, B, dS)
        for k in range(m):
            if act[k] == 0 or not math.isfinite(total[k]):
                for j in range(nx):
                    X[j, k] = x_prev[j, k]
                if act[k] == 1:
                    act[k] = 0
                    done[k] = i
                    reason[k] = ix.STOP_NONFINITE
    for k in range(m):
        if act[k] == 1:
            done[k] = n_steps[k]


# The batch planner's weight of one lane of a block against one aircraft run alone, per step:
# measured 0.43 in one thread and 0.39 with both cores busy, in a 100-variant drop-test sweep
# (docs/speed.md). It only decides how the aircraft are split into blocks and single aircraft
# and these among the cores; the results do not depend on it.
BLOCK_LANE_COST = 0.4


@njit(cache=True, nogil=True, error_model="numpy")
def split_blocks(n_in, nb, packed):
    """Block boundaries for the first ``n_in`` aircraft in ``nb`` blocks (``nb`` + 1 values,
    from 0 to ``n_in``): ``packed``, full blocks of ``BATCH_BLOCK`` and the rest in the last;
    else in groups of ``LANE_GROUP`` shared as evenly as the blocks allow (the first ones one
    group more), the last block taking what is left."""
    first = np.zeros(nb + 1, dtype=np.int64)
    units = -(-n_in // LANE_GROUP)
    for b in range(nb):
        if packed:
            size = _BLK
        else:
            size = LANE_GROUP * (units // nb + (1 if b < units % nb else 0))
        first[b + 1] = min(n_in, first[b] + size)
    first[nb] = n_in
    return first


@njit(cache=True, nogil=True, error_model="numpy")
def plan_batch(steps, n_threads, lane_cost):
    """How ``run_batch`` shares out aircraft whose steps to take are ``steps`` (in order, all
    > 0) among ``n_threads`` cores: the first of them run in ``n_blocks`` blocks (block b the
    aircraft ``first[b]:first[b + 1]``, at most ``BATCH_BLOCK``), the rest, from
    ``first[n_blocks]`` on, one by one. The items (blocks 0 .. n_blocks - 1, then the single
    aircraft) are dealt largest first to the least loaded core (a block of m aircraft costs
    ``block_width(m)`` x ``lane_cost`` lane-steps of its longest lane; an aircraft alone its
    steps; of equally loaded cores, the one with fewer items). The candidates: for each number
    of blocks from all of them down to a few blocks' worth of single aircraft per core, the
    aircraft they can hold, in full blocks (the last one partial) or shared evenly among them;
    and every aircraft shared evenly among up to ``n_threads`` - 1 more blocks (so that each
    core can have as many). The split with the least loaded busiest core wins (of equal ones the
    first, in that order). Returns (n_blocks, first, items core by core: core c's in
    ``order[start[c]:start[c + 1]]``)."""
    n = steps.shape[0]
    full = n // _BLK
    top = (n + _BLK - 1) // _BLK
    low = max(0, full - 4 * n_threads)
    n_fewer = 2 * (top - low + 1)
    n_more = n_threads - 1 if n >= LANE_GROUP * (top + n_threads - 1) else 0
    best = np.inf
    n_blocks = 0
    best_first = np.zeros(1, dtype=np.int64)
    order = np.empty(0, dtype=np.int64)
    start = np.zeros(n_threads + 1, dtype=np.int64)
    for cand in range(n_fewer + n_more):
        if cand < n_fewer:
            nb = top - cand // 2
            packed = cand % 2 == 0
            in_blocks = min(n, nb * _BLK)
            if not packed and in_blocks == nb * _BLK:
                continue   # the same blocks as packed
        else:
            nb = top + 1 + cand - n_fewer
            packed = False
            in_blocks = n
        first = split_blocks(in_blocks, nb, packed)
        n_items = nb + n - in_blocks
        cost = np.empty(n_items)
        for b in range(nb):
            longest = 0
            for q in range(first[b], first[b + 1]):
                longest = max(longest, steps[q])
            cost[b] = lane_cost * block_width(first[b + 1] - first[b]) * longest
        for q in range(in_blocks, n):
            cost[nb + q - in_blocks] = steps[q]
        by_cost = np.argsort(-cost)
        load = np.zeros(n_threads)
        counts = np.zeros(n_threads, dtype=np.int64)
        core = np.empty(n_items, dtype=np.int64)
        for q in range(n_items):
            c = 0   # the least loaded core; of equal ones, the one with the fewest items
            for c2 in range(1, n_threads):
                if load[c2] < load[c] or (load[c2] == load[c] and counts[c2] < counts[c]):
                    c = c2
            load[c] += cost[by_cost[q]]
            counts[c] += 1
            core[by_cost[q]] = c
        span = load.max()
        if span < best * (1.0 - 1e-9):
            best = span
            n_blocks = nb
            best_first = first
            start = np.zeros(n_threads + 1, dtype=np.int64)
            for c in range(n_threads):
                start[c + 1] = start[c] + counts[c]
            fill = start[:n_threads].copy()
            order = np.empty(n_items, dtype=np.int64)
            for q in range(n_items):   # largest first within a core
                item = by_cost[q]
                order[fill[core[item]]] = item
                fill[core[item]] += 1
    return n_blocks, best_first, order, start


@njit(cache=True, nogil=True, parallel=True, error_model="numpy")
def run_batch(X, step0, n_steps, dt, B, S, P, U, flags_prev, rec_every, rec, n_rec0, peaks, out, ev_step,
              ev_flags, ev_x, n_ev, lane_cost, n_threads):
    """``run_aircraft`` for a batch: aircraft k uses row k of every array and writes (steps taken,
    stop reason, rows recorded) into ``out[k]``; each aircraft's results are those of
    ``run_aircraft``. Contact events need not stop an aircraft: up to ``ev_step.shape[1]`` of
    them (fewer when ``n_ev[k]`` starts above 0; none with a buffer of width 0) are kept in
    ``ev_step[k, e]`` (the step), ``ev_flags[k, e]`` (the new contact flags) and ``ev_x[k, e]``
    (the state at that step), counted in ``n_ev[k]``, and ``flags_prev[k]`` ends with the flags
    of the last one (``_run_block``, ``_run_single``); the aircraft stops at the next event once
    its buffer is full. The aircraft with steps to take are copied, ``BATCH_BLOCK`` at a time,
    into the kernel's layout (aircraft last) and advanced together (``_run_block``), or run one
    at a time where that balances the cores better (``plan_batch``, with ``lane_cost`` the cost
    of a block's lane against an aircraft alone: ``BLOCK_LANE_COST``; 0 puts every aircraft in
    a block, a huge value none) among ``n_threads`` cores (``numba.get_num_threads()``: read
    from compiled code, it would keep the function out of the cache); each core takes its own
    share of blocks and single aircraft. The results do not depend on the plan."""
    K = X.shape[0]
    todo = np.empty(K, dtype=np.int64)   # aircraft with steps to take; the others are done
    n_todo = 0
    for a in range(K):
        if n_steps[a] > 0:
            todo[n_todo] = a
            n_todo += 1
        else:
            out[a, 0] = 0
            out[a, 1] = ix.STOP_DONE
            out[a, 2] = n_rec0[a]
    todo = todo[:n_todo]
    if n_todo == 0:
        return
    n_blocks, first, order, start = plan_batch(n_steps[todo], n_threads, lane_cost)
    in_blocks = first[n_blocks]
    for c in prange(n_threads):
        for q in range(start[c], start[c + 1]):
            item = order[q]
            if item < n_blocks:
                _batch_block(X, step0, n_steps, dt, B, S, P, U, flags_prev, rec_every, rec, n_rec0, peaks,
                             out, todo[first[item]:first[item + 1]], ev_step, ev_flags, ev_x, n_ev)
            else:
                a = todo[in_blocks + item - n_blocks]
                done, reason, nrec = _run_single(X[a], step0[a], n_steps[a], dt, B[a], S[a], P[a], U[a],
                                                 flags_prev[a], rec_every, rec[a], n_rec0[a], peaks[a],
                                                 ev_step[a], ev_flags[a], ev_x[a], n_ev, a)
                out[a, 0] = done
                out[a, 1] = reason
                out[a, 2] = nrec


@njit(cache=True, nogil=True, error_model="numpy")
def _run_single(x, step0, n_steps, dt, B, S, P, U, flags_prev, rec_every, rec, n_rec0, peaks, ev_step,
                ev_flags, ev_x, n_ev, a):
    """``run_aircraft`` for aircraft ``a`` of a batch, keeping its contact events in its
    buffer (``ev_step``, ``ev_flags``, ``ev_x``: its rows) while there is room, as a block lane
    does: at an event the loop stops before the step, the event is kept, ``flags_prev`` takes
    the new flags and the loop goes on from that step (the same operations on the same state,
    so the same bytes as a lane that steps past it)."""
    nx = x.shape[0]
    ns = S.shape[0]
    nf = ns + P.shape[0]
    X = x.reshape((nx, 1))
    Bl, Sl = extended_params(B, S)
    Pl = np.ascontiguousarray(P).reshape((P.shape[0], P.shape[1], 1))
    Ul = np.ascontiguousarray(U).reshape((U.shape[0], 1))
    rec3 = rec.reshape((1, rec.shape[0], rec.shape[1]))
    flags = np.zeros((nf, 1), dtype=np.int64)
    scratch = (np.empty((nx, 1)), np.empty((nx, 1)), np.empty((nx, 1)), np.empty((nx, 1)),
               np.empty((nx, 1)), np.empty((nx, 1)), np.zeros((ns, ix.N_STRUT_DIAG, 1)),
               np.zeros((ns, ix.N_STRUT_DIAG, 1)), np.zeros((ix.N_GLOBAL_DIAG, 1)),
               np.zeros((ix.N_GLOBAL_DIAG, 1)))
    flags_tmp = np.zeros((nf, 1), dtype=np.int64)
    pmax = np.zeros((6, 1))
    done = 0
    nrec = n_rec0
    while True:
        d, reason, nrec = _run_lane(X, step0 + done, n_steps - done, dt, Bl, Sl, Pl, Ul, flags_prev, rec_every,
                                    rec3, nrec, peaks, 0, 0.0, 0.0, scratch[0], scratch[1], scratch[2],
                                    scratch[3], scratch[4], scratch[5], scratch[6], scratch[7], scratch[8],
                                    scratch[9], flags, flags_tmp, pmax)
        done += d
        e = n_ev[a]
        if (reason != ix.STOP_WOW and reason != ix.STOP_STRUCT) or e >= ev_step.shape[0]:
            return done, reason, nrec
        ev_step[e] = step0 + done
        for j in range(nf):
            ev_flags[e, j] = flags[j, 0]
            flags_prev[j] = flags[j, 0]
        for j in range(nx):
            ev_x[e, j] = x[j]
        n_ev[a] = e + 1


@njit(cache=True, nogil=True, error_model="numpy")
def _batch_block(X, step0, n_steps, dt, B, S, P, U, flags_prev, rec_every, rec, n_rec0, peaks, out, which,
                 ev_step, ev_flags, ev_x, n_ev):
    """One block of ``run_batch``: the aircraft ``which`` (at most ``BATCH_BLOCK``) copied into
    the kernel's layout, advanced by ``_run_block`` on ``block_width(len(which))`` lanes,
    copied back. Idle lanes pad the block to that width (copies of its first aircraft that
    take no step)."""
    nx = X.shape[1]
    ns = S.shape[1]
    nsp = ix.N_STRUT_PARAMS   # packed; the derived parameters are appended (derive_params)
    npts = P.shape[1]
    nb = ix.N_BODY_PARAMS
    nu = U.shape[1]
    nf = flags_prev.shape[1]
    m = which.shape[0]
    width = block_width(m)
    Xb = np.empty((nx, _BLK))
    Bb = np.empty((ix.N_BODY_EXT, _BLK))
    Sb = np.empty((ns, ix.N_STRUT_EXT, _BLK))
    Pb = np.empty((npts, 3, _BLK))
    Ub = np.empty((nu, _BLK))
    Fb = np.empty((nf, _BLK), dtype=np.int64)
    s0 = np.zeros(_BLK, dtype=np.int64)
    ns_b = np.zeros(_BLK, dtype=np.int64)   # idle lanes (k >= m) take no step
    nr = np.zeros(_BLK, dtype=np.int64)
    lanes = np.empty(_BLK, dtype=np.int64)
    for k in range(width):
        a = which[k] if k < m else which[0]
        lanes[k] = a
        for j in range(nx):
            Xb[j, k] = X[a, j]
        for j in range(nb):
            Bb[j, k] = B[a, j]
        for i in range(ns):
            for j in range(nsp):
                Sb[i, j, k] = S[a, i, j]
        for j in range(npts):
            for c in range(3):
                Pb[j, c, k] = P[a, j, c]
        for j in range(nu):
            Ub[j, k] = U[a, j]
        for j in range(nf):
            Fb[j, k] = flags_prev[a, j]
        derive_params(Bb, Sb, k)
        if k < m:
            s0[k] = step0[a]
            ns_b[k] = n_steps[a]
            nr[k] = n_rec0[a]
    done = np.zeros(_BLK, dtype=np.int64)
    reason = np.zeros(_BLK, dtype=np.int64)
    _run_block(Xb, s0, ns_b, dt, Bb, Sb, Pb, Ub, Fb, rec_every, rec, lanes, nr, peaks, done, reason,
               np.zeros((nx, _BLK)), np.zeros((nx, _BLK)), np.zeros((nx, _BLK)), np.zeros((nx, _BLK)),
               np.zeros((nx, _BLK)), np.zeros((nx, _BLK)), np.zeros((ns, ix.N_STRUT_DIAG, _BLK)),
               np.zeros((ns, ix.N_STRUT_DIAG, _BLK)), np.zeros((ix.N_GLOBAL_DIAG, _BLK)),
               np.zeros((ix.N_GLOBAL_DIAG, _BLK)), np.zeros((nf, _BLK), dtype=np.int64),
               np.zeros((nf, _BLK), dtype=np.int64), np.zeros(_BLK, dtype=np.int64),
               np.zeros(_BLK, dtype=np.int64), np.zeros((N_W, _BLK)), np.zeros(_BLK),
               np.zeros(_BLK, dtype=np.int64), np.zeros(_BLK), np.zeros(_BLK, dtype=np.int64),
               np.zeros(_BLK, dtype=np.int64), np.zeros((6, _BLK)), max(2, width // 4),
               ev_step, ev_flags, ev_x, n_ev, width)
    for k in range(m):
        a = which[k]
        for j in range(nx):
            X[a, j] = Xb[j, k]
        for j in range(nf):   # the flags of the events kept in the buffer
            flags_prev[a, j] = Fb[j, k]
        if reason[k] == -1:   # the block stopped with few lanes going: finish this one alone
            d2, r2, nrec2 = _run_single(X[a], step0[a] + done[k], n_steps[a] - done[k], dt, B[a], S[a],
                                        P[a], U[a], flags_prev[a], rec_every, rec[a], nr[k], peaks[a],
                                        ev_step[a], ev_flags[a], ev_x[a], n_ev, a)
            done[k] += d2
            reason[k] = r2
            nr[k] = nrec2
        out[a, 0] = done[k]
        out[a, 1] = reason[k]
        out[a, 2] = nr[k]
