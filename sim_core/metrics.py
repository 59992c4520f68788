"""Response metrics of a landing-gear run, for the Landing System Design aide (thesis VI.B4).

``response_metrics`` reduces the time histories a designer looks at (a strut's force, the pitch
angle and the CG height) to a handful of numbers that can be compared across a parameter sweep:
the settled (static) values, the peak loads, and how the strut force rings down, treated as the
step (or drop) response of a second-order system:

- **settled value** ``x_ss``: the mean over the last ``settle_fraction`` (10 %) of the run's time
  span. A run that is still moving at its end gives a mean about which it oscillates; make the
  run long enough for the response to die out if the settled values matter.
- **overshoot** ``(max(x) - x_ss) / |x_ss|``: the peak above the settled value, relative to it.
  For the unit step response of a second-order system with damping ratio zeta < 1 this is
  ``exp(-zeta pi / sqrt(1 - zeta^2))``. Defined only when there is a settled load: when
  ``|x_ss|`` is below ``LEVEL_EPS`` times the largest ``|x|`` (for example a strut that ends
  the run in the air) it is reported as 0.
- **settling time**: the last time the force is outside the band ``x_ss +- band |x_ss|`` (5 %),
  located by linear interpolation to the band edge between the last sample outside and the next
  sample inside, on the time axis of ``t_s`` (absolute simulation time, not time since an
  event). ``t_s[0]`` if the force never leaves the band; ``t_s[-1]`` if it is outside at the end.
- **frequency** of the force's oscillation about ``x_ss``: from its zero crossings. A crossing
  is counted only when the deviation ``x - x_ss`` swings from below ``-h`` to above ``+h`` or
  back (a Schmitt trigger, so noise and the last tiny wiggles do not count), and it is located at
  the deviation's sign change by linear interpolation. The period is the median time between
  every other crossing (a full cycle: unaffected by an offset of ``x_ss``, and the median ignores
  an odd interval such as an airborne bounce); with only two crossings it is twice the time
  between them. For a damped sine the zeros are exactly evenly spaced, so this gives its damped
  frequency ``omega_d / 2 pi``. 0.0 when there are fewer than two crossings (no oscillation).
  ``h = max(HYSTERESIS_FRACTION max|x - x_ss|, LEVEL_FLOOR |x_ss|)``.

Every value returned is a finite float (``peak_tire_force_N`` is NaN only when no tire force
is given), so the metrics can be written to CSV and JSON files as they are.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

# Fraction of the largest deviation a swing must exceed on both sides to count as a crossing
# (model choice: well above numerical noise, below the 3rd-4th peak of a zeta = 0.2 response).
HYSTERESIS_FRACTION = 0.05
# Swings smaller than this fraction of the settled level are no oscillation (a constant load
# with noise or rounding ripple on it has frequency 0).
LEVEL_FLOOR = 0.01
# A settled value smaller than this fraction of the signal's largest magnitude counts as zero.
LEVEL_EPS = 1e-9

METRIC_NAMES = ("settled_pitch_deg", "settled_h_cg_m", "settled_force_N", "peak_strut_force_N",
                "peak_tire_force_N", "overshoot", "settling_time_s", "frequency_hz")


# The metrics are computed by compiled code (issue 17: a 100-variant sweep spent about 40 ms in
# some 30 numpy calls per variant on 1500-sample signals). Each function does the same float
# operations in the same order as the numpy expression its docstring gives, so the results are
# the same to the bit (tests/test_metrics.py compares them with those expressions): sums are
# numpy's pairwise summation (``_pairwise_sum``), the rest is elementwise or exact (max, sort).

@njit(cache=True, nogil=True)
def _block_sum(a, lo, n):
    """numpy's sum of at most 128 values ``a[lo:lo + n]``: one by one from -0.0 below 8, else
    in 8 interleaved accumulators and the rest one by one."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, nogil=True)
def _pairwise_sum(a, lo, n):
    """``np.add.reduce(a[lo:lo + n])`` of a float64 array, with numpy's additions in numpy's
    order: its pairwise summation, a run longer than 128 the sum of its two halves (the first
    a multiple of 8 long), each summed the same way, added to the reduction's start, its identity
    0.0 (so that a sum of negative zeros is 0.0, as numpy's: hypothesis found a settled mean of
    [-0.0, -0.0] whose sign differed). Written with a stack of its own, not as a recursive
    function (numba's cache cannot load a recursive one)."""
    if n <= 128:
        return 0.0 + _block_sum(a, lo, n)
    # frames (start, length, next child to visit); values of the children summed so far
    f_lo = np.empty(64, dtype=np.int64)
    f_n = np.empty(64, dtype=np.int64)
    f_state = np.empty(64, dtype=np.int64)
    vals = np.empty(64)
    sp = 0
    nv = 0
    f_lo[0], f_n[0], f_state[0] = lo, n, 0
    sp = 1
    while sp > 0:
        top = sp - 1
        m = f_n[top]
        if m <= 128:
            vals[nv] = _block_sum(a, f_lo[top], m)
            nv += 1
            sp -= 1
            continue
        half = m // 2
        half -= half % 8
        if f_state[top] == 0:        # the first half
            f_state[top] = 1
            f_lo[sp], f_n[sp], f_state[sp] = f_lo[top], half, 0
            sp += 1
        elif f_state[top] == 1:      # then the second
            f_state[top] = 2
            f_lo[sp], f_n[sp], f_state[sp] = f_lo[top] + half, m - half, 0
            sp += 1
        else:                        # both done: their sum
            vals[nv - 2] = vals[nv - 2] + vals[nv - 1]
            nv -= 1
            sp -= 1
    return 0.0 + vals[0]


