"""One landing-gear strut: oleo, wheel mass, tire and rim, stops, friction and steering.

Implements MODEL.md "One strut" (thesis [2.17-2.47]) for one strut row of effective parameters
(failures are already folded into the row by ``sim_core.failures``):

1. Attachment point and strut deflection line (SDL) in earth axes [2.20-2.22].
2. Distance |ZaZg| from the attachment to the ground along the SDL, (0 - z_Za) / SDL_z [2.32];
   no contact is possible when SDL_z is not clearly positive.
3. Tire force k2 (R_tire - (|ZaZg| - |ZaZw|)) while compressed [2.18]; the rim (radius R_rim, a
   much stiffer spring) in parallel once the tire is flattened to the rim, or alone when the tire
   is lost. Both only push.
4. Oleo force, per strut one of two models: ``linear``, F_th + k1 (L0 - L) - c1 dL/dt: the
   breakout threshold acts as a preload at full extension (``reference/aircraft-data.md``), so
   the oleo is rigid at its extension stop until the load exceeds the threshold [2.18]; or
   ``oleo_pneumatic`` (``oleo_pneumatic``): a polytropic gas spring, quadratic orifice damping
   with an optional metering pin and rebound valve, and seal friction (Milwitzky and Cook, NACA
   Report 1154, 1953; Currey 1988).
5. Wheel (mass m2) along the SDL [2.17, 2.19]: m2 L'' = F_oleo + G . SDL + m2 g . SDL, with G the
   ground force on the wheel (normal force plus friction). The acceleration of the attachment
   point along the SDL is neglected, as in the thesis (its effect is of order m2 / m).
6. Stops [II.E, 2.45-2.47]: compression at L_min, extension at L0 (a jammed oleo has both at its
   jam length). A wheel at a stop with velocity and free acceleration into it is held: it does
   not move and the stop carries the force that balances it (the thesis's F_original rule: the
   free acceleration, computed without the stop, decides when the wheel leaves). The kernel's
   projection after each step clamps L and removes velocity into a stop (an inelastic stop: no
   energy is created, nothing chatters).
7. Friction [2.33-2.38] in the wheel's turning frame projected on the runway plane: an elastic
   bristle (deflection z per axis, stiffness kappa N, damping time tau) holds the wheel still up
   to the friction limit, so the aircraft neither creeps nor jitters at rest; the force is
   limited to (mu_rolling + mu_brake, capped at mu_kinetic) N along x_T and mu_kinetic N along
   y_T, and the two together to mu_kinetic N (braking and cornering share the grip), so
   |F| <= mu_kinetic N always. Sideways, a rolling tire relaxes toward a side force proportional
   to its slip angle (cornering stiffness), so a yawing moment turns a rolling aircraft. On a
   runway that is not dry the kinetic coefficients are scaled by the condition of the third the
   wheel is on, with hydroplaning (``strut_runway``, docs/runway.md). The normal force is
   SDL_z F_tire [2.35]; the contact point velocity is v_CG + omega x r_CG->Zg [2.37].
8. Nose-wheel steering faded linearly between two ground speeds [2.38]; shimmy [3.6] and the
   blowout spike [3.4] add to the turning angle.
9. The force on the airframe: the strut's axial force along -SDL plus the components of the
   ground force and of the wheel's weight normal to the SDL (the wheel is carried across the
   strut by the airframe); the ground force acts at the contact point [2.37, 2.39-2.40], taken
   vertically below the hub (see the comment in ``strut``).
"""
from __future__ import annotations

import math

from numba import njit

from . import layout as ix
from .layout import DIAG_ALL, DIAG_STEP
from .fused import dot3, fma
from .views import f64_view, stack_array

# Below this SDL_z (strut pointing more than ~87 deg away from straight down) the strut cannot touch.
MIN_SDL_Z = 0.05

# The functions below work on one aircraft ("lane" k) of arrays with the aircraft last:
# S (n_struts, N_STRUT_PARAMS, K), B (N_BODY_PARAMS, K), X / dX (state, K), dS (n_struts,
# N_STRUT_DIAG, K). One aircraft is K = 1, k = 0; the batch kernel runs lanes side by side so
# that the compiler vectorises the loops over k. They are inlined into their callers, which
# are compiled without reference counting (``_nrt=False``): nothing here allocates. The
# transcendental functions are kept out of ``strut_core`` (``strut_turn``) so that its loop
# over lanes has no calls and vectorises.
_LANE = dict(cache=True, nogil=True, error_model="numpy", _nrt=False, inline="always")
_NORC = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)


@njit(**_LANE)
def steering_angle(S, i, k, steering, gs, t):
    """Turning angle psi_T [rad]: pilot tiller faded with ground speed [2.38], shimmy [3.6] and
    the blowout spike [3.4]."""
    return steering_and_decay(S, i, k, steering, gs, t)[0]


@njit(**_LANE)
def steering_psi(S, i, k, steering, gs):
    """The pilot's part of the turning angle: the tiller faded with ground speed [2.38] (0 for a
    strut without steering)."""
    psi = 0.0
    if S[i, ix.SP_STEER, k] > 0.5:
        v0, v1 = S[i, ix.SP_STEER_V0, k], S[i, ix.SP_STEER_V1, k]
        if gs <= v0:
            fade = 1.0
        elif gs >= v1:
            fade = 0.0
        else:
            fade = 1.0 - (gs - v0) / (v1 - v0)
        psi = steering * S[i, ix.SP_STEER_MAX, k] * fade
    return psi


