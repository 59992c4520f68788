"""Index names of the flat arrays the compiled kernel works on.

This is the one place where the layout of the state vector, the packed parameter rows and the
diagnostic outputs is defined. The packing code (``sim_core.packing``) fills these arrays from the
readable frozen dataclasses; the kernel reads them with these names. Module-level integers are
compile-time constants for numba.

State vector ``x`` of one aircraft (float64, length ``state_size(n_struts)``)
-----------------------------------------------------------------------------
=========  ==========================================================================
slice      meaning
=========  ==========================================================================
0:3        ``X_N, X_E, X_D``: CG position in the earth frame (NED, runway surface z = 0) [m]
3:6        ``U, V, W``: CG velocity relative to the Earth, body axes [m/s]
6:10       ``Q0..Q3``: attitude quaternion, body to earth (scalar first), unit norm
10:13      ``P, Q, R``: body rates relative to the (inertial, flat) Earth [rad/s]
13         ``ENG``: engine spool state, fraction of maximum thrust [-]
14         ``GEAR``: gear position, 0 retracted .. 1 down and locked [-]
15         ``FLAP``: flap position, 0 up .. 1 landing flap [-]
16 + 4 i   per strut i: ``S_L`` hub distance |ZaZw| [m], ``S_LD`` its rate [m/s],
           ``S_ZX``, ``S_ZY`` friction bristle deflection along the wheel's ground-projected
           rolling / side axes [m]
=========  ==========================================================================
"""
from __future__ import annotations

# --- state -------------------------------------------------------------------------------------
X_N, X_E, X_D = 0, 1, 2
U, V, W = 3, 4, 5
Q0, Q1, Q2, Q3 = 6, 7, 8, 9
P, Q, R = 10, 11, 12
ENG = 13
GEAR = 14
FLAP = 15
N_BODY_STATES = 16
STRUT_STATES = 4
S_L, S_LD, S_ZX, S_ZY = 0, 1, 2, 3


def state_size(n_struts: int) -> int:
    return N_BODY_STATES + STRUT_STATES * n_struts


def strut_offset(i: int) -> int:
    return N_BODY_STATES + STRUT_STATES * i


# --- pilot inputs ------------------------------------------------------------------------------
IN_THROTTLE = 0      # 0..1
IN_ELEVATOR = 1      # -1..1, positive = stick aft = nose up
IN_AILERON = 2       # -1..1, positive = roll right
IN_RUDDER = 3        # -1..1, positive = yaw right (right pedal)
IN_BRAKE_L = 4       # 0..1
IN_BRAKE_R = 5       # 0..1
IN_STEERING = 6      # -1 (left) .. 1 (right)
IN_FLAP = 7          # commanded flap position 0..1 (up, take-off, landing)
IN_GEAR = 8          # 1 = gear lever down, 0 = up
N_INPUTS = 9

