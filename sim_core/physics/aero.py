"""Aerodynamic forces and moments: a stability-derivative model with flap and gear increments.

Coefficients are per radian (``reference/aircraft-data.md``). Lift and drag follow the linear
model up to the stall and blend smoothly into flat-plate values beyond it (a sigmoid blend, as in
Beard & McLain, "Small Unmanned Aircraft", 4.2), so that any attitude a failure can produce gives
bounded forces. Pitch and lateral coefficients use the angle of attack and sideslip clipped to
twice the stall angle for the same reason. The alpha-dot terms are omitted (they would make the
derivative implicit); ground effect is ignored, as in the thesis [II.A].

Control sign conventions (pilot inputs -1..1): elevator positive = stick aft = nose up; aileron
positive = roll right; rudder positive = right pedal = nose right.
"""
from __future__ import annotations

import math

from numba import njit

from . import layout as ix
from .fused import fma
from .mvec import asin_1, atan2_1, exp_1

# One aircraft ("lane" k) of parameter arrays with the aircraft last, B (N_BODY_PARAMS, K); see
# gear.py. ``aero_angles`` holds the transcendental functions, ``aero_coeffs`` the arithmetic,
# so that the batch kernel's loop over lanes around the latter vectorises.
_LANE = dict(cache=True, nogil=True, error_model="numpy", _nrt=False, inline="always")


@njit(**_LANE)
def aero_angles(B, k, ua, va, wa):
    """Airspeed, angles and the stall blend's exponentials for the air-relative body velocity:
    (V, alpha, beta, e1, e2, sin alpha, cos alpha). V is 0 below 1e-9 m/s (then everything is
    0); without aerodynamics only V, alpha and beta are set. ``B`` carries the derived
    parameters (``layout.BD_*``).

    The transcendental functions come from ``mvec`` (glibc's vector maths, one value at a time
    here); the batch kernel computes the same parts four lanes per call, in the same order with
    the same inputs (``angle_inputs``, then atan2 and asin, ``blend_input``, exp,
    ``angles_finish``), so a lane gives these bits.

    Issue 17: sin and cos of alpha = atan2(wa, ua) are wa / h and ua / h with h = |(ua, wa)|,
    and e2 = exp(m (alpha + a0)) is exp(2 m a0) / e1 (e1 e2 = exp(2 m a0), a parameter): two
    trigonometric calls and one exponential fewer, results within a few ulps (the golden runs
    move by less than 1e-9 of each quantity's scale, tests/test_golden_tolerance.py). Where the
    quotient could lose range (e1 near under- or overflow) e2 is computed directly."""
    V, sb = angle_inputs(ua, va, wa)
    if V < 1e-9:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    alpha = atan2_1(wa, ua)
    beta = asin_1(sb)
    if B[ix.B_HAS_AERO, k] < 0.5:
        return V, alpha, beta, 0.0, 0.0, 0.0, 0.0
    e1 = exp_1(blend_input(B, k, alpha))
    return angles_finish(B, k, ua, wa, V, alpha, beta, e1)


@njit(**_LANE)
def angle_inputs(ua, va, wa):
    """(V, the clamped va / V whose asin is beta). For V below 1e-9 the quotient may be
    anything (NaN at V = 0): the callers set every angle to 0 there."""
    V = math.sqrt(ua * ua + va * va + wa * wa)
    return V, min(1.0, max(-1.0, va / V))


@njit(**_LANE)
def blend_input(B, k, alpha):
    """The stall blend's exponent: e1 = exp(-m (alpha - a0))."""
    return -B[ix.BD_INV_BLEND, k] * (alpha - B[ix.B_ALPHA_STALL, k])


@njit(**_LANE)
def angles_finish(B, k, ua, wa, V, alpha, beta, e1):
    """``aero_angles``' values from V, alpha, beta and e1 (which may be anything where V is
    below 1e-9, or without aerodynamics: those cases are chosen here)."""
    if V < 1e-9:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    if B[ix.B_HAS_AERO, k] < 0.5:
        return V, alpha, beta, 0.0, 0.0, 0.0, 0.0
    e12 = B[ix.BD_E12, k]
    if e1 > 1e-250 and e1 < 1e250 and e12 < 1e250:
        e2 = e12 / e1
    else:
        e2 = exp_1(B[ix.BD_INV_BLEND, k] * (alpha + B[ix.B_ALPHA_STALL, k]))
    hxz = math.sqrt(ua * ua + wa * wa)
    if hxz > 0.0:
        inv = 1.0 / hxz
        sa = wa * inv
        ca = ua * inv
    else:   # alpha is atan2(+-0, +-0): keep its sign conventions
        sa = math.sin(alpha)
        ca = math.cos(alpha)
    return V, alpha, beta, e1, e2, sa, ca