@njit(**_LANE)
def turn_is_plain(S, i, k, t, psi_steer):
    """Whether ``strut_turn`` and ``oleo_pneumatic`` of strut ``i`` need no transcendental
    function at ``t``: no steering angle, no shimmy or blowout under way, a linear oleo. Their
    values are then (psi_steer, 1, 0, 0) and 0, with no call: the batch kernel computes those for
    every lane in one vectorised loop and calls the two functions only for the other lanes."""
    return (psi_steer == 0.0
            and not (S[i, ix.SP_SHIMMY_AMP, k] > 0.0 and t >= S[i, ix.SP_SHIMMY_T0, k])
            and not ((S[i, ix.SP_SPIKE_AMP, k] != 0.0 or S[i, ix.SP_SIDE_FORCE, k] != 0.0)
                     and t >= S[i, ix.SP_SPIKE_T0, k])
            and S[i, ix.SP_OLEO, k] != ix.OLEO_PNEUMATIC)


@njit(**_LANE)
def steering_and_decay(S, i, k, steering, gs, t):
    """(psi_T, the blowout decay exp(-(t - t0) / tau) or 0 before the blowout): the decay is
    shared by the turning spike and the side-force impulse, so it is computed once."""
    psi = steering_psi(S, i, k, steering, gs)
    if S[i, ix.SP_SHIMMY_AMP, k] > 0.0 and t >= S[i, ix.SP_SHIMMY_T0, k]:
        # a sine from the failure time on, so the wheel angle is continuous at onset
        psi += S[i, ix.SP_SHIMMY_AMP, k] * math.sin(S[i, ix.SP_SHIMMY_OMEGA, k] * (t - S[i, ix.SP_SHIMMY_T0, k]))
    decay = 0.0
    if (S[i, ix.SP_SPIKE_AMP, k] != 0.0 or S[i, ix.SP_SIDE_FORCE, k] != 0.0) and t >= S[i, ix.SP_SPIKE_T0, k]:
        decay = math.exp(-(t - S[i, ix.SP_SPIKE_T0, k]) / S[i, ix.SP_SPIKE_TAU, k])
    if S[i, ix.SP_SPIKE_AMP, k] != 0.0 and t >= S[i, ix.SP_SPIKE_T0, k]:
        psi += S[i, ix.SP_SPIKE_AMP, k] * decay
    return psi, decay


@njit(**_LANE)
def strut_turn(S, i, k, steering, gs, t):
    """The strut's transcendental part: (psi_T, cos psi_T, sin psi_T, the blowout side-force
    impulse along +y_T [3.4 and MODEL.md])."""
    psi, decay = steering_and_decay(S, i, k, steering, gs, t)
    if psi == 0.0:
        cpsi, spsi = 1.0, 0.0
    else:
        cpsi, spsi = math.cos(psi), math.sin(psi)
    f_imp = 0.0
    if S[i, ix.SP_SIDE_FORCE, k] != 0.0 and t >= S[i, ix.SP_SPIKE_T0, k]:
        f_imp = S[i, ix.SP_SIDE_FORCE, k] * decay
    return psi, cpsi, spsi, f_imp


@njit(**_LANE)
def oleo_pneumatic(S, i, k, L, Ld):
    """The oleo-pneumatic strut's axial force [N], positive in compression (pushing the wheel
    out), at hub distance ``L`` and rate ``Ld`` (docs/model.md, "The oleo-pneumatic strut";
    Milwitzky and Cook, NACA Report 1154, 1953; Currey, Aircraft
    Landing Gear Design, 1988). 0.0 for a linear strut (its force
    is computed in ``strut_core``). With the stroke s = L0 - L (within the stops) and its rate
    sdot = -L':

    - gas spring (polytropic): A_a (p0 (V0 / (V0 - A_a s))^n - p_atm);
    - orifice: rho A_h^3 / (2 C_d^2 a^2) sdot |sdot|, with a the net orifice area: the metering
      pin's at s (linear interpolation, constant beyond the ends) or the constant one in
      compression, the rebound valve's in extension when there is one;
    - seal friction: F_s sdot / v_eps, limited to +-F_s (a regularised Coulomb friction).

    The gas force is scaled by the ``oleo_spring`` and the orifice force by the ``oleo_damper``
    failure multipliers. It holds the transcendental calls (``exp``, ``log``), so it is kept out of
    ``strut_core`` like ``strut_turn``."""
    if S[i, ix.SP_OLEO, k] != ix.OLEO_PNEUMATIC:
        return 0.0
    L0 = S[i, ix.SP_L0, k]
    s = L0 - min(L0, max(S[i, ix.SP_LMIN, k], L))
    v0 = S[i, ix.SP_GAS_V0, k]
    # (V0 / V)^n as exp(n log(V0 / V)): equal to pow within a few ulps, and cheaper
    f_gas = S[i, ix.SP_GAS_F0, k] * math.exp(S[i, ix.SP_GAS_N, k] * math.log(v0 / (v0 - S[i, ix.SP_GAS_A, k] * s))) \
        - S[i, ix.SP_GAS_FATM, k]
    sd = -Ld
    # the orifice coefficient rho A_h^3 / (2 C_d^2 a^2), precomputed for constant areas
    if sd < 0.0 and S[i, ix.SP_DAMP_CR, k] > 0.0:
        c_h = S[i, ix.SP_DAMP_CR, k]
    elif S[i, ix.SP_PIN_N, k] > 0.0:
        a = orifice_area_at(S, i, k, s, int(S[i, ix.SP_PIN_N, k]))
        c_h = S[i, ix.SP_DAMP_K, k] / (a * a)
    else:
        c_h = S[i, ix.SP_DAMP_C, k]
    f_damp = c_h * sd * abs(sd)
    f_seal = S[i, ix.SP_SEAL_F, k] * min(1.0, max(-1.0, sd * S[i, ix.SP_SEAL_INV_VEPS, k]))
    return S[i, ix.SP_GAS_MULT, k] * f_gas + S[i, ix.SP_DAMP_MULT, k] * f_damp + f_seal