# --- body parameter row ------------------------------------------------------------------------
B_MASS_BODY = 0      # rigid airframe mass, without the wheels [kg]
B_MASS_TOTAL = 1     # total mass [kg]
B_I = 2              # 9 entries: inertia tensor, row-major, body axes [kg m^2]
B_IINV = 11          # 9 entries: its inverse
B_G = 20             # gravity [m/s^2]
B_RWY_ELEV = 21      # runway elevation above sea level [m]
B_WIND_N = 22        # wind velocity (the air's motion) in earth axes [m/s]
B_WIND_E = 23
B_WIND_D = 24
B_HAS_AERO = 25      # 1.0 if the aircraft has aerodynamics
B_S = 26             # wing area [m^2]
B_SPAN = 27          # [m]
B_CHORD = 28         # mean aerodynamic chord [m]
B_CL0 = 29
B_CLA = 30
B_CLQ = 31
B_CLDE = 32
B_CD0 = 33
B_CDK = 34           # induced drag factor K in CD = CD0 + K CL^2
B_CM0 = 35
B_CMA = 36
B_CMQ = 37
B_CMDE = 38
B_CYB = 39
B_CYDR = 40
B_CLB = 41           # rolling moment (C_l) derivatives
B_CLP = 42
B_CLR = 43
B_CLDA = 44
B_CLDR = 45
B_CNB = 46
B_CNP = 47
B_CNR = 48
B_CNDA = 49
B_CNDR = 50
B_DCL_FLAP = 51      # increments at full (landing) flap
B_DCD_FLAP = 52
B_DCM_FLAP = 53
B_DCD_GEAR = 54      # gear fully down
B_ALPHA_STALL = 55   # [rad]
B_DE_MAX = 56        # control surface travel [rad]
B_DA_MAX = 57
B_DR_MAX = 58
B_THRUST_MAX = 59    # [N]
B_ENG_X = 60         # thrust point, body axes [m]
B_ENG_Y = 61
B_ENG_Z = 62
B_ENG_TAU = 63       # spool time constant [s]
B_GEAR_RATE = 64     # 1 / gear transit time [1/s]
B_FLAP_RATE = 65     # 1 / flap transit time [1/s]
B_ST_K = 66          # structure contact spring [N/m]
B_ST_C = 67          # structure contact damper [N s/m]
B_ST_MU = 68         # structure sliding friction coefficient [-]
B_ST_VEPS = 69       # velocity below which structure friction is regularised [m/s]
B_FR_KAPPA = 70      # friction bristle stiffness per newton of normal force [1/m]
B_FR_TAU = 71        # friction bristle damping time [s]
B_FR_RELAX = 72      # bristle relaxation time when the wheel is off the ground [s]
B_STALL_BLEND = 73   # width of the stall blend [rad]
B_FR_SIGMA = 74      # side-force relaxation length of a rolling tire [m]
# runway surface condition per third (docs/runway.md); B_RWY_ON 0.0: dry everywhere, nothing else read
B_RWY_ON = 75        # 1.0 if any third is not plain dry
B_RWY_X1 = 76        # end of the touchdown third, along the runway from the threshold [m]
B_RWY_X2 = 77        # end of the midpoint third [m]
B_RWY_HYD_RATIO = 78  # friction ratio while hydroplaning [-]
B_RWY_RATIO = 79     # 3 entries: friction ratio of each third (a fraction of mu_kinetic) [-]
B_RWY_WET = 82       # 3 entries: multiplier of the wet-runway curve (14 CFR 25.109(c)), 0 = constant ratio
B_RWY_FLOOD = 85     # 3 entries: 1.0 if standing water or slush deeper than 3 mm (hydroplaning)
N_BODY_PARAMS = 88
# derived body parameters (issue 17): never packed; the kernel's entry points (``run_aircraft``,
# ``diagnostics``, ``run_batch``) append them to their own copy of B (``kernel.derive_params``)
# so that the derivative multiplies where it divided and takes one exponential, not two
BD_INV_BLEND = N_BODY_PARAMS        # 1 / B_STALL_BLEND [1/rad]
BD_E12 = N_BODY_PARAMS + 1          # exp(2 a_stall / blend): the stall blend's e1 e2 [-]
BD_INV_SIGMA = N_BODY_PARAMS + 2    # 1 / B_FR_SIGMA [1/m]
BD_INV_RELAX = N_BODY_PARAMS + 3    # 1 / B_FR_RELAX [1/s]
BD_INV_ENG_TAU = N_BODY_PARAMS + 4  # 1 / B_ENG_TAU [1/s]
N_BODY_EXT = N_BODY_PARAMS + 5

