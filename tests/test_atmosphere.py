"""The ISA density (``sim_core.physics.atmosphere``): its table of Taylor polynomials against
the standard's formulas computed to 40 digits with ``decimal`` (independent of both the table and
the float formulas), at random altitudes, at every node of the table and next to it, at the
tropopause and at the clamps; and its special values."""
from __future__ import annotations

import math
from decimal import Decimal, localcontext

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from sim_core.physics import atmosphere as atm
from sim_core.physics.atmosphere import isa_density, isa_density_exact

# within 1e-15 relative (about 4.5 ulp): float64's own formulas are within about 3 ulp
RTOL = 1e-15


def reference(alt_m: float) -> float:
    """The ISA density from its definition, in 40-digit decimal arithmetic: rho0 theta^(g/(R L) - 1)
    below the tropopause, rho11 exp(-g (h - 11 km) / (R T11)) above it; clamped as the model is."""
    h = min(max(alt_m, -1000.0), 32000.0)
    with localcontext() as ctx:
        ctx.prec = 40
        g, R, L, T0 = (Decimal(v) for v in ("9.80665", "287.05287", "0.0065", "288.15"))
        n = g / (R * L) - 1
        hd = Decimal(h)
        th11 = 1 - Decimal(11000) * L / T0
        if h < 11000.0:
            return float(Decimal("1.225") * (n * (1 - hd * L / T0).ln()).exp())
        rho11 = Decimal("1.225") * (n * th11.ln()).exp()
        return float(rho11 * (-g / (R * T0 * th11) * (hd - 11000)).exp())


@njit(cache=False)
def _compiled(h):
    out = np.empty_like(h)
    for i in range(h.size):
        out[i] = isa_density(h[i])
    return out


def _rel(a, b):
    return abs(a - b) / abs(b)


def test_the_table_agrees_with_the_standard_everywhere():
    rng = np.random.default_rng(20261223)
    nodes = atm.ALT_MIN_M + atm.ISA_STEP_M * np.arange(int((atm.ALT_MAX_M - atm.ALT_MIN_M) / atm.ISA_STEP_M) + 1)
    h = np.concatenate([rng.uniform(-1000.0, 32000.0, 4000), nodes, np.nextafter(nodes, -np.inf),
                        np.nextafter(nodes, np.inf), nodes + 0.5 * atm.ISA_STEP_M,
                        [10999.999999, 11000.0, 11000.000001, -1000.0, 32000.0, 0.0, -0.0]])
    got = _compiled(h)
    worst = max(_rel(g, reference(x)) for g, x in zip(got, h))
    assert worst <= RTOL, worst
    # the float formulas it is made from are as close, so the table adds no error of its own
    assert max(_rel(isa_density_exact(x), reference(x)) for x in h[:500]) <= RTOL


@settings(max_examples=300, deadline=None)
@given(st.floats(-5000.0, 40000.0, allow_nan=False))
def test_any_altitude(alt_m):
    assert _rel(isa_density(alt_m), reference(alt_m)) <= RTOL


def test_known_values_and_clamps():
    assert isa_density(0.0) == pytest.approx(1.225, rel=1e-15)
    # ICAO standard atmosphere tables: 0.36392 kg/m^3 at 11 km, 0.088035 at 20 km
    assert isa_density(11000.0) == pytest.approx(0.36392, rel=2e-5)
    assert isa_density(20000.0) == pytest.approx(0.088035, rel=2e-5)
    assert isa_density(-5000.0) == isa_density(-1000.0)
    assert isa_density(math.inf) == isa_density(32000.0)
    assert isa_density(-math.inf) == isa_density(-1000.0)
    assert math.isnan(isa_density(math.nan))   # a non-finite state stays non-finite
    # compiled and called from Python alike
    h = np.array([math.nan, 123.4, 31999.9])
    np.testing.assert_array_equal(_compiled(h)[1:], [isa_density(123.4), isa_density(31999.9)])
    assert math.isnan(_compiled(h)[0])


def test_continuous_and_decreasing():
    h = np.linspace(-1000.0, 32000.0, 66001)   # every half metre, across every node
    rho = _compiled(h)
    assert np.all(np.diff(rho) < 0.0)
    # no step at a node: neighbouring polynomials meet to rounding
    nodes = atm.ALT_MIN_M + atm.ISA_STEP_M * np.arange(1, 1320)
    below = _compiled(np.nextafter(nodes, -np.inf))
    at = _compiled(nodes)
    assert np.max(np.abs(at - below) / at) <= 2 * RTOL