@njit(**_LANE)
def orifice_area_at(S, i, k, s, n_pin):
    """The metering pin's net orifice area at stroke ``s``: linear between the table's points,
    the end values beyond them."""
    s_tab = ix.SP_PIN_S
    a_tab = ix.SP_PIN_A
    if s <= S[i, s_tab, k]:
        return S[i, a_tab, k]
    last = n_pin - 1
    if s >= S[i, s_tab + last, k]:
        return S[i, a_tab + last, k]
    j = 0
    while j < last - 1 and s > S[i, s_tab + j + 1, k]:
        j += 1
    s0, s1 = S[i, s_tab + j, k], S[i, s_tab + j + 1, k]
    a0, a1 = S[i, a_tab + j, k], S[i, a_tab + j + 1, k]
    return a0 + (a1 - a0) * (s - s0) / (s1 - s0)


@njit(**_LANE)
def friction_limits(S, i, k, rim_share, brake_l, brake_r):
    """Friction limit coefficients (mu_x along x_T, mu_y along y_T) [2.33], blending tire and rim
    values by the rim's share of the contact force. The kinetic coefficients are those in effect
    (``SP_MU_KIN_EFF``: the dry ones, or scaled by the runway condition, braking and cornering
    alike: ``strut_runway``, docs/runway.md)."""
    mu_roll = (1.0 - rim_share) * S[i, ix.SP_MU_ROLL, k] + rim_share * S[i, ix.SP_MU_RIM_ROLL, k]
    mu_kin = (1.0 - rim_share) * S[i, ix.SP_MU_KIN_EFF, k] + rim_share * S[i, ix.SP_MU_RIM_KIN_EFF, k]
    side = S[i, ix.SP_BRAKE, k]
    pedal = brake_l if side == 1.0 else (brake_r if side == 2.0 else 0.0)
    mu_brake = pedal * S[i, ix.SP_MU_BRAKE_MAX, k] * S[i, ix.SP_BRAKE_MULT, k]
    if S[i, ix.SP_BRAKE_JAM, k] >= 0.0 and side != 0.0:
        mu_brake = S[i, ix.SP_BRAKE_JAM, k] * S[i, ix.SP_MU_BRAKE_MAX, k]
    return min(mu_roll + mu_brake, mu_kin), mu_kin


# a retracted strut lies folded this far about its hinge (as station/gear_draw.py draws it)
FOLD_MAX_RAD = 0.5 * math.pi

# 100 knots in m/s: the wet-runway curves of 14 CFR 25.109(c) are cubics in V / 100 kt
KT100_MPS = 100.0 * 1852.0 / 3600.0
WET_X_MAX = 2.0   # the curves are used up to 200 kt and held beyond


@njit(**_LANE)
def strut_runway(X, B, S, i, k, R00, R01, R02, R10, R11, R12):
    """On a runway that is not dry (the caller checks ``B_RWY_ON``): the kinetic friction
    coefficients in effect for strut ``i`` (``SP_MU_KIN_EFF``, ``SP_MU_RIM_KIN_EFF``), its dry
    ones times the friction ratio under its wheel (``runway_ratio``), taken at the hub: along
    the runway at the hub, and the hub's horizontal ground speed (the contact point below it
    moves with it but for the wheel's own stroke rate). Written before each use; on a dry runway
    this is never called and the coefficients in effect are the packed dry ones, so a dry
    runway's derivative does exactly what it did. Returns the ratio."""
    off = ix.N_BODY_STATES + ix.STRUT_STATES * i
    L = X[off + ix.S_L, k]
    hx = S[i, ix.SP_AX, k] + L * S[i, ix.SP_DX, k]
    hy = S[i, ix.SP_AY, k] + L * S[i, ix.SP_DY, k]
    hz = S[i, ix.SP_AZ, k] + L * S[i, ix.SP_DZ, k]
    p, q, r = X[ix.P, k], X[ix.Q, k], X[ix.R, k]
    vbx = X[ix.U, k] + q * hz - r * hy
    vby = X[ix.V, k] + r * hx - p * hz
    vbz = X[ix.W, k] + p * hy - q * hx
    vx = R00 * vbx + R01 * vby + R02 * vbz
    vy = R10 * vbx + R11 * vby + R12 * vbz
    xc = X[ix.X_N, k] + R00 * hx + R01 * hy + R02 * hz
    f = runway_ratio(B, S, i, k, xc, vx, vy)
    S[i, ix.SP_MU_KIN_EFF, k] = f * S[i, ix.SP_MU_KIN, k]
    S[i, ix.SP_MU_RIM_KIN_EFF, k] = f * S[i, ix.SP_MU_RIM_KIN, k]
    return f


@njit(**_LANE)
def runway_ratio(B, S, i, k, xc, vx, vy):
    """The friction ratio of the runway under the tire of strut ``i`` (a fraction of its dry
    mu_kinetic; docs/runway.md): the condition of the third the wheel (``xc`` along the
    runway) is on; on standing water or slush deeper than 3 mm above the tire's hydroplaning
    speed (its ground speed ``vx, vy``) the hydroplaning ratio; on a wet surface the
    14 CFR 25.109(c) curve at that speed."""
    if xc < B[ix.B_RWY_X1, k]:
        j = 0
    elif xc < B[ix.B_RWY_X2, k]:
        j = 1
    else:
        j = 2
    sp = math.sqrt(vx * vx + vy * vy)
    if B[ix.B_RWY_FLOOD + j, k] > 0.5 and sp > S[i, ix.SP_V_HYD, k]:
        return B[ix.B_RWY_HYD_RATIO, k]
    f = B[ix.B_RWY_RATIO + j, k]
    m = B[ix.B_RWY_WET + j, k]
    if m > 0.0:
        x = min(sp / KT100_MPS, WET_X_MAX)
        w = S[i, ix.SP_WET_C0, k] + x * (S[i, ix.SP_WET_C1, k] + x * (S[i, ix.SP_WET_C2, k] + x * S[i, ix.SP_WET_C3, k]))
        f = min(1.0, max(B[ix.B_RWY_HYD_RATIO, k], m * w))
    return f