@njit(cache=True, nogil=True)
def _settled_mean(t, x, settle_fraction):
    t_from = t[-1] - settle_fraction * (t[-1] - t[0])
    sel = np.empty(x.size)
    n = 0
    for i in range(x.size):
        if t[i] >= t_from:
            sel[n] = x[i]
            n += 1
    if n == 0:
        return np.nan
    return _pairwise_sum(sel, 0, n) / n


def _signal(what: str, x, t=None) -> np.ndarray:
    """``x`` as a contiguous float array, checked as the compiled code needs it: one dimension,
    at least one value, finite, and as long as ``t`` when given (a clear error, not a read
    outside the array)."""
    a = np.ascontiguousarray(x, dtype=float)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{what}: needs a 1-d signal with at least one sample, got shape {a.shape}")
    if t is not None and a.shape != t.shape:
        raise ValueError(f"{what}: {a.size} values for {t.size} sample times")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: the signal must be finite")
    return a


def settled_mean(t_s: np.ndarray, x: np.ndarray, settle_fraction: float = 0.1) -> float:
    """Mean of ``x`` over the samples in the last ``settle_fraction`` of the time span:
    ``np.mean(x[t >= t[-1] - settle_fraction * (t[-1] - t[0])])``."""
    t = _signal("settled_mean", t_s)
    return float(_settled_mean(t, _signal("settled_mean", x, t), float(settle_fraction)))


@njit(cache=True, nogil=True)
def _overshoot(x, x_settled):
    scale = 0.0
    top = -np.inf
    for v in x:
        scale = max(scale, abs(v))
        top = max(top, v)
    if abs(x_settled) <= LEVEL_EPS * scale or scale == 0.0:
        return 0.0
    return (top - x_settled) / abs(x_settled)


def overshoot(x: np.ndarray, x_settled: float) -> float:
    """``(max(x) - x_settled) / |x_settled|``; 0 when there is no settled level (see module)."""
    return float(_overshoot(_signal("overshoot", x), float(x_settled)))


@njit(cache=True, nogil=True)
def _settling_time(t, x, x_settled, band):
    half_width = band * abs(x_settled)
    i = x.size - 1
    while i >= 0 and not abs(x[i] - x_settled) > half_width:
        i -= 1
    if i < 0:
        return t[0]
    if i == t.size - 1:
        return t[-1]
    # dev[i] > half_width >= dev[i + 1]: the band edge lies between samples i and i + 1
    d0, d1 = abs(x[i] - x_settled), abs(x[i + 1] - x_settled)
    frac = (d0 - half_width) / (d0 - d1)
    return t[i] + frac * (t[i + 1] - t[i])


def settling_time(t_s: np.ndarray, x: np.ndarray, x_settled: float, band: float = 0.05) -> float:
    """Last time ``x`` is outside ``x_settled +- band |x_settled|`` (interpolated; see module)."""
    t = _signal("settling_time", t_s)
    return float(_settling_time(t, _signal("settling_time", x, t), float(x_settled), float(band)))


@njit(cache=True, nogil=True)
def _zero_crossings(t, dev, h):
    out = np.empty(dev.size)
    n_out = 0
    last_side = 0     # the side of the last sample beyond +-h (0: none yet), and its index
    last = -1
    for i in range(dev.size):
        d = dev[i]
        side = 1 if d >= h else (-1 if d <= -h else 0)
        if side == 0:
            continue
        if last_side != 0 and side != last_side:
            # the swing from sample ``last`` to ``i``: its last sign change
            j = i - 1
            while j > last and (dev[j] < 0.0) == (dev[j + 1] < 0.0):
                j -= 1
            out[n_out] = t[j] + dev[j] / (dev[j] - dev[j + 1]) * (t[j + 1] - t[j])
            n_out += 1
        last_side = side
        last = i
    return out[:n_out]


def zero_crossings(t_s: np.ndarray, dev: np.ndarray, h: float) -> np.ndarray:
    """Times where ``dev`` swings through zero from beyond ``-h`` to beyond ``+h`` or back,
    each located at the last sign change of the swing by linear interpolation (``h`` >= 0)."""
    if not h >= 0.0:
        raise ValueError(f"zero_crossings: h must be >= 0, got {h!r}")
    t = _signal("zero_crossings", t_s)
    return _zero_crossings(t, _signal("zero_crossings", dev, t), float(h))