# --- strut parameter row (effective values: failures already applied) --------------------------
SP_AX, SP_AY, SP_AZ = 0, 1, 2        # attachment point Za, body axes [m]
SP_DX, SP_DY, SP_DZ = 3, 4, 5        # SDL unit vector (strut z axis), body axes
SP_XX, SP_XY, SP_XZ = 6, 7, 8        # strut x axis, body axes (rolling direction at psi_T = 0)
SP_L0 = 9            # unloaded (fully extended) hub distance [m]
SP_LMIN = 10         # fully compressed hub distance [m]
SP_K1 = 11           # oleo spring [N/m]
SP_C1 = 12           # oleo damper [N s/m]
SP_FTH = 13          # oleo breakout threshold (preload at full extension) [N]
SP_K2 = 14           # tire spring [N/m]
SP_RT = 15           # tire radius [m]
SP_RR = 16           # rim radius [m]
SP_KR = 17           # rim contact spring [N/m]
SP_M2 = 18           # wheel and unsprung mass [kg]
SP_MU_ROLL = 19
SP_MU_KIN = 20
SP_MU_RIM_ROLL = 21
SP_MU_RIM_KIN = 22
SP_MU_BRAKE_MAX = 23 # brake friction coefficient at full pedal [-]
SP_BRAKE = 24        # 0 none, 1 left pedal, 2 right pedal
SP_STEER = 25        # 1.0 if steerable
SP_STEER_MAX = 26    # tiller authority [rad]
SP_STEER_V0 = 27     # ground speed where steering starts to fade [m/s]
SP_STEER_V1 = 28     # ground speed where steering has faded out [m/s]
SP_ACTIVE = 29       # 1.0 strut present and deployable; 0.0 not deployed / severed
SP_TIRE = 30         # 1.0 tire on the wheel; 0.0 lost or blown (rim only)
SP_JAMMED = 31       # 1.0 oleo jammed at SP_LJAM
SP_LJAM = 32
SP_BRAKE_MULT = 33   # brake degradation multiplier
SP_BRAKE_JAM = 34    # jammed brake level 0..1, or -1 if not jammed
SP_SHIMMY_AMP = 35   # [rad]
SP_SHIMMY_OMEGA = 36 # [rad/s]
SP_SHIMMY_T0 = 37    # [s]
SP_SPIKE_AMP = 38    # blowout turning spike [rad]
SP_SPIKE_T0 = 39     # [s]
SP_SPIKE_TAU = 40    # decay time of the spike and side-force impulse [s]
SP_SIDE_FORCE = 41   # peak of the blowout side-force impulse, along +y_T [N]
SP_TH_TIRE = 42      # pilot-caused threshold forces [N] (inf = off)
SP_TH_JAM = 43
SP_TH_SEVER = 44
SP_ATTACHED = 45     # 1.0 unless severed (a severed wheel leaves the aircraft's mass)
# oleo model (docs/model.md, "The oleo-pneumatic strut"); the linear model uses SP_K1, SP_C1, SP_FTH
SP_OLEO = 46         # OLEO_LINEAR or OLEO_PNEUMATIC
SP_GAS_F0 = 47       # absolute gas pressure at full extension times the piston area, p0 A_a [N]
SP_GAS_FATM = 48     # atmospheric pressure times the piston area, p_atm A_a [N]
SP_GAS_V0 = 49       # gas volume at full extension [m^3]
SP_GAS_A = 50        # piston (pneumatic) area A_a [m^2]
SP_GAS_N = 51        # polytropic exponent [-]
SP_GAS_MULT = 52     # gas-force multiplier (failure oleo_spring), 1 nominal
SP_DAMP_K = 53       # rho A_h^3 / (2 C_d^2) [kg m^3]: the orifice force is SP_DAMP_K / a^2 sdot |sdot|
SP_ORIF_A = 54       # net orifice area in compression without a metering pin [m^2]
SP_ORIF_AR = 55      # net orifice area in extension (rebound valve) [m^2], or -1: as in compression
SP_DAMP_MULT = 56    # damping multiplier (failure oleo_damper), 1 nominal
SP_SEAL_F = 57       # seal (Coulomb) friction force [N]
SP_SEAL_INV_VEPS = 58  # 1 / the stroke rate below which the seal friction is regularised [s/m]
SP_DAMP_C = 59       # SP_DAMP_K / SP_ORIF_A^2: orifice coefficient in compression without a pin [N s^2/m^2]
SP_DAMP_CR = 60      # SP_DAMP_K / SP_ORIF_AR^2 in extension, or -1: as in compression
SP_PIN_N = 61        # number of metering-pin table points (0: constant orifice area)
SP_PIN_S = 62        # MAX_PIN_POINTS strokes of the metering-pin table [m], increasing
SP_PIN_A = 78        # MAX_PIN_POINTS net orifice areas at those strokes [m^2]
MAX_PIN_POINTS = 16
# runway condition (docs/runway.md): the wet-runway friction ratio of this tire as a cubic in
# x = ground speed / 100 kt (14 CFR 25.109(c) at its pressure, anti-skid efficiency and dry
# reference folded in), and its hydroplaning speed now (9 sqrt(p) kt, or 7.7 sqrt(p) kt for a
# tire that touched down without spinning up)
SP_WET_C0 = SP_PIN_A + MAX_PIN_POINTS
SP_WET_C1 = SP_WET_C0 + 1
SP_WET_C2 = SP_WET_C0 + 2
SP_WET_C3 = SP_WET_C0 + 3
SP_V_HYD = SP_WET_C0 + 4   # [m/s]
# the kinetic friction coefficients in effect (tire, rim): the nominal ones on a dry runway; on
# any other, gear.strut_runway writes them (scaled by the runway's friction ratio) before each
# use, so the dry runway's derivative reads them and does nothing else
SP_MU_KIN_EFF = SP_WET_C0 + 5
SP_MU_RIM_KIN_EFF = SP_WET_C0 + 6
N_STRUT_PARAMS = SP_WET_C0 + 7
# derived strut parameters, appended by the kernel's entry points like BD_* above
SD_INV_M2 = N_STRUT_PARAMS          # 1 / SP_M2 [1/kg]
SD_YSX = N_STRUT_PARAMS + 1         # the strut's y axis y_S = z_S x x_S, body axes (3 entries)
SD_YSY = N_STRUT_PARAMS + 2
SD_YSZ = N_STRUT_PARAMS + 3
N_STRUT_EXT = N_STRUT_PARAMS + 4