@njit(**_LANE)
def fold_cos(S, i, k, X, deployed):
    """The cosine of the fold of strut ``i``'s wheel about its hinge, for the hub height of a
    retracted strut's diagnostics (``strut_contact``): an attached wheel is folded up by
    (1 - gear position) x 90 deg about its hinge at the attachment (the scene draws it so,
    station/gear_draw.py), the whole way when the strut failed to deploy; the fold's
    horizontal part is neglected. 1.0 for a deployed strut or a severed one (no fold). Kept
    out of ``strut_contact`` (a call), so that the batch's strut loop vectorises with its
    diagnostics too."""
    if (deployed and S[i, ix.SP_ACTIVE, k] > 0.5) or S[i, ix.SP_ATTACHED, k] <= 0.5:
        return 1.0
    gp = X[ix.GEAR, k] if S[i, ix.SP_ACTIVE, k] > 0.5 else 0.0
    gp = min(1.0, max(0.0, gp))
    return math.cos((1.0 - gp) * FOLD_MAX_RAD)


@njit(**_LANE)
def strut_core(S, i, k, X, off, R00, R01, R02, R10, R11, R12, R20, R21, R22, B, U, deployed, psi, cpsi,
               spsi, f_imp, f_pn, fold_c, dX, dS, diag):
    """Forces of strut ``i`` of lane ``k`` on the airframe and the derivative of its four states.

    The strut's states are ``X[off:off+4, k]``; ``R..`` is L_EB; ``psi, cpsi, spsi, f_imp`` come
    from ``strut_turn``, ``f_pn`` from ``oleo_pneumatic``; ``U`` gives the brake pedals. (At most 30 arguments: beyond that Python
    passes them as a tuple, which numba cannot inline.) Writes d/dt of (L, L', z_x, z_y) into ``dX[off:off+4, k]`` and the
    diagnostics into ``dS[i, :, k]``, as many as ``diag`` asks (``layout.DIAG_NONE``, ``DIAG_STEP`` or
    ``DIAG_ALL``, a constant at every call site; ``diag`` changes no other value).
    ``S`` carries the derived parameters (``layout.SD_*``).
    Returns (Fx, Fy, Fz, Mx, My, Mz) on the airframe [N, N m], body axes, moments about the CG;
    these include the wheel's weight, which the airframe carries (fully while retracted).

    It is ``strut_contact`` (the ground force) followed by ``strut_force`` (the wheel along the
    strut and the force on the airframe): the single-aircraft kernel calls the two parts for all
    struts in turn, so that the struts' long dependent chains overlap (issue 17).
    """
    c = strut_contact(S, i, k, X, off, R00, R01, R02, R10, R11, R12, R20, R21, R22, B, U, deployed, cpsi,
                      spsi, fold_c, dX, dS, diag)
    return strut_force(S, i, k, X, off, R00, R01, R02, R10, R11, R12, R20, R21, R22, c, psi, f_imp, f_pn,
                       dX, dS, diag)


