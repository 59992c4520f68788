"""Telemetry columns (docs/formats.md, "telemetry.csv") computed from the kernel's record rows.

Every column name carries its SI unit. The required columns come first, in the documented order,
then the extras (thrust, angle of attack, actuator positions, accelerations...), then each
strut's extras (its friction limit coefficients).
"""
from __future__ import annotations

import io

import numpy as np

from .physics import layout as ix
from .physics.kernel import record_width
from .physics.rotations import dcm_array, euler_angle_array, euler_from_quat_array

BASE_COLUMNS = (
    "t_s x_m y_m h_cg_m alt_m u_mps v_mps w_mps gs_mps tas_mps p_degps q_degps r_degps "
    "phi_deg theta_deg psi_deg throttle brake_left brake_right steering elevator aileron rudder "
    "gear_Fx_N gear_Fy_N gear_Fz_N gear_Mx_Nm gear_My_Nm gear_Mz_Nm structure_contacts"
).split()
STRUT_COLUMNS = (
    "hub_dist_m hub_rate_mps hub_accel_mps2 ground_dist_m oleo_force_N tire_force_N normal_force_N "
    "roll_force_N side_force_N turn_angle_rad wow failed hub_height_m wheel_bottom_height_m"
).split()
EXTRA_COLUMNS = (
    "vs_mps thrust_N alpha_deg beta_deg engine_frac gear_pos flap_pos flaps_cmd gear_cmd "
    "ax_mps2 ay_mps2 az_mps2 rho_kg_per_m3"
).split()
# each strut's extras, after EXTRA_COLUMNS ("<strut>_mu_x", ...): the friction limit coefficients
# along x_T and y_T in effect (0 without contact; docs/formats.md)
STRUT_EXTRA_COLUMNS = ("mu_x", "mu_y")

_STRUT_DIAG = {
    "hub_dist_m": ix.D_L, "hub_rate_mps": ix.D_LD, "hub_accel_mps2": ix.D_LDD,
    "ground_dist_m": ix.D_ZG, "oleo_force_N": ix.D_F_OLEO, "tire_force_N": ix.D_F_TIRE,
    "normal_force_N": ix.D_F_NORMAL, "roll_force_N": ix.D_F_ROLL, "side_force_N": ix.D_F_SIDE,
    "turn_angle_rad": ix.D_PSI_T, "wow": ix.D_WOW, "hub_height_m": ix.D_HUB_H,
    "wheel_bottom_height_m": ix.D_BOTTOM_H, "mu_x": ix.D_MU_X, "mu_y": ix.D_MU_Y,
}


def columns(strut_names) -> list[str]:
    cols = list(BASE_COLUMNS)
    for s in strut_names:
        cols += [f"{s}_{c}" for c in STRUT_COLUMNS]
    cols += EXTRA_COLUMNS
    for s in strut_names:
        cols += [f"{s}_{c}" for c in STRUT_EXTRA_COLUMNS]
    return cols


def table(rows: np.ndarray, strut_names, failed_mask, runway_elevation_m: float) -> np.ndarray:
    """Telemetry table (n, len(columns)) from kernel record rows (n, record_width)."""
    ns = len(strut_names)
    n = rows.shape[0]
    assert rows.shape[1] == record_width(ns)
    nx = ix.state_size(ns)
    st = rows[:, 1:1 + nx]
    dg = rows[:, 1 + nx:1 + nx + ix.N_GLOBAL_DIAG]
    ds = rows[:, 1 + nx + ix.N_GLOBAL_DIAG:1 + nx + ix.N_GLOBAL_DIAG + ns * ix.N_STRUT_DIAG]
    ds = ds.reshape(n, ns, ix.N_STRUT_DIAG)
    u_in = rows[:, 1 + nx + ix.N_GLOBAL_DIAG + ns * ix.N_STRUT_DIAG:]
    quat = st[:, ix.Q0:ix.Q3 + 1]
    eul = np.degrees(euler_from_quat_array(quat))
    leb = dcm_array(quat)
    vel_e = np.einsum("nij,nj->ni", leb, st[:, ix.U:ix.W + 1])
    out = np.empty((n, len(columns(strut_names))))
    c = 0

    def put(values):
        nonlocal c
        out[:, c] = values
        c += 1

    put(rows[:, 0])
    put(st[:, ix.X_N])
    put(st[:, ix.X_E])
    put(-st[:, ix.X_D])
    put(runway_elevation_m - st[:, ix.X_D])
    put(st[:, ix.U])
    put(st[:, ix.V])
    put(st[:, ix.W])
    put(np.hypot(vel_e[:, 0], vel_e[:, 1]))
    put(dg[:, ix.G_TAS])
    put(np.degrees(st[:, ix.P]))
    put(np.degrees(st[:, ix.Q]))
    put(np.degrees(st[:, ix.R]))
    put(eul[:, 0])
    put(eul[:, 1])
    put(eul[:, 2])
    for k in (ix.IN_THROTTLE, ix.IN_BRAKE_L, ix.IN_BRAKE_R, ix.IN_STEERING, ix.IN_ELEVATOR,
              ix.IN_AILERON, ix.IN_RUDDER):
        put(u_in[:, k])
    for k in (ix.G_FX, ix.G_FY, ix.G_FZ, ix.G_MX, ix.G_MY, ix.G_MZ, ix.G_STRUCT_N):
        put(dg[:, k])
    mask = np.broadcast_to(np.asarray(failed_mask, dtype=float), (n, ns)) if ns else None
    for i in range(ns):
        for name in STRUT_COLUMNS:
            if name == "failed":
                put(mask[:, i])
            else:
                put(ds[:, i, _STRUT_DIAG[name]])
    put(-vel_e[:, 2])
    put(dg[:, ix.G_THRUST])
    put(np.degrees(dg[:, ix.G_ALPHA]))
    put(np.degrees(dg[:, ix.G_BETA]))
    put(st[:, ix.ENG])
    put(st[:, ix.GEAR])
    put(st[:, ix.FLAP])
    put(u_in[:, ix.IN_FLAP])
    put(u_in[:, ix.IN_GEAR])
    put(dg[:, ix.G_AX])
    put(dg[:, ix.G_AY])
    put(dg[:, ix.G_AZ])
    put(dg[:, ix.G_RHO])
    for i in range(ns):
        for name in STRUT_EXTRA_COLUMNS:
            put(ds[:, i, _STRUT_DIAG[name]])
    assert c == out.shape[1]
    return out