OLEO_LINEAR = 0.0
OLEO_PNEUMATIC = 1.0
P_ATM_PA = 101325.0  # atmospheric pressure outside the oleo-pneumatic strut [Pa]

# --- per-strut diagnostics written by the kernel ------------------------------------------------
D_L = 0              # |ZaZw| used (after the stops)
D_LD = 1             # its rate
D_LDD = 2            # its acceleration
D_ZG = 3             # |ZaZg| (capped at D_ZG_MAX when the strut cannot reach the ground)
D_F_OLEO = 4         # force through the oleo, positive in compression [N]
D_F_TIRE = 5         # tire (plus rim) force, positive in compression [N]
D_F_NORMAL = 6       # ground normal force [N]
D_F_ROLL = 7         # friction on the aircraft along +x_T [N]
D_F_SIDE = 8         # friction on the aircraft along +y_T [N]
D_PSI_T = 9          # turning angle [rad]
D_WOW = 10           # 1.0 if the tire (or rim) touches the ground
D_HUB_H = 11         # hub height above the runway [m]
D_BOTTOM_H = 12      # height of the undeformed wheel bottom above the runway [m]
D_MU_X = 13          # friction limit coefficient along x_T (rolling + brake, capped)
D_MU_Y = 14          # friction limit coefficient along y_T
N_STRUT_DIAG = 15
# What a derivative fills besides dX (its ``diag``, a compile-time constant at every call site):
# RK4's later stages only D_WOW; the step's first stage also what the step itself reads (the
# contact flags, the pilot-caused threshold forces D_F_OLEO and D_F_TIRE, which the peaks keep too,
# and the friction limits D_MU_X, D_MU_Y of the bristle projection); a step that records a row
# every diagnostic, strut and global (issue 17, eighteenth round: the batch lane x0.94-0.97 and
# the single step x0.975-0.99 against every diagnostic at every step).
DIAG_NONE = 0
DIAG_STEP = 1
DIAG_ALL = 2
D_ZG_MAX = 1.0e4

# --- whole-aircraft diagnostics -------------------------------------------------------------------
G_FX, G_FY, G_FZ, G_MX, G_MY, G_MZ = 0, 1, 2, 3, 4, 5   # landing gear force/moment, body axes
G_STRUCT_N = 6       # number of structure points touching
G_THRUST = 7         # [N]
G_ALPHA = 8          # [rad]
G_BETA = 9           # [rad]
G_TAS = 10           # [m/s]
G_RHO = 11           # [kg/m^3]
G_AX, G_AY, G_AZ = 12, 13, 14   # CG acceleration relative to the Earth, body axes [m/s^2]
N_GLOBAL_DIAG = 15

# --- kernel stop reasons ------------------------------------------------------------------------
STOP_DONE = 0        # ran all requested steps
STOP_WOW = 1         # a strut's weight-on-wheels changed
STOP_STRUCT = 2      # a structure point started or stopped touching
STOP_THRESHOLD = 3   # a pilot-caused threshold force was exceeded
STOP_NONFINITE = 4   # the state became non-finite (reported, never recorded)
STOP_EDGE = 5        # at an excursion check (``run_aircraft``'s edge_every) the centre is off the runway