@njit(**_LANE)
def strut_contact(S, i, k, X, off, R00, R01, R02, R10, R11, R12, R20, R21, R22, B, U, deployed, cpsi, spsi,
                  fold_c, dX, dS, diag):
    """The first part of ``strut_core``: the strut's geometry, the tire and rim force, the friction
    (with the derivative of the bristle states ``dX[off+2:off+4, k]``); a retracted or severed
    strut's derivatives and diagnostics. Returns the values ``strut_force`` goes on with."""
    xd = X[ix.X_D, k]
    u, v, w = X[ix.U, k], X[ix.V, k], X[ix.W, k]
    p, q, r = X[ix.P, k], X[ix.Q, k], X[ix.R, k]
    L = X[off + ix.S_L, k]
    Ld = X[off + ix.S_LD, k]
    zx = X[off + ix.S_ZX, k]
    zy = X[off + ix.S_ZY, k]
    g = B[ix.B_G, k]
    ax, ay, az = S[i, ix.SP_AX, k], S[i, ix.SP_AY, k], S[i, ix.SP_AZ, k]
    sx, sy, sz = S[i, ix.SP_DX, k], S[i, ix.SP_DY, k], S[i, ix.SP_DZ, k]
    # SDL and attachment point in earth axes [2.20-2.22] (only the down components are needed)
    se_z = dot3(R20, R21, R22, sx, sy, sz)
    za_z = xd + dot3(R20, R21, R22, ax, ay, az)
    if se_z > MIN_SDL_Z:
        zg = min(-za_z / se_z, ix.D_ZG_MAX)  # |ZaZg| [2.32]
    else:
        zg = ix.D_ZG_MAX
    L0 = S[i, ix.SP_L0, k]
    tire_on = S[i, ix.SP_TIRE, k] > 0.5
    # gravity in body axes and its component along the SDL
    gbx, gby, gbz = R20 * g, R21 * g, R22 * g
    g_s = dot3(gbx, gby, gbz, sx, sy, sz)

    # A retracted, not deployed or severed strut ("not active") gives no ground force, and its
    # wheel rides in its bay. It takes the same path as an active one, its outputs chosen at the
    # end (no early return): so the batch's loop over lanes has no branch of its own for it and
    # vectorises on every AVX2 processor (issue 17: with one, the cost model of processors without
    # AVX-512 kept the loop scalar). The values are those the early return gave.
    active = deployed and S[i, ix.SP_ACTIVE, k] > 0.5

    # stops: a jammed oleo has both stops at its jam length [3.7]
    if S[i, ix.SP_JAMMED, k] > 0.5:
        l_hi = S[i, ix.SP_LJAM, k]
        l_lo = l_hi
    else:
        l_hi = L0
        l_lo = S[i, ix.SP_LMIN, k]
    Lc = min(l_hi, max(l_lo, L))

    # tire and rim along the SDL [2.18]
    d_hub = zg - Lc
    f_tire = 0.0
    f_rim = 0.0
    if se_z > MIN_SDL_Z:
        if tire_on:
            f_tire = S[i, ix.SP_K2, k] * max(0.0, S[i, ix.SP_RT, k] - d_hub)
        f_rim = S[i, ix.SP_KR, k] * max(0.0, S[i, ix.SP_RR, k] - d_hub)
    f_total = f_tire + f_rim
    contact = active and f_total > 0.0
    rim_share = f_rim / f_total if contact and f_rim > 0.0 else 0.0   # (0 / f_total is 0)

    # wheel turning frame projected on the runway plane
    xsx, xsy, xsz = S[i, ix.SP_XX, k], S[i, ix.SP_XY, k], S[i, ix.SP_XZ, k]
    ysx, ysy, ysz = S[i, ix.SD_YSX, k], S[i, ix.SD_YSY, k], S[i, ix.SD_YSZ, k]  # y_S = z_S x x_S
    xtx, xty, xtz = fma(cpsi, xsx, spsi * ysx), fma(cpsi, xsy, spsi * ysy), fma(cpsi, xsz, spsi * ysz)
    xe_x = dot3(R00, R01, R02, xtx, xty, xtz)
    xe_y = dot3(R10, R11, R12, xtx, xty, xtz)
    hn = math.sqrt(fma(xe_x, xe_x, xe_y * xe_y))
    if hn > 1e-6:
        inv_hn = 1.0 / hn
        gx_x, gx_y = xe_x * inv_hn, xe_y * inv_hn
    else:
        gx_x, gx_y = 1.0, 0.0
    gy_x, gy_y = -gx_y, gx_x  # y = z x x with z down

    fx = 0.0
    fy = 0.0
    n_force = 0.0
    mu_x = 0.0
    mu_y = 0.0
    # hub, and the contact point vertically below it (where a round tire touches a flat runway;
    # the thesis's Zg, where the SDL meets the runway, lies (R - delta) sin(tilt) away, 7 mm at
    # rest, and the reference gear set was derived with the contact below the hub)
    # a strut that is not active: where the wheel really is, folded up about its hinge (``fold_cos``)
    hub_h = -(za_z + Lc * se_z) if active else -(za_z + L * se_z * fold_c)
    hx, hy, hz = fma(Lc, sx, ax), fma(Lc, sy, ay), fma(Lc, sz, az)
    hc = max(hub_h, 0.0) if contact else 0.0
    rcx, rcy, rcz = fma(hc, R20, hx), fma(hc, R21, hy), fma(hc, R22, hz)
    if contact:
        # contact point velocity [2.37], including the wheel's own motion along the SDL
        vcx = fma(Ld, sx, fma(-r, rcy, fma(q, rcz, u)))
        vcy = fma(Ld, sy, fma(-p, rcz, fma(r, rcx, v)))
        vcz = fma(Ld, sz, fma(-q, rcx, fma(p, rcy, w)))
        ve_x = dot3(R00, R01, R02, vcx, vcy, vcz)
        ve_y = dot3(R10, R11, R12, vcx, vcy, vcz)
        vx = fma(ve_x, gx_x, ve_y * gx_y)
        vy = fma(ve_x, gy_x, ve_y * gy_y)
        n_force = se_z * f_total  # [2.35]
        mu_x, mu_y = friction_limits(S, i, k, rim_share, U[ix.IN_BRAKE_L, k], U[ix.IN_BRAKE_R, k])
        kb = B[ix.B_FR_KAPPA, k] * n_force
        cb = kb * B[ix.B_FR_TAU, k]
        fx = -fma(kb, zx, cb * vx)
        fy = -fma(kb, zy, cb * vy)
        # each axis to its own limit, then the whole to mu_kinetic N: rolling resistance does not
        # use up the tire's side grip, but braking and cornering share it
        lim_x, lim_y = mu_x * n_force, mu_y * n_force
        fx = min(lim_x, max(-lim_x, fx))
        fy = min(lim_y, max(-lim_y, fy))
        mag = math.sqrt(fma(fx, fx, fy * fy))
        if mag > lim_y:
            fx *= lim_y / mag
            fy *= lim_y / mag
        dX[off + ix.S_ZX, k] = vx
        # a rolling tire's side force follows its slip angle (relaxation length sigma): in steady
        # rolling z_y = sigma v_y / |v_x|, a cornering stiffness kappa sigma N per radian; at rest
        # the bristle holds the wheel still
        dX[off + ix.S_ZY, k] = vy - abs(vx) * zy * B[ix.BD_INV_SIGMA, k]
    else:
        inv_relax = B[ix.BD_INV_RELAX, k]
        dX[off + ix.S_ZX, k] = -zx * inv_relax
        dX[off + ix.S_ZY, k] = -zy * inv_relax
    return (active, Lc, l_hi, l_lo, zg, hub_h, hx, hy, hz, rcx, rcy, rcz, gx_x, gx_y, gy_x, gy_y, fx, fy, n_force,
            f_total, mu_x, mu_y, contact, gbx, gby, gbz, g_s)


