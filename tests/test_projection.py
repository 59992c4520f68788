"""The step's strut projection (``kernel.project_strut``) skips its bristle clamps for a bristle
well inside its friction limits; the result must be the exact clamps' bit for bit, on both sides
of every limit, at zero, signed zeros and NaN. The reference is the clamp as it was before the
shortcut (eighteenth round of issue 17), compiled here."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim_core.physics import kernel, layout as ix

OFF = ix.N_BODY_STATES   # strut 0's states


@njit(cache=False)
def _exact_clamp(zx0, zy0, mu_x, mu_y, kappa):
    zx = min(mu_x / kappa, max(-mu_x / kappa, zx0))
    zy = min(mu_y / kappa, max(-mu_y / kappa, zy0))
    mag = kappa * math.sqrt(zx * zx + zy * zy)
    if mag > mu_y:
        zx *= mu_y / mag
        zy *= mu_y / mag
    return zx, zy


def _cases(rng):
    """(zx, zy, mu_x, mu_y, kappa): random ones, and the bristle on, just inside and just
    outside each limit and the circle of their sum."""
    out = []
    edges = [0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 1.0 - 1e-9, -(1.0 - 1e-9), 1.0 - 1e-9 * (1 + 1e-7),
             1.0 - 1e-9 * (1 - 1e-7), 1.0 + 1e-15, 1.0 - 1e-15, 1.5, -2.0]
    for _ in range(4000):
        kappa = float(10.0 ** rng.uniform(2, 7))
        mu_x = float(rng.choice([0.0, rng.uniform(0.005, 1.2)]))
        mu_y = float(rng.uniform(0.05, 1.2))
        fx, fy = (float(rng.choice(edges)) if rng.random() < 0.6 else float(rng.uniform(-2, 2)) for _ in range(2))
        zx, zy = fx * mu_x / kappa, fy * mu_y / kappa
        if rng.random() < 0.2:   # on the circle of the two together
            r = float(rng.choice(edges[6:12]))
            a = float(rng.uniform(0, 2 * math.pi))
            zx, zy = r * mu_y / kappa * math.cos(a), r * mu_y / kappa * math.sin(a)
        out.append((zx, zy, mu_x, mu_y, kappa))
    out += [(math.nan, 0.0, 0.3, 0.8, 1e5), (0.0, math.nan, 0.3, 0.8, 1e5), (1e-310, -1e-310, 0.3, 0.8, 1e5),
            (1e300, 0.0, 0.3, 0.8, 1e5), (-0.0, -0.0, 0.0, 0.8, 1e5)]
    return out


def _bits(v):
    return np.float64(v).view(np.int64)


def test_the_bristle_shortcut_gives_the_exact_clamps_bits():
    from sim_core.scenario import load_scenario
    from sim_core.simulation import Simulation
    from conftest import SCENARIOS
    sim = Simulation(load_scenario(SCENARIOS / "rest.toml"))
    B, S = kernel.extended_params(sim.B, sim.S)
    x0 = sim.x.copy()
    x0[ix.GEAR] = 1.0
    rng = np.random.default_rng(20261225)
    skipped = clamped = 0
    for zx0, zy0, mu_x, mu_y, kappa in _cases(rng):
        X = x0.reshape((-1, 1)).copy()
        X[OFF + ix.S_L, 0] = 0.5 * (S[0, ix.SP_L0, 0] + S[0, ix.SP_LMIN, 0])   # between the stops
        X[OFF + ix.S_ZX, 0], X[OFF + ix.S_ZY, 0] = zx0, zy0
        Bk = B.copy()
        Bk[ix.B_FR_KAPPA, 0] = kappa
        dS = np.zeros((S.shape[0], ix.N_STRUT_DIAG, 1))
        dS[0, ix.D_MU_X, 0], dS[0, ix.D_MU_Y, 0] = mu_x, mu_y
        kernel.project_strut(X, 0, S, 0, Bk, dS)
        want = _exact_clamp(zx0, zy0, mu_x, mu_y, kappa)
        got = (X[OFF + ix.S_ZX, 0], X[OFF + ix.S_ZY, 0])
        case = (zx0.hex(), zy0.hex(), mu_x, mu_y, kappa)
        assert _bits(got[0]) == _bits(want[0]) and _bits(got[1]) == _bits(want[1]), case
        if (want[0], want[1]) == (zx0, zy0):
            skipped += 1
        else:
            clamped += 1
    assert skipped > 500 and clamped > 500   # both sides of the limits were tried
