"""Response metrics (sim_core.metrics) on synthetic signals with closed-form answers.

The step response of a second-order system from rest, with sigma = zeta wn and
wd = wn sqrt(1 - zeta^2),

    x(t) = A (1 - exp(-sigma t) (cos(wd t) + sigma / wd sin(wd t)))
         = A (1 - exp(-sigma t) (wn / wd) cos(wd t - phi)),   phi = atan(sigma / wd),

has its extremes at t_k = k pi / wd, where |x - A| = A exp(-sigma t_k): the first is the
overshoot exp(-zeta pi / sqrt(1 - zeta^2)). Its zero crossings about A come exactly every
pi / wd (the frequency is wd / 2 pi), and it last leaves a +-5 % band where
exp(-sigma t) (wn / wd) |cos(wd t - phi)| = 0.05 (solved here by root finding on the
continuous function, not on the samples). (The simpler A (1 - exp(-sigma t) cos(wd t)) shares
the frequency but not the overshoot formula: it starts with a velocity.)

Every tolerance below follows from the sampling interval (or from the noise actually added),
never from the code's output.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from sim_core.metrics import (HYSTERESIS_FRACTION, oscillation_frequency, response_metrics,
                              settling_time)

A = 2.0e4            # step size [N], about a main gear's static load
ZETA = 0.2
FN_HZ = 2.0          # undamped natural frequency [Hz]
WN = 2.0 * math.pi * FN_HZ
SIGMA = ZETA * WN
WD = WN * math.sqrt(1.0 - ZETA ** 2)
PHI = math.atan(SIGMA / WD)
DT = 0.01            # 100 Hz, the telemetry's default rate
T_END = 15.0
BAND = 0.05


def step_response(dt=DT, t_end=T_END):
    t = np.arange(0.0, t_end + dt / 2, dt)
    return t, A * (1.0 - np.exp(-SIGMA * t) * (np.cos(WD * t) + SIGMA / WD * np.sin(WD * t)))


def envelope_excess(t):
    """|x - A| / A - band of the continuous response: positive outside the band."""
    return np.exp(-SIGMA * t) * WN / WD * np.abs(np.cos(WD * t - PHI)) - BAND


def exact_settling_time():
    """Last time the continuous response leaves the band, by bracketing on a fine grid."""
    grid = np.arange(0.0, 5.0, 1e-4)
    g = envelope_excess(grid)
    last = np.flatnonzero((g[:-1] > 0) & (g[1:] <= 0))[-1]
    return brentq(envelope_excess, grid[last], grid[last + 1], xtol=1e-12)


def peak_sampling_error(dt=DT):
    """Largest error of a sampled maximum, relative to A: the true peak lies within dt/2 of a
    sample, where x differs from the peak by at most max|x''| (dt/2)^2 / 2, and
    |x''| <= A (wn / wd) (sigma + wd)^2."""
    return WN / WD * (SIGMA + WD) ** 2 * dt ** 2 / 8.0


def crossing_error(dt=DT):
    """Bound on a zero crossing located by linear interpolation between samples dt apart:
    dt^2 max|f''| / (8 |f'|) with |f''| <= C (sigma + wd)^2 e^(-sigma t) e^(sigma dt) and
    |f'| >= C wd e^(-sigma t) (1 - wd dt) near a zero of f = C e^(-sigma t) cos(wd t - phi)."""
    return dt ** 2 * (SIGMA + WD) ** 2 * math.exp(SIGMA * dt) / (8.0 * WD * (1.0 - WD * dt))


def test_damped_step_response_has_its_closed_form_metrics():
    t, x = step_response()
    pitch = np.full_like(t, 1.9)
    h = np.full_like(t, 1.2)
    m = response_metrics(t, x, pitch, h, tire_force_N=1.01 * x)
    # the settled mean over the last 1.5 s differs from A by at most A exp(-sigma 13.5 s)
    settle_err = math.exp(-SIGMA * 0.9 * T_END)
    assert m["settled_force_N"] == pytest.approx(A, rel=settle_err + 1e-12)
    assert m["settled_pitch_deg"] == pytest.approx(1.9, abs=1e-12)
    assert m["settled_h_cg_m"] == pytest.approx(1.2, abs=1e-12)
    expected_os = math.exp(-ZETA * math.pi / math.sqrt(1.0 - ZETA ** 2))
    assert m["overshoot"] == pytest.approx(expected_os, abs=peak_sampling_error() + 2 * settle_err)
    assert m["peak_strut_force_N"] == pytest.approx(A * (1 + expected_os), rel=peak_sampling_error())
    assert m["peak_tire_force_N"] == pytest.approx(1.01 * A * (1 + expected_os), rel=peak_sampling_error())
    # the crossings' error is at most 2 crossing_error on a period
    assert m["frequency_hz"] == pytest.approx(WD / (2 * math.pi), rel=2 * crossing_error() * WD / math.pi)
    assert m["settling_time_s"] == pytest.approx(exact_settling_time(), abs=DT)


def lobe_peak(k):
    """|x - A| / A at the k-th extreme, t_k = k pi / wd."""
    return math.exp(-SIGMA * k * math.pi / WD)


def test_settling_time_precondition_and_finer_sampling():
    """The band exit found from samples converges on the exact one as the sampling gets finer,
    provided the last excursion outside the band clearly exceeds it (checked here)."""
    ts = exact_settling_time()
    k = math.floor(ts * WD / math.pi)   # ts lies after extreme k, before the next zero
    assert ts < k * math.pi / WD + (0.5 * math.pi + PHI) / WD
    assert lobe_peak(k) - BAND > peak_sampling_error(DT) and lobe_peak(k + 1) < 0.9 * BAND
    for dt in (0.01, 0.002, 0.0005):
        t, x = step_response(dt)
        assert settling_time(t, x, A, BAND) == pytest.approx(ts, abs=dt)


def test_constant_signal():
    t = np.linspace(0.0, 10.0, 1001)
    c = np.full_like(t, 28500.0)
    m = response_metrics(t, c, c * 0, c * 0 + 1.2, c)
    assert m["settled_force_N"] == 28500.0
    assert m["overshoot"] == 0.0
    assert m["settling_time_s"] == 0.0          # never outside the band: the first sample
    assert m["frequency_hz"] == 0.0
    assert m["peak_strut_force_N"] == m["peak_tire_force_N"] == 28500.0


def test_zero_signal_is_finite():
    """A strut that never touches: no settled load, so no overshoot and no oscillation."""
    t = np.linspace(0.0, 5.0, 501)
    z = np.zeros_like(t)
    m = response_metrics(t, z, z, z + 3.0)
    assert m["overshoot"] == 0.0 and m["frequency_hz"] == 0.0 and m["settling_time_s"] == 0.0
    assert math.isnan(m["peak_tire_force_N"])   # no tire force given
    assert all(math.isfinite(v) for k, v in m.items() if k != "peak_tire_force_N")


def test_constant_with_noise_has_no_frequency():
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 10.0, 1001)
    noise = rng.normal(0.0, 1e-3 * 28500.0, t.size)   # 0.1 %, below the 1 % level floor
    x = 28500.0 + noise
    m = response_metrics(t, x, t * 0, t * 0)
    assert m["frequency_hz"] == 0.0
    assert m["settling_time_s"] == 0.0             # 0.1 % noise never leaves a 5 % band
    spread = float(np.max(noise) - np.min(noise))
    assert 0.0 < m["overshoot"] <= spread / m["settled_force_N"]