@njit(**_LANE)
def strut_force(S, i, k, X, off, R00, R01, R02, R10, R11, R12, R20, R21, R22, c, psi, f_imp, f_pn, dX, dS,
                diag):
    """The second part of ``strut_core``, from ``strut_contact``'s values ``c``: the wheel along
    the strut with its stops (the derivative of L, L'), the force on the airframe and the
    diagnostics."""
    (active, Lc, l_hi, l_lo, zg, hub_h, hx, hy, hz, rcx, rcy, rcz, gx_x, gx_y, gy_x, gy_y, fx, fy, n_force,
     f_total, mu_x, mu_y, contact, gbx, gby, gbz, g_s) = c
    m2 = S[i, ix.SP_M2, k]
    L = X[off + ix.S_L, k]
    Ld = X[off + ix.S_LD, k]
    sx, sy, sz = S[i, ix.SP_DX, k], S[i, ix.SP_DY, k], S[i, ix.SP_DZ, k]

    # ground force on the wheel, earth then body axes
    Ge_x = fma(fx, gx_x, (fy + f_imp) * gy_x)
    Ge_y = fma(fx, gx_y, (fy + f_imp) * gy_y)
    Ge_z = -n_force
    Gbx = dot3(R00, R10, R20, Ge_x, Ge_y, Ge_z)
    Gby = dot3(R01, R11, R21, Ge_x, Ge_y, Ge_z)
    Gbz = dot3(R02, R12, R22, Ge_x, Ge_y, Ge_z)
    G_ax = dot3(Gbx, Gby, Gbz, sx, sy, sz)

    # wheel along the SDL, with the stops [2.17, 2.19, 2.45-2.47]
    if S[i, ix.SP_OLEO, k] == ix.OLEO_PNEUMATIC:
        f_oleo = f_pn
    else:
        f_oleo = fma(-S[i, ix.SP_C1, k], Ld, fma(S[i, ix.SP_K1, k], S[i, ix.SP_L0, k] - Lc, S[i, ix.SP_FTH, k]))
    a_free = fma(f_oleo + G_ax, S[i, ix.SD_INV_M2, k], g_s)
    held = False
    if L >= l_hi and Ld >= 0.0 and a_free >= 0.0:
        held = True
    elif L <= l_lo and Ld <= 0.0 and a_free <= 0.0:
        held = True
    # a strut that is not active (``strut_contact``) neither moves nor holds: it takes this
    # path too and its outputs are chosen below, as the early return before them gave them
    moves = active and not held
    f_strut = -(G_ax + m2 * g_s) if held else f_oleo  # a stop balances the wheel
    dX[off + ix.S_L, k] = Ld if moves else 0.0
    dX[off + ix.S_LD, k] = a_free if moves else 0.0
    ldd = a_free if moves else 0.0
    ld_out = Ld if moves else 0.0

    # force on the airframe: the ground force and the wheel's weight (the wheel is carried across
    # the strut), less the wheel's own acceleration along the SDL; equivalently the axial strut
    # force along -SDL plus the components normal to the SDL. The ground force acts at the
    # contact point, the wheel's weight and inertia at the hub.
    wx = m2 * fma(-ldd, sx, gbx)
    wy = m2 * fma(-ldd, sy, gby)
    wz = m2 * fma(-ldd, sz, gbz)
    Fx = Gbx + wx
    Fy = Gby + wy
    Fz = Gbz + wz
    Mx = fma(rcy, Gbz, -rcz * Gby) + fma(hy, wz, -hz * wy)
    My = fma(rcz, Gbx, -rcx * Gbz) + fma(hz, wx, -hx * wz)
    Mz = fma(rcx, Gby, -rcy * Gbx) + fma(hx, wy, -hy * wx)
    # not active: an attached wheel's whole weight is carried by the airframe, at the attachment
    attached = S[i, ix.SP_ATTACHED, k] > 0.5
    ax, ay, az = S[i, ix.SP_AX, k], S[i, ix.SP_AY, k], S[i, ix.SP_AZ, k]
    Wx, Wy, Wz = (m2 * gbx, m2 * gby, m2 * gbz) if attached else (0.0, 0.0, 0.0)
    Wmx, Wmy, Wmz = (ay * Wz - az * Wy, az * Wx - ax * Wz, ax * Wy - ay * Wx) if attached else (0.0, 0.0, 0.0)

    dS[i, ix.D_WOW, k] = 1.0 if contact else 0.0
    if diag >= DIAG_STEP:   # what the step reads (layout.DIAG_STEP)
        dS[i, ix.D_F_OLEO, k] = f_strut if active else 0.0
        dS[i, ix.D_F_TIRE, k] = f_total if active else 0.0
        dS[i, ix.D_MU_X, k] = mu_x
        dS[i, ix.D_MU_Y, k] = mu_y
    if diag == DIAG_ALL:
        r_now = S[i, ix.SP_RT, k] if S[i, ix.SP_TIRE, k] > 0.5 else S[i, ix.SP_RR, k]
        dS[i, ix.D_L, k] = Lc if active else L
        dS[i, ix.D_LD, k] = ld_out
        dS[i, ix.D_LDD, k] = ldd
        dS[i, ix.D_ZG, k] = zg
        dS[i, ix.D_F_NORMAL, k] = n_force
        dS[i, ix.D_F_ROLL, k] = fx
        dS[i, ix.D_F_SIDE, k] = fy + f_imp if active else 0.0
        dS[i, ix.D_PSI_T, k] = psi if active else 0.0
        dS[i, ix.D_HUB_H, k] = hub_h
        dS[i, ix.D_BOTTOM_H, k] = hub_h - r_now
    if not active:
        Fx, Fy, Fz, Mx, My, Mz = Wx, Wy, Wz, Wmx, Wmy, Wmz
    return Fx, Fy, Fz, Mx, My, Mz