# Every value of a record row below this in magnitude makes every column of its telemetry row
# finite: the table's arithmetic (degrees, sums, products with a unit quaternion's matrix,
# hypot) grows a value by far less than 1e150 on its way to 1.8e308.
FINITE_TABLE_BOUND = 1e150


# how a column of ``table_columns`` comes from a record row (``column_sources``): the row's value
# at a column, that value negated, the runway elevation less it, or an Euler angle [deg] of the
# quaternion starting at that column
SRC_COPY, SRC_NEG, SRC_ALT, SRC_EULER = 0, 1, 2, 3


def column_sources(strut_names, names) -> np.ndarray:
    """For each column ``names`` of ``table_columns``: (kind ``SRC_*``, the record row's column
    it comes from, the Euler angle's index for ``SRC_EULER``: 0 phi, 1 theta, 2 psi), as an
    (len(names), 3) int64 array; ``KeyError`` for a column that needs more (the failure mask, a
    frame change)."""
    ns = len(strut_names)
    base = 1 + ix.state_size(ns) + ix.N_GLOBAL_DIAG
    out = np.zeros((len(names), 3), dtype=np.int64)
    for c, name in enumerate(names):
        if name == "t_s":
            out[c] = SRC_COPY, 0, 0
        elif name == "h_cg_m":
            out[c] = SRC_NEG, 1 + ix.X_D, 0
        elif name == "alt_m":
            out[c] = SRC_ALT, 1 + ix.X_D, 0
        elif name in ("phi_deg", "theta_deg", "psi_deg"):   # only the angle asked for
            out[c] = SRC_EULER, 1 + ix.Q0, ("phi_deg", "theta_deg", "psi_deg").index(name)
        else:   # "<strut>_<column>"; strut names may hold underscores themselves
            match = [(i, name[len(s) + 1:]) for i, s in enumerate(strut_names)
                     if name.startswith(s + "_") and name[len(s) + 1:] in _STRUT_DIAG]
            if not match:
                raise KeyError(name)
            i, col = match[0]
            out[c] = SRC_COPY, base + i * ix.N_STRUT_DIAG + _STRUT_DIAG[col], 0
    return out


def table_columns(rows: np.ndarray, strut_names, runway_elevation_m: float, names) -> np.ndarray:
    """The columns ``names`` of ``table(rows, ...)`` (n, len(names)), the same values computed
    the same way, without the rest of the table: for readers that need a few columns of many
    rows (a sweep's metrics). Only the columns that need no failure mask: ``t_s``, ``h_cg_m``,
    ``alt_m``, the Euler angles and the strut columns other than ``failed``; ``KeyError`` for
    the others (``column_sources``)."""
    assert rows.shape[1] == record_width(len(strut_names))
    out = np.empty((rows.shape[0], len(names)))
    for c, (kind, src, j) in enumerate(column_sources(strut_names, names).tolist()):
        if kind == SRC_COPY:
            out[:, c] = rows[:, src]
        elif kind == SRC_NEG:
            out[:, c] = -rows[:, src]
        elif kind == SRC_ALT:
            out[:, c] = runway_elevation_m - rows[:, src]
        else:
            out[:, c] = np.degrees(euler_angle_array(rows[:, src:src + 4], j))
    return out


def csv_text(tab: np.ndarray) -> str:
    """Rows as CSV text with 10 significant digits: deterministic, so identical runs give
    byte-identical files."""
    buf = io.StringIO()
    np.savetxt(buf, tab, fmt="%.10g", delimiter=",")
    return buf.getvalue()


def read_csv(path) -> dict[str, np.ndarray]:
    """A telemetry file as a dict of columns."""
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}