def test_noisy_step_response():
    rng = np.random.default_rng(3)
    t, x = step_response()
    noise = rng.normal(0.0, 2e-3 * A, t.size)
    worst = float(np.max(np.abs(noise)))
    m = response_metrics(t, x + noise, t * 0, t * 0)
    window = t >= 0.9 * T_END
    settle_err = abs(float(np.mean(noise[window]))) / A + math.exp(-SIGMA * 0.9 * T_END)
    expected_os = math.exp(-ZETA * math.pi / math.sqrt(1.0 - ZETA ** 2))
    assert m["overshoot"] == pytest.approx(expected_os, abs=peak_sampling_error() + worst / A + 2 * settle_err)
    # a crossing is counted only while the swing exceeds h on both sides, where the deviation's
    # slope is at least wd h; noise moves it by at most worst / (wd h)
    h = HYSTERESIS_FRACTION * A
    shift = worst / (WD * h) + crossing_error()
    assert m["frequency_hz"] == pytest.approx(WD / (2 * math.pi), rel=2 * shift * WD / math.pi)
    # the band exit moves by at most the noise over the deviation's slope there (plus one sample)
    ts = exact_settling_time()
    theta = WD * ts - PHI
    slope = A * WN / WD * math.exp(-SIGMA * ts) * abs(SIGMA * math.cos(theta) + WD * math.sin(theta))
    assert m["settling_time_s"] == pytest.approx(ts, abs=worst / slope + DT)