# --- all the struts of one aircraft, part by part (issue 17) ------------------------------------
# Each strut is a long chain of dependent operations (a division, two square roots, the
# friction's limits, the stops); one strut after the other, the processor runs little of the next
# chain while it waits on the last. ``struts_forces_at`` therefore runs every strut's
# ``strut_contact`` first, then every strut's ``strut_force``, so that the chains of neighbouring
# struts overlap:
#
# - a tricycle's three struts (``_struts3_at``) unrolled, with constant strut indices: the values
#   between the two parts stay in registers, and the compiler schedules the three struts' code
#   together (tenth round: the single-aircraft step 0.90 of the chunked loop's, docs/speed.md);
# - any other number of struts (``_struts_chunked_at``) in chunks of up to STRUT_CHUNK struts,
#   the values between the two parts waiting in a small array on the stack
#   (``views.stack_array``: no allocation).
#
# Both are compiled functions of their own, called with the arrays' addresses, not inlined into
# the derivative: numba inlines by copying the callee's IR block by block, each block with a copy
# of the callee's whole scope, so the cost of inlining grows with the square of the callee's
# size (numba issue 8989). With the three struts unrolled and inlined, the derivative took
# 7-8 minutes to compile, twice (with and without its diagnostics); with the struts as calls,
# 36-45 s each, the struts' functions included (docs/speed.md, eleventh round). The call costs
# the step about 2 %.
#
# The operations, and the order of the sums, are those of ``strut_core`` strut after strut, so
# the results are the same to the bit (tests/test_batch_lanes.py compares both with the batch's
# ``strut_core``).
STRUT_CHUNK = 4
N_CARRY = 30   # strut_contact's 27 values, psi, f_imp, f_pn


@njit(**_LANE)
def _put(W, j, c, psi, f_imp, f_pn):
    (active, Lc, l_hi, l_lo, zg, hub_h, hx, hy, hz, rcx, rcy, rcz, gx_x, gx_y, gy_x, gy_y, fx, fy, n_force,
     f_total, mu_x, mu_y, contact, gbx, gby, gbz, g_s) = c
    W[j, 0] = 1.0 if active else 0.0
    W[j, 1] = Lc
    W[j, 2] = l_hi
    W[j, 3] = l_lo
    W[j, 4] = zg
    W[j, 5] = hub_h
    W[j, 6] = hx
    W[j, 7] = hy
    W[j, 8] = hz
    W[j, 9] = rcx
    W[j, 10] = rcy
    W[j, 11] = rcz
    W[j, 12] = gx_x
    W[j, 13] = gx_y
    W[j, 14] = gy_x
    W[j, 15] = gy_y
    W[j, 16] = fx
    W[j, 17] = fy
    W[j, 18] = n_force
    W[j, 19] = f_total
    W[j, 20] = mu_x
    W[j, 21] = mu_y
    W[j, 22] = 1.0 if contact else 0.0
    W[j, 23] = gbx
    W[j, 24] = gby
    W[j, 25] = gbz
    W[j, 26] = g_s
    W[j, 27] = psi
    W[j, 28] = f_imp
    W[j, 29] = f_pn


@njit(**_LANE)
def _get(W, j):
    c = (W[j, 0] > 0.5, W[j, 1], W[j, 2], W[j, 3], W[j, 4], W[j, 5], W[j, 6], W[j, 7], W[j, 8], W[j, 9],
         W[j, 10], W[j, 11], W[j, 12], W[j, 13], W[j, 14], W[j, 15], W[j, 16], W[j, 17], W[j, 18], W[j, 19],
         W[j, 20], W[j, 21], W[j, 22] > 0.5, W[j, 23], W[j, 24], W[j, 25], W[j, 26])
    return c, W[j, 27], W[j, 28], W[j, 29]


@njit(**_LANE)
def struts_forces_at(x, t, b, s, u, dx, ds, ns, R00, R01, R02, R10, R11, R12, R20, R21, R22, gs, deployed, rwy,
                     diag):
    """Every strut of one aircraft (K = 1, its arrays by address, ``ns`` struts: the
    derivative's X, B, S, U, dX and dS) as ``strut_turn``, ``oleo_pneumatic``, ``strut_runway``
    (if ``rwy``) and ``strut_core`` strut after strut would do them (the same derivatives,
    diagnostics and sums), part by part (the comment above). Returns the struts' force and
    moment on the airframe summed in strut order (Fx, Fy, Fz, Mx, My, Mz). ``diag`` must be a
    compile-time constant (``layout.DIAG_NONE``, ``DIAG_STEP`` or ``DIAG_ALL``)."""
    if ns == 3:
        return _struts3_at(x, t, b, s, u, dx, ds, R00, R01, R02, R10, R11, R12, R20, R21, R22, gs, deployed,
                           rwy, diag)
    return _struts_chunked_at(x, t, b, s, u, dx, ds, ns, R00, R01, R02, R10, R11, R12, R20, R21, R22, gs,
                              deployed, rwy, diag)


