"""Attitude kinematics: unit quaternions (scalar first, body to earth), direction cosines, Euler angles.

Conventions: earth frame NED, body frame FRD; Euler angles are the 3-2-1 (yaw psi, pitch theta,
roll phi) sequence of the thesis [2.10-2.11]; ``dcm(q)`` is L_EB, which takes body components to
earth components (v_e = L_EB v_b). The thesis integrates the Euler angles [2.13]; we integrate the
quaternion, which has no singularity at theta = +-90 deg.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy", _nrt=False, inline="always")
def dcm_values(q0, q1, q2, q3):
    """L_EB for the unit quaternion (q0, q1, q2, q3), row by row as nine numbers (the kernel's
    form: no array, so that it inlines and vectorises)."""
    return (1.0 - 2.0 * (q2 * q2 + q3 * q3), 2.0 * (q1 * q2 - q0 * q3), 2.0 * (q1 * q3 + q0 * q2),
            2.0 * (q1 * q2 + q0 * q3), 1.0 - 2.0 * (q1 * q1 + q3 * q3), 2.0 * (q2 * q3 - q0 * q1),
            2.0 * (q1 * q3 - q0 * q2), 2.0 * (q2 * q3 + q0 * q1), 1.0 - 2.0 * (q1 * q1 + q2 * q2))


@njit(cache=True, nogil=True, error_model="numpy")
def dcm_from_quat(q0, q1, q2, q3, out):
    """Fill ``out`` (3x3) with L_EB for the unit quaternion (q0, q1, q2, q3)."""
    (out[0, 0], out[0, 1], out[0, 2], out[1, 0], out[1, 1], out[1, 2],
     out[2, 0], out[2, 1], out[2, 2]) = dcm_values(q0, q1, q2, q3)


@njit(cache=True, nogil=True, error_model="numpy")
def quat_from_euler(phi, theta, psi):
    """Quaternion (q0, q1, q2, q3) of the 3-2-1 Euler angles [rad]."""
    cphi, sphi = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cth, sth = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cpsi, spsi = math.cos(0.5 * psi), math.sin(0.5 * psi)
    q0 = cpsi * cth * cphi + spsi * sth * sphi
    q1 = cpsi * cth * sphi - spsi * sth * cphi
    q2 = cpsi * sth * cphi + spsi * cth * sphi
    q3 = spsi * cth * cphi - cpsi * sth * sphi
    return q0, q1, q2, q3


@njit(cache=True, nogil=True, error_model="numpy")
def euler_from_quat(q0, q1, q2, q3):
    """3-2-1 Euler angles (phi, theta, psi) [rad] of a unit quaternion; psi in (-pi, pi]. The
    sine of theta is clamped to [-1, 1]; a NaN stays NaN (as numpy's ``clip`` leaves it: numba's
    ``min`` and ``max`` would have made it -1)."""
    phi = math.atan2(2.0 * (q0 * q1 + q2 * q3), 1.0 - 2.0 * (q1 * q1 + q2 * q2))
    s = 2.0 * (q0 * q2 - q3 * q1)
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    theta = math.asin(s)
    psi = math.atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3))
    return phi, theta, psi


def dcm_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """L_EB from Euler angles, written out as the thesis's product of three rotations [2.11]."""
    cps, sps = math.cos(psi), math.sin(psi)
    cth, sth = math.cos(theta), math.sin(theta)
    cph, sph = math.cos(phi), math.sin(phi)
    rz = np.array([[cps, -sps, 0.0], [sps, cps, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cth, 0.0, sth], [0.0, 1.0, 0.0], [-sth, 0.0, cth]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cph, -sph], [0.0, sph, cph]])
    return rz @ ry @ rx


def dcm(q) -> np.ndarray:
    """L_EB of a quaternion given as a sequence, as a new array (for Python callers)."""
    out = np.empty((3, 3))
    dcm_from_quat(float(q[0]), float(q[1]), float(q[2]), float(q[3]), out)
    return out


def euler_from_quat_array(q: np.ndarray) -> np.ndarray:
    """Vectorised 3-2-1 Euler angles of an (N, 4) array of quaternions, as an (N, 3) array [rad]."""
    return np.stack([euler_angle_array(q, j) for j in range(3)], axis=1)


def euler_angle_array(q: np.ndarray, j: int) -> np.ndarray:
    """One of the Euler angles of ``euler_from_quat_array`` (j: 0 phi, 1 theta, 2 psi) [rad], the
    same values, for readers that need only one (a sweep's pitch).

    Row by row through ``euler_from_quat``, so with libm's atan2 and asin: numpy's ``arctan2`` and
    ``arcsin`` run other code on a processor with AVX-512 (their last bit differed from libm's
    in some 8 % of values on an AMD EPYC with it, 25 Dec 2026), and a telemetry table must have
    the same bits on every processor, and those of the metrics-only sweep's compiled pass over
    its rows (``sweep._scan_rows``)."""
    q = np.asarray(q, dtype=np.float64)
    if q.ndim != 2 or q.shape[1] != 4:
        raise ValueError(f"euler_angle_array: quaternions must be an (N, 4) array, not shape {q.shape}")
    if j not in (0, 1, 2):
        raise ValueError(f"euler_angle_array: j must be 0 (phi), 1 (theta) or 2 (psi), not {j!r}")
    out = np.empty(q.shape[0])
    _euler_angle_rows(q, j, out)
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def _euler_angle_rows(q, j, out):
    for i in range(q.shape[0]):
        out[i] = euler_from_quat(q[i, 0], q[i, 1], q[i, 2], q[i, 3])[j]


def dcm_array(q: np.ndarray) -> np.ndarray:
    """Vectorised L_EB of an (N, 4) quaternion array, as (N, 3, 3)."""
    q0, q1, q2, q3 = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    out = np.empty((q.shape[0], 3, 3))
    out[:, 0, 0] = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    out[:, 0, 1] = 2.0 * (q1 * q2 - q0 * q3)
    out[:, 0, 2] = 2.0 * (q1 * q3 + q0 * q2)
    out[:, 1, 0] = 2.0 * (q1 * q2 + q0 * q3)
    out[:, 1, 1] = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    out[:, 1, 2] = 2.0 * (q2 * q3 - q0 * q1)
    out[:, 2, 0] = 2.0 * (q1 * q3 - q0 * q2)
    out[:, 2, 1] = 2.0 * (q2 * q3 + q0 * q1)
    out[:, 2, 2] = 1.0 - 2.0 * (q1 * q1 + q2 * q2)
    return out