def test_undamped_sine_frequency_and_no_settling():
    f = 1.7
    t = np.arange(0.0, 20.0, DT)
    x = 1000.0 + 300.0 * np.sin(2 * math.pi * f * t)   # offset so the settled mean is not 1000
    # crossings at a level d off the centre line (the mean over 3.4 cycles, |d| < a / 10) are
    # interpolated within dt^2 w^2 |d| / (8 w sqrt(a^2 - d^2)) < dt^2 w / 8 each
    w = 2 * math.pi * f
    assert oscillation_frequency(t, x, float(np.mean(x[t >= 18.0]))) == pytest.approx(
        f, rel=2 * DT ** 2 * w / 8 * f)
    # always outside the 5 % band: the last exit is within a period of the end
    assert t[-1] - settling_time(t, x, 1000.0) < 1.0 / f


@pytest.mark.parametrize("args", [
    (np.arange(3.0), np.zeros(2), np.zeros(3), np.zeros(3)),      # lengths differ
    (np.array([0.0, 1.0, 1.0]), np.zeros(3), np.zeros(3), np.zeros(3)),  # time not increasing
    (np.arange(3.0), np.array([0.0, np.nan, 1.0]), np.zeros(3), np.zeros(3)),
    (np.arange(1.0), np.zeros(1), np.zeros(1), np.zeros(1)),      # one sample
])
def test_bad_signals_are_refused(args):
    with pytest.raises(ValueError):
        response_metrics(*args)


# --- the compiled metrics against the numpy expressions that define them -------------------------
# (sim_core.metrics computes them in compiled code, issue 17; these are the expressions its
# docstrings give, written with numpy as the module had them: the results must be the same bits)

def rule_settled_mean(t, x, settle_fraction=0.1):
    t_from = t[-1] - settle_fraction * (t[-1] - t[0])
    return float(np.mean(x[t >= t_from]))


def rule_overshoot(x, x_settled):
    scale = float(np.max(np.abs(x)))
    if abs(x_settled) <= 1e-9 * scale or scale == 0.0:
        return 0.0
    return float((np.max(x) - x_settled) / abs(x_settled))


def rule_settling_time(t, x, x_settled, band=0.05):
    dev = np.abs(x - x_settled)
    half_width = band * abs(x_settled)
    outside = np.flatnonzero(dev > half_width)
    if outside.size == 0:
        return float(t[0])
    i = int(outside[-1])
    if i == t.size - 1:
        return float(t[-1])
    frac = (dev[i] - half_width) / (dev[i] - dev[i + 1])
    return float(t[i] + frac * (t[i + 1] - t[i]))


def rule_zero_crossings(t, dev, h):
    side = np.where(dev >= h, 1, np.where(dev <= -h, -1, 0))
    beyond = np.flatnonzero(side)
    if beyond.size < 2:
        return np.zeros(0)
    swings = np.flatnonzero(side[beyond[1:]] != side[beyond[:-1]])
    out = np.empty(swings.size)
    for n, s in enumerate(swings):
        a, b = int(beyond[s]), int(beyond[s + 1])
        seg = dev[a:b + 1]
        change = np.flatnonzero((seg[1:] < 0.0) != (seg[:-1] < 0.0))
        j = a + int(change[-1])
        out[n] = t[j] + dev[j] / (dev[j] - dev[j + 1]) * (t[j + 1] - t[j])
    return out


def rule_frequency(t, x, x_settled):
    dev = x - x_settled
    biggest = float(np.max(np.abs(dev)))
    h = max(HYSTERESIS_FRACTION * biggest, 0.01 * abs(x_settled))
    if biggest == 0.0 or biggest < h:
        return 0.0
    tc = rule_zero_crossings(t, dev, h)
    if tc.size < 2:
        return 0.0
    period = 2.0 * (tc[1] - tc[0]) if tc.size == 2 else float(np.median(tc[2:] - tc[:-2]))
    return float(1.0 / period) if period > 0.0 else 0.0


def same_bits(a, b):
    return np.array_equal(np.asarray(a, dtype=float).view(np.int64), np.asarray(b, dtype=float).view(np.int64))