@njit(**_LANE)
def lane_views(x, b, s, u, dx, ds, ns):
    """One aircraft's X, B, S, U, dX and dS (C-contiguous, aircraft last, K = 1, ``ns`` struts)
    from their addresses: the arrays ``struts_forces_at`` is given (and, with its own,
    ``kernel.eval_lane_at``)."""
    nx = ix.N_BODY_STATES + ix.STRUT_STATES * ns
    return (f64_view(x, (nx, 1)), f64_view(b, (ix.N_BODY_EXT, 1)), f64_view(s, (ns, ix.N_STRUT_EXT, 1)),
            f64_view(u, (ix.N_INPUTS, 1)), f64_view(dx, (nx, 1)), f64_view(ds, (ns, ix.N_STRUT_DIAG, 1)))


@njit(**_LANE)
def _contact_of(X, k, t, B, S, U, dX, dS, R00, R01, R02, R10, R11, R12, R20, R21, R22, gs, deployed, rwy,
                diag, i):
    """The first part of strut ``i``: its turning angle, pneumatic oleo force, runway friction
    (if ``rwy``) and ``strut_contact``. Returns (``strut_contact``'s values, psi, f_imp, f_pn)."""
    off = ix.N_BODY_STATES + ix.STRUT_STATES * i
    psi, cpsi, spsi, f_imp = strut_turn(S, i, k, U[ix.IN_STEERING, k], gs, t)
    f_pn = oleo_pneumatic(S, i, k, X[off + ix.S_L, k], X[off + ix.S_LD, k])
    if rwy:
        strut_runway(X, B, S, i, k, R00, R01, R02, R10, R11, R12)
    fold_c = fold_cos(S, i, k, X, deployed) if diag == DIAG_ALL else 1.0
    c = strut_contact(S, i, k, X, off, R00, R01, R02, R10, R11, R12, R20, R21, R22, B, U, deployed, cpsi, spsi,
                      fold_c, dX, dS, diag)
    return c, psi, f_imp, f_pn


@njit(**_NORC)
def _struts3_at(x, t, b, s, u, dx, ds, R00, R01, R02, R10, R11, R12, R20, R21, R22, gs, deployed, rwy, diag):
    """``struts_forces_at`` of exactly three struts, unrolled."""
    X, B, S, U, dX, dS = lane_views(x, b, s, u, dx, ds, 3)
    k = 0
    c0, psi0, fi0, fp0 = _contact_of(X, k, t, B, S, U, dX, dS, R00, R01, R02, R10, R11, R12, R20, R21, R22, gs,
                                     deployed, rwy, diag, 0)
    c1, psi1, fi1, fp1 = _contact_of(X, k, t, B, S, U, dX, dS, R00, R01, R02, R10, R11, R12, R20, R21, R22, gs,
                                     deployed, rwy, diag, 1)
    c2, psi2, fi2, fp2 = _contact_of(X, k, t, B, S, U, dX, dS, R00, R01, R02, R10, R11, R12, R20, R21, R22, gs,
                                     deployed, rwy, diag, 2)
    o = ix.N_BODY_STATES
    n = ix.STRUT_STATES
    a0, a1, a2, a3, a4, a5 = strut_force(S, 0, k, X, o, R00, R01, R02, R10, R11, R12, R20, R21, R22, c0, psi0,
                                         fi0, fp0, dX, dS, diag)
    b0, b1, b2, b3, b4, b5 = strut_force(S, 1, k, X, o + n, R00, R01, R02, R10, R11, R12, R20, R21, R22, c1,
                                         psi1, fi1, fp1, dX, dS, diag)
    d0, d1, d2, d3, d4, d5 = strut_force(S, 2, k, X, o + 2 * n, R00, R01, R02, R10, R11, R12, R20, R21, R22, c2,
                                         psi2, fi2, fp2, dX, dS, diag)
    # summed in strut order from zero, as the chunked loop sums them (0.0 + x is not x for -0.0)
    return (((0.0 + a0) + b0) + d0, ((0.0 + a1) + b1) + d1, ((0.0 + a2) + b2) + d2, ((0.0 + a3) + b3) + d3,
            ((0.0 + a4) + b4) + d4, ((0.0 + a5) + b5) + d5)


@njit(**_NORC)
def _struts_chunked_at(x, t, b, s, u, dx, ds, ns, R00, R01, R02, R10, R11, R12, R20, R21, R22, gs, deployed,
                       rwy, diag):
    """``struts_forces_at`` of any number of struts, in chunks of STRUT_CHUNK struts."""
    X, B, S, U, dX, dS = lane_views(x, b, s, u, dx, ds, ns)
    k = 0
    W = stack_array(STRUT_CHUNK, N_CARRY)
    gfx = 0.0
    gfy = 0.0
    gfz = 0.0
    gmx = 0.0
    gmy = 0.0
    gmz = 0.0
    for i0 in range(0, ns, STRUT_CHUNK):
        i1 = min(ns, i0 + STRUT_CHUNK)
        for i in range(i0, i1):
            c, psi, f_imp, f_pn = _contact_of(X, k, t, B, S, U, dX, dS, R00, R01, R02, R10, R11, R12, R20, R21,
                                              R22, gs, deployed, rwy, diag, i)
            _put(W, i - i0, c, psi, f_imp, f_pn)
        for i in range(i0, i1):
            off = ix.N_BODY_STATES + ix.STRUT_STATES * i
            c, psi, f_imp, f_pn = _get(W, i - i0)
            sfx, sfy, sfz, smx, smy, smz = strut_force(S, i, k, X, off, R00, R01, R02, R10, R11, R12, R20, R21,
                                                       R22, c, psi, f_imp, f_pn, dX, dS, diag)
            gfx += sfx
            gfy += sfy
            gfz += sfz
            gmx += smx
            gmy += smy
            gmz += smz
    return gfx, gfy, gfz, gmx, gmy, gmz