@njit(**_LANE)
def aero_coeffs(B, k, ua, va, wa, p, q, r, elevator, aileron, rudder, flap, gear, rho,
                V, alpha, beta, e1, e2, sa, ca):
    """Aerodynamic force and moment in body axes for the air-relative body velocity (ua, va, wa),
    given ``aero_angles``' values. Returns (Fx, Fy, Fz, Mx, My, Mz) in N, N m."""
    if V < 1e-9 or B[ix.B_HAS_AERO, k] < 0.5:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    qbar = 0.5 * rho * V * V
    S, b, c = B[ix.B_S, k], B[ix.B_SPAN, k], B[ix.B_CHORD, k]
    Vs = max(V, 1.0)  # rate terms: their force vanishes with qbar anyway
    inv2v = 0.5 / Vs
    phat, qhat, rhat = p * b * inv2v, q * c * inv2v, r * b * inv2v
    de = -elevator * B[ix.B_DE_MAX, k]   # positive de = trailing edge down = nose down
    da = aileron * B[ix.B_DA_MAX, k]
    dr = -rudder * B[ix.B_DR_MAX, k]     # positive dr = trailing edge left = nose left

    a0 = B[ix.B_ALPHA_STALL, k]
    sigma = (1.0 + e1 + e2) / ((1.0 + e1) * (1.0 + e2))
    # the sums of products as fused multiply-adds, term after term (``fused``)
    cl_lin = fma(B[ix.B_DCL_FLAP, k], flap, fma(B[ix.B_CLDE, k], de, fma(B[ix.B_CLQ, k], qhat,
                                                                         fma(B[ix.B_CLA, k], alpha, B[ix.B_CL0, k]))))
    sign_a = 1.0 if alpha >= 0.0 else -1.0
    cl_plate = 2.0 * sign_a * sa * sa * ca
    CL = fma(1.0 - sigma, cl_lin, sigma * cl_plate)
    cd_att = fma(B[ix.B_CDK, k] * cl_lin, cl_lin, B[ix.B_CD0, k])
    cd_plate = fma(2.0 * sa, sa, B[ix.B_CD0, k])
    CD = fma(B[ix.B_DCD_GEAR, k], gear, fma(B[ix.B_DCD_FLAP, k], flap, fma(1.0 - sigma, cd_att, sigma * cd_plate)))

    ac = min(2.0 * a0, max(-2.0 * a0, alpha))
    bc = min(2.0 * a0, max(-2.0 * a0, beta))
    Cm = fma(B[ix.B_DCM_FLAP, k], flap, fma(B[ix.B_CMDE, k], de, fma(B[ix.B_CMQ, k], qhat,
                                                                      fma(B[ix.B_CMA, k], ac, B[ix.B_CM0, k]))))
    CY = fma(B[ix.B_CYB, k], bc, B[ix.B_CYDR, k] * dr)
    Cl = fma(B[ix.B_CLDR, k], dr, fma(B[ix.B_CLDA, k], da, fma(B[ix.B_CLR, k], rhat,
                                                               fma(B[ix.B_CLP, k], phat, B[ix.B_CLB, k] * bc))))
    Cn = fma(B[ix.B_CNDR, k], dr, fma(B[ix.B_CNDA, k], da, fma(B[ix.B_CNR, k], rhat,
                                                               fma(B[ix.B_CNP, k], phat, B[ix.B_CNB, k] * bc))))

    qS = qbar * S
    lift, drag = qS * CL, qS * CD
    # drag opposes the air-relative velocity; lift is normal to it in the body x-z plane
    dv = drag / V
    Fx = fma(-dv, ua, lift * sa)
    Fy = fma(-dv, va, qS * CY)
    Fz = fma(-dv, wa, -lift * ca)
    return Fx, Fy, Fz, qS * b * Cl, qS * c * Cm, qS * b * Cn