@st.composite
def signals(draw):
    """A time axis (increasing, steps of its own) and a signal: a damped ring-down about a level
    with noise, a constant, or plain random values, 2-2000 samples."""
    n = draw(st.integers(2, 2000))
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.001, 0.02, n)) + draw(st.floats(-5.0, 5.0))
    kind = draw(st.sampled_from(["ring", "constant", "random", "zero"]))
    level = draw(st.floats(-1e5, 1e5))
    if kind == "ring":
        x = level + draw(st.floats(1.0, 1e5)) * np.exp(-draw(st.floats(0.0, 3.0)) * (t - t[0])) \
            * np.cos(draw(st.floats(0.5, 40.0)) * t) + rng.normal(0.0, draw(st.floats(0.0, 100.0)), n)
    elif kind == "constant":
        x = np.full(n, level)
    elif kind == "random":
        x = rng.normal(level, draw(st.floats(1e-6, 1e5)), n)
    else:
        x = np.zeros(n)
    return t, x


@settings(max_examples=300, deadline=None)
@given(signals(), st.floats(0.0, 1.0), st.floats(0.0, 0.5))
# found by hypothesis in a CI run: a signal of negative zeros, whose numpy mean is 0.0 (numpy's sum
# starts from its identity 0.0), where the compiled sum gave -0.0
@example(sig=(np.array([0.01310227, 0.01922822]), np.array([-0.0, -0.0])), settle_fraction=0.0, band=0.0)
@example(sig=(np.linspace(0.0, 1.0, 300), np.full(300, -0.0)), settle_fraction=1.0, band=0.0)
def test_compiled_metrics_are_the_numpy_expressions_to_the_bit(sig, settle_fraction, band):
    from sim_core.metrics import overshoot, settled_mean, zero_crossings
    t, x = sig
    ss = settled_mean(t, x, settle_fraction)
    assert same_bits(ss, rule_settled_mean(t, x, settle_fraction))
    assert same_bits(overshoot(x, ss), rule_overshoot(x, ss))
    assert same_bits(settling_time(t, x, ss, band), rule_settling_time(t, x, ss, band))
    assert same_bits(oscillation_frequency(t, x, ss), rule_frequency(t, x, ss))
    for h in (0.0, 0.05 * float(np.max(np.abs(x - ss))), 1e-3):
        assert same_bits(zero_crossings(t, x - ss, h), rule_zero_crossings(t, x - ss, h))
    m = response_metrics(t, x, 0.5 * x, x + 1.0, tire_force_N=2.0 * x, settle_fraction=settle_fraction, band=band)
    f_ss = rule_settled_mean(t, x, settle_fraction)
    want = {"settled_pitch_deg": rule_settled_mean(t, 0.5 * x, settle_fraction),
            "settled_h_cg_m": rule_settled_mean(t, x + 1.0, settle_fraction),
            "settled_force_N": f_ss, "peak_strut_force_N": float(np.max(x)),
            "peak_tire_force_N": float(np.max(2.0 * x)), "overshoot": rule_overshoot(x, f_ss),
            "settling_time_s": rule_settling_time(t, x, f_ss, band), "frequency_hz": rule_frequency(t, x, f_ss)}
    assert list(m) == list(want)
    for name in want:
        assert same_bits(m[name], want[name]), name


def test_response_metrics_still_refuses_bad_signals():
    t = np.linspace(0.0, 1.0, 11)
    x = np.ones(11)
    with pytest.raises(ValueError, match="must increase"):
        response_metrics(t[::-1].copy(), x, x, x)
    bad = x.copy()
    bad[4] = np.nan
    with pytest.raises(ValueError, match="finite"):
        response_metrics(t, x, bad, x)
    with pytest.raises(ValueError, match="finite"):
        response_metrics(t, x, x, x, tire_force_N=np.where(t > 0.5, np.inf, 1.0))
    with pytest.raises(ValueError, match="at least two"):
        response_metrics(t[:1], x[:1], x[:1], x[:1])
    from sim_core.metrics import overshoot, settled_mean, zero_crossings
    with pytest.raises(ValueError, match="h must be"):
        zero_crossings(t, x, -1.0)
    # the compiled functions get arrays they can read whole: a clear error otherwise
    with pytest.raises(ValueError, match="10 values for 11 sample times"):
        settled_mean(t, x[:10])
    with pytest.raises(ValueError, match="at least one sample"):
        settled_mean(t[:0], x[:0])
    with pytest.raises(ValueError, match="at least one sample"):
        overshoot(np.zeros((2, 3)), 1.0)
    with pytest.raises(ValueError, match="finite"):
        overshoot(bad, 1.0)
    with pytest.raises(ValueError, match="12 values for 11"):
        settling_time(t, np.ones(12), 1.0)
    with pytest.raises(ValueError, match="sample times"):
        oscillation_frequency(t, x[:3], 1.0)