@njit(cache=True, nogil=True)
def _oscillation_frequency(t, x, x_settled):
    dev = np.empty(x.size)
    biggest = 0.0
    for i in range(x.size):
        dev[i] = x[i] - x_settled
        biggest = max(biggest, abs(dev[i]))
    h = max(HYSTERESIS_FRACTION * biggest, LEVEL_FLOOR * abs(x_settled))
    if biggest == 0.0 or biggest < h:
        return 0.0
    tc = _zero_crossings(t, dev, h)
    if tc.size < 2:
        return 0.0
    if tc.size == 2:
        period = 2.0 * (tc[1] - tc[0])
    else:   # np.median of the full cycles: the middle one, or the mean of the middle two
        cycles = np.sort(tc[2:] - tc[:-2])
        m = cycles.size
        period = cycles[m // 2] if m % 2 == 1 else (cycles[m // 2 - 1] + cycles[m // 2]) / 2.0
    return 1.0 / period if period > 0.0 else 0.0


def oscillation_frequency(t_s: np.ndarray, x: np.ndarray, x_settled: float) -> float:
    """Dominant frequency [Hz] of ``x`` about ``x_settled`` from its zero crossings (module)."""
    t = _signal("oscillation_frequency", t_s)
    return float(_oscillation_frequency(t, _signal("oscillation_frequency", x, t), float(x_settled)))


@njit(cache=True, nogil=True)
def _checks(t, signals):
    """0 if ``t`` increases and every value of ``t`` and ``signals`` (rows) is finite; 1 if
    ``t`` does not increase, 2 if a value is not finite (the first found, in that order)."""
    for i in range(t.size - 1):
        if not t[i + 1] - t[i] > 0.0:
            return 1
    for i in range(t.size):
        if not np.isfinite(t[i]):
            return 2
    for r in range(signals.shape[0]):
        for i in range(signals.shape[1]):
            if not np.isfinite(signals[r, i]):
                return 2
    return 0


@njit(cache=True, nogil=True)
def _response(t, f, pitch, h, settle_fraction, band):
    f_ss = _settled_mean(t, f, settle_fraction)
    return (_settled_mean(t, pitch, settle_fraction), _settled_mean(t, h, settle_fraction), f_ss, f.max(),
            _overshoot(f, f_ss), _settling_time(t, f, f_ss, band), _oscillation_frequency(t, f, f_ss))


def response_metrics(t_s, force_N, pitch_deg, h_cg_m, tire_force_N=None, *,
                     settle_fraction: float = 0.1, band: float = 0.05) -> dict[str, float]:
    """Metrics of one run (definitions in the module docstring).

    Parameters
    ----------
    t_s : sample times [s], increasing (at least two samples)
    force_N : the strut force whose response is measured [N], positive in compression
    pitch_deg, h_cg_m : pitch angle [deg] and CG height above the runway [m]
    tire_force_N : the same strut's tire force [N], optional
    settle_fraction : the trailing fraction of the time span that defines the settled values
    band : half-width of the settling band, relative to the settled force

    Returns
    -------
    dict with ``settled_pitch_deg``, ``settled_h_cg_m``, ``settled_force_N``,
    ``peak_strut_force_N`` (largest sampled force), ``peak_tire_force_N`` (largest sampled tire
    force, NaN if none given), ``overshoot`` [-], ``settling_time_s`` and ``frequency_hz``.
    """
    t = np.asarray(t_s, dtype=float)
    f = np.asarray(force_N, dtype=float)
    signals = [f, np.asarray(pitch_deg, dtype=float), np.asarray(h_cg_m, dtype=float)]
    if tire_force_N is not None:
        signals.append(np.asarray(tire_force_N, dtype=float))
    if t.ndim != 1 or t.size < 2:
        raise ValueError("response_metrics needs at least two samples")
    if any(s.shape != t.shape for s in signals):
        raise ValueError("response_metrics: every signal must have one value per sample time")
    t = np.ascontiguousarray(t)
    rows = np.stack(signals)
    problem = _checks(t, rows)
    if problem == 1:
        raise ValueError("response_metrics: sample times must increase")
    if problem == 2:
        raise ValueError("response_metrics: the signals must be finite")
    pitch_ss, h_ss, f_ss, peak, over, settle, freq = _response(t, rows[0], rows[1], rows[2],
                                                               float(settle_fraction), float(band))
    return {"settled_pitch_deg": float(pitch_ss), "settled_h_cg_m": float(h_ss), "settled_force_N": float(f_ss),
            "peak_strut_force_N": float(peak),
            "peak_tire_force_N": float(np.max(rows[3])) if tire_force_N is not None else math.nan,
            "overshoot": float(over), "settling_time_s": float(settle), "frequency_hz": float(freq)}
