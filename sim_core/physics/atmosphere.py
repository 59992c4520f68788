"""International Standard Atmosphere: air density from the altitude above sea level (troposphere
and the isothermal layer above it; clamped to -1 km .. 32 km).

The density is a power of the temperature ratio in the troposphere and an exponential above it.
The derivative evaluates it at every stage of every step, where ``exp`` and ``log`` together
cost about 18 ns per aircraft in the batch kernel's loop (issue 17, ``docs/speed.md``).
``isa_density`` instead evaluates a table of Taylor polynomials: one per ``ISA_STEP_M`` of
altitude, of degree ``ISA_DEGREE``, made at import from the exact formulas
(``isa_density_exact``). Over a 25 m interval the series' next term is below 1e-17 of the
density (2e-21 in the troposphere, 5e-18 in the isothermal layer), so the polynomial agrees with
the formulas to rounding (``tests/test_atmosphere.py``: within 1e-15 relative, about 4 ulp), and
it is arithmetic only: a few loads and ten operations.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

RHO0_KG_PER_M3 = 1.225
T0_K = 288.15
LAPSE_K_PER_M = 0.0065
TROPOPAUSE_M = 11000.0
R_AIR_J_PER_KG_K = 287.05287
G0_MPS2 = 9.80665
ALT_MIN_M = -1000.0
ALT_MAX_M = 32000.0

# the density's exponent in the troposphere, rho = rho0 theta^(expo - 1)
_EXPO = G0_MPS2 / (R_AIR_J_PER_KG_K * LAPSE_K_PER_M)
_THETA11 = 1.0 - LAPSE_K_PER_M * TROPOPAUSE_M / T0_K
_RHO11 = RHO0_KG_PER_M3 * _THETA11 ** (_EXPO - 1.0)
# 1 / the density's scale height in the isothermal layer [1/m]
_K_ISO = G0_MPS2 / (R_AIR_J_PER_KG_K * T0_K * _THETA11)

# the table: row j holds the Taylor coefficients at h_j = ALT_MIN_M + j ISA_STEP_M, for
# h in [h_j, h_j + ISA_STEP_M); the tropopause is a node, so no interval straddles it
ISA_STEP_M = 25.0
ISA_DEGREE = 5
_N_INTERVALS = int(round((ALT_MAX_M - ALT_MIN_M) / ISA_STEP_M))
_INV_STEP = 1.0 / ISA_STEP_M


def isa_density_exact(alt_m: float) -> float:
    """ISA air density [kg/m^3] from its formulas (Python's ``**`` and ``math.exp``): the
    reference the table is made from and tested against."""
    h = min(max(alt_m, ALT_MIN_M), ALT_MAX_M)
    if h != h:
        return h
    if h < TROPOPAUSE_M:
        return RHO0_KG_PER_M3 * (1.0 - h * LAPSE_K_PER_M / T0_K) ** (_EXPO - 1.0)
    return _RHO11 * math.exp(-_K_ISO * (h - TROPOPAUSE_M))


def _isa_table() -> np.ndarray:
    tab = np.empty((_N_INTERVALS + 1, ISA_DEGREE + 1))
    n = _EXPO - 1.0
    for j in range(_N_INTERVALS + 1):
        h0 = ALT_MIN_M + ISA_STEP_M * j
        rho = isa_density_exact(h0)
        if h0 < TROPOPAUSE_M:
            # rho0 (theta_j (1 - x))^n with x = L d / T_j: the binomial series in d
            a = -LAPSE_K_PER_M / (T0_K - LAPSE_K_PER_M * h0)
            c, binom = rho, 1.0
            for k in range(ISA_DEGREE + 1):
                tab[j, k] = c * binom
                binom *= (n - k) / (k + 1)
                c *= a
        else:
            c = rho
            for k in range(ISA_DEGREE + 1):
                tab[j, k] = c
                c *= -_K_ISO / (k + 1)
    return tab


_ISA_TAB = _isa_table()
_ISA_LAST = _N_INTERVALS
ISA_LAST = _ISA_LAST   # the table's last interval


_INLINE = dict(cache=True, nogil=True, error_model="numpy", _nrt=False, inline="always")


@njit(**_INLINE)
def isa_clamp(alt_m):
    """The altitude the table is evaluated at: clamped to ALT_MIN_M .. ALT_MAX_M (NaN stays NaN)."""
    return min(max(alt_m, ALT_MIN_M), ALT_MAX_M)


@njit(**_INLINE)
def isa_position(h):
    """Where the clamped altitude ``h`` lies in the table, in intervals from its first node:
    ``isa_density`` takes the interval of its whole part (NaN for a NaN altitude)."""
    return (h - ALT_MIN_M) * _INV_STEP


@njit(**_INLINE)
def isa_polynomial(j, h):
    """The table's polynomial of interval ``j`` at the clamped altitude ``h`` [kg/m^3]."""
    d = h - (ALT_MIN_M + ISA_STEP_M * j)
    return (_ISA_TAB[j, 0] + d * (_ISA_TAB[j, 1] + d * (_ISA_TAB[j, 2] + d * (_ISA_TAB[j, 3] + d * (
        _ISA_TAB[j, 4] + d * _ISA_TAB[j, 5])))))


@njit(**_INLINE)
def isa_density(alt_m):
    """ISA air density [kg/m^3] at a geometric altitude above sea level [m] (the table of
    Taylor polynomials, see the module's docstring). NaN for a NaN altitude."""
    h = isa_clamp(alt_m)
    if h != h:
        return h
    # the interval; at a node the rounding of the product may pick the interval below it, whose
    # polynomial is as good there
    j = min(_ISA_LAST, max(0, int(isa_position(h))))
    return isa_polynomial(j, h)
