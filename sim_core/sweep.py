"""Parameter sweeps for the Landing System Design aide (thesis VI.B4): one scenario, one or more
parameters scaled together by a list of factors, one run ("variant") per factor, and a table of
response metrics (``sim_core.metrics``) to compare them.

``run_sweep(scenario_path, params, factors, out_dir)`` writes

- ``DIR/<variant>/``: the headless runner's files (shared/DESIGN.md): ``telemetry.csv``,
  ``events.jsonl``, ``summary.json`` (the runner's keys plus ``variant``, ``factor``,
  ``params``, ``strut``, ``metrics`` and ``path``), and what a replay needs (``scenario.toml``,
  ``aircraft.toml`` with the variant's values, ``record.json``, ``inputs.jsonl``);
- ``DIR/metrics.csv``: one row per variant: ``variant``, ``factor``, ``strut`` (the measured
  one), each swept key's value, then ``sim_core.metrics``' ``settled_pitch_deg``,
  ``settled_h_cg_m``, ``settled_force_N``, ``peak_strut_force_N``, ``peak_tire_force_N``,
  ``overshoot``, ``settling_time_s``, ``frequency_hz`` and ``settled_stroke_m`` (the strut's
  settled compression below its unloaded length); every value a finite number;
- ``DIR/sweep.json``: what was swept, how, and how long it took.

With ``metrics_only`` (``--metrics-only``) only ``metrics.csv`` and ``sweep.json`` are written: no
variant folders, no telemetry text (the metrics come from the same telemetry rows, kept in
memory), so a large sweep costs its physics, not its files.

Variants are named ``f<factor>`` (``f0.75``, ``f1``, ``f1.25``). Each factor multiplies every
given parameter's base value (its value in the scenario with ``sets`` applied), so two keys
(``aircraft.gear.left.k_oleo_N_per_m`` and ``...right...``) sweep the two mains as one. Every
variant is loaded as ``load_scenario`` loads a file (from the file's table and its aircraft
file's, each read once) and validated as usual.

How the variants run
--------------------
*Batch path*: scenarios with no failures, thresholds, control schedule or autopilot depend on
nothing but the kernel, so all variants run together through ``run_batch`` (one aircraft per
row, all cores: ``sliced.run_batch_sliced``, its blocks shared among the cores a slice of time
at a time, with ``run_batch``'s results). The loop reproduces ``runner.run_scenario`` /
``Simulation.advance`` call for call: the same one-second chunks (a metrics-only sweep, with no telemetry text to write as it
goes, launches up to ``METRICS_ONLY_CHUNK_S`` seconds at a time: ``launch_seconds``; the same
results); a weight-on-wheels or structure-contact change, where the
one-aircraft kernel stops (STOP_WOW / STOP_STRUCT) so that ``Simulation.handle_stop`` updates
the flags and emits the events, is kept in the kernel's event buffer (step, new flags, state)
and stepped past, and after the launch each variant's own ``Simulation`` handles those events in
order (``Simulation.replay_contact_event``): the same events from the same states, the same
steps taken from the same flags. A variant whose buffer fills up (``EVENT_BUFFER`` events a
second of a chunk), or on a flooded runway (a touchdown there changes the state), stops at the event as
before and the batch is relaunched. The runner looks for a runway excursion every 0.1 s on the
ground and the batch does not: a variant whose centre comes near a runway edge or end
(``NEAR_EDGE_M``, checked at every recorded row) leaves the batch and is run afresh on the
simulation path (``sweep.json``'s ``near_edge_variants``), so its excursion events are the
runner's. Every variant has a ``Simulation`` whose state vector and
peaks are views into the batch arrays, the telemetry table is built from exactly the rows each
kernel call recorded (as ``RunRecorder.add_rows`` does) and the closing row and summary as
``RecordedRun.close`` does, so a variant's files are byte-identical to
``python -m sim_core run`` of its scenario (only ``summary.json``'s ``wall_s`` and
``physics_wall_s`` differ: there they are the variant's share, by steps, of the batch's times).

*Simulation path*: anything else (failures, thresholds, a schedule, the autopilot) runs each
variant through ``run_scenario`` in turn; same outputs.

Telemetry text is written chunk by chunk while the batch runs (memory stays bounded), with a
compiled ``%.10g`` formatter that gives the same bytes as ``telemetry.csv_text`` (checked against
it on every sweep; the formatter steps aside for ``csv_text`` if they ever differ), because
``numpy.savetxt`` costs about as much as the physics itself.

Metrics are those of one strut: the "main" (the first non-steerable strut) unless ``strut``
names another. ``peak_strut_force_N`` and ``peak_tire_force_N`` are that strut's largest
recorded oleo and tire forces (the telemetry rows); ``summary.json`` keeps the runner's
per-step maxima of every strut (``max_force_N``, ``max_tire_force_N``).
"""
from __future__ import annotations

import functools
import json
import math
import shutil
import time
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from numba import get_num_threads, njit, prange

from . import telemetry
from .conditions import RUNWAY_LENGTH_M, RUNWAY_WIDTH_M
from .config import ConfigError, read_toml
from .metrics import METRIC_NAMES, response_metrics, settled_mean
from .physics import layout as ix
from .physics.kernel import BLOCK_LANE_COST, record_width
from .physics.rotations import euler_from_quat
from .sliced import run_batch_sliced
from .recorder import json_safe
from .runner import closing_rows, run_in_memory, run_scenario, save_run_inputs, summarize
from .scenario import Scenario, resolve_scenario_path, scenario_from_dict
from .simulation import Simulation

# Contact events per variant that the batch kernel keeps and steps past in one launch (a drop
# test has a few per second; a variant stops at the next one when its buffer is full).
EVENT_BUFFER = 16

# A metrics-only sweep writes no telemetry text chunk by chunk, so its launches may be longer than
# the runner's one second: up to this many seconds (EVENT_BUFFER events per second of it), as long
# as one launch's record rows of all variants fit in METRICS_ONLY_ROWS_BYTES. Fewer launches, fewer
# passes of the Python per launch (issue 17); the results are the same (the kernel's do not depend
# on where a launch starts, and the metrics' columns are elementwise).
METRICS_ONLY_CHUNK_S = 5
METRICS_ONLY_ROWS_BYTES = 64 * 2 ** 20

# The headless runner looks for a runway excursion every 0.1 s on the ground (Simulation.advance);
# the batch does not. A variant whose centre comes within this distance of a runway edge or end
# (plus what it could travel between two recorded rows: twice its speed, and
# NEAR_EDGE_ACCEL_MPS2, times the interval) is taken out of the batch and run as the runner runs
# it, so that its excursion events are the runner's.
NEAR_EDGE_M = 2.0
NEAR_EDGE_ACCEL_MPS2 = 50.0

# Columns of metrics.csv after the variant, factor, strut and the swept parameters' values.
METRIC_COLUMNS = METRIC_NAMES + ("settled_stroke_m",)


@dataclass
class Variant:
    """One run of the sweep: its name, factor, the swept values and the loaded scenario."""
    name: str
    factor: float
    values: dict[str, int | float]
    scenario: Scenario | None
    dir: Path
    sim: Simulation | None = None
    summary: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)


# --- the sweep's definition ----------------------------------------------------------------------
def parse_factors(text: str) -> list[float]:
    """``"0.75,1,1.25"`` -> [0.75, 1.0, 1.25]; ``ConfigError`` for anything else."""
    hint = "must be a comma-separated list of numbers > 0, for example 0.75,1,1.25"
    items = [s.strip() for s in str(text).split(",")]
    if not any(items):
        raise ConfigError("--factors", "factors", text, "is empty: " + hint)
    out = []
    for s in items:
        try:
            out.append(float(s))
        except ValueError:
            raise ConfigError("--factors", "factors", text, f"{s!r} is not a number: " + hint) from None
    check_factors(out)
    return out


def check_factors(factors: Sequence[float]) -> None:
    if len(factors) == 0:
        raise ConfigError("--factors", "factors", [], "is empty: give at least one factor")
    seen = set()
    for f in factors:
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f) or f <= 0.0:
            raise ConfigError("--factors", "factor", f, "must be a finite number > 0")
        if float(f) in seen:
            raise ConfigError("--factors", "factor", f, "is given twice")
        seen.add(float(f))


def variant_names(factors: Sequence[float]) -> list[str]:
    """``f<factor>`` with as many significant digits as it takes to tell them apart."""
    for digits in range(6, 18):
        names = [f"f{f:.{digits}g}" for f in factors]
        if len(set(names)) == len(names):
            return names
    raise AssertionError("distinct floats always differ in 17 significant digits")


def _lookup(tree: Any, parts: list[str]) -> tuple[bool, Any]:
    """Value at a dotted path in nested dicts (the resolved TOML) or parameter dataclasses."""
    node = tree
    for part in parts:
        if node is None:   # an optional table left out (``initial``): the key exists, unset
            return True, None
        if isinstance(node, dict):
            if part not in node:
                return False, None
            node = node[part]
        elif isinstance(node, tuple) and node and all(hasattr(s, "name") for s in node):
            match = [s for s in node if s.name == part]   # the struts, by name
            if not match:
                return False, None
            node = match[0]
        elif is_dataclass(node) and part in {f.name for f in fields(node)}:
            node = getattr(node, part)
        else:
            return False, None
    return True, node


def base_value(scen: Scenario, key: str) -> int | float:
    """The number a sweep scales: ``key``'s value in the resolved scenario (or aircraft, for
    ``aircraft.*``), falling back to the loaded default when the file leaves it out."""
    is_aircraft = key.startswith("aircraft.")
    parts = key.split(".")[1:] if is_aircraft else key.split(".")
    raw = scen.aircraft_raw if is_aircraft else scen.raw
    obj = scen.aircraft if is_aircraft else scen
    file = scen.aircraft.source if is_aircraft else scen.source
    found, value = _lookup(raw, parts)
    if not found:
        found, value = _lookup(obj, parts)
    if not found or not parts or not all(parts):
        raise ConfigError(file, key, None, "unknown key: not a value of the scenario or its aircraft")
    if value is None:
        raise ConfigError(file, key, None, "has no value to scale (give it one with --set)")
    if isinstance(value, (list, tuple)):
        raise ConfigError(file, key, value, "is a list; a sweep scales one number at a time")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(file, key, value, "is not a number; only numeric values can be swept")
    if value == 0:
        raise ConfigError(file, key, value, "is zero: scaling changes nothing (give it a value with --set)")
    return value


def scaled(base: int | float, factor: float) -> int | float:
    """``base * factor``, kept a whole number when the base is one and the product is whole
    (so that the factor-1 variant's resolved scenario files equal the plain run's)."""
    value = base * float(factor)
    if isinstance(base, int) and value.is_integer():
        return int(value)
    return value


def _loader(scenario: str | Path | Scenario):
    """``sets -> Scenario`` for a scenario file, or for a scenario already in memory (the
    designer's: rebuilt from its tables and its aircraft's, no file written)."""
    if isinstance(scenario, Scenario):
        return lambda sets: scenario_from_dict(scenario.raw, scenario.source or None, list(sets),
                                               aircraft_dict=scenario.aircraft_raw)
    # the file read once (``load_scenario``'s steps: its path resolved, then its table read),
    # and its aircraft's file once; every variant starts from copies of their tables
    # (``scenario_from_dict`` copies them)
    path = resolve_scenario_path(scenario)
    raw = read_toml(path)
    aircraft_files: dict = {}
    return lambda sets: scenario_from_dict(raw, path, list(sets), aircraft_files=aircraft_files)


def make_variants(scenario_path: str | Path | Scenario, params: Sequence[str], factors: Sequence[float],
                  out_dir: str | Path, sets: Sequence[tuple[str, Any]] = ()) -> list[Variant]:
    """Load one validated scenario per factor (``ConfigError`` names the variant and field).
    ``scenario_path``: a scenario file, or a ``Scenario`` in memory."""
    load = _loader(scenario_path)
    if not params:
        raise ConfigError("--param", "param", None, "give at least one parameter to sweep")
    check_factors(factors)
    if len(set(params)) != len(params):
        raise ConfigError("--param", "param", list(params), "names a parameter twice")
    sets = list(sets)
    base = load(sets)
    bases = {key: base_value(base, key) for key in params}
    out = Path(out_dir)
    variants = []
    for name, factor in zip(variant_names(factors), factors):
        values = {key: scaled(bases[key], factor) for key in params}
        v = Variant(name, float(factor), values, None, out / name)
        try:
            v.scenario = load(sets + list(values.items()))
        except ConfigError as exc:
            raise _variant_error(v, exc) from None
        variants.append(v)
    return variants


def simulation_reason(scen: Scenario) -> str | None:
    """Why a scenario needs ``Simulation`` rather than the pure batch, or None."""
    if scen.failures:
        return "failures"
    if any(getattr(scen.thresholds, f.name) is not None for f in fields(scen.thresholds)):
        return "thresholds"
    if scen.schedule:
        return "control schedule"
    if scen.controls.autopilot:
        return "autopilot"
    if scen.environment.unsteady:
        return "turbulence or gust"
    return None


def measured_strut(scen: Scenario, strut: str | None) -> str:
    """The strut whose response is measured: ``strut``, or the first non-steerable one."""
    gear = scen.aircraft.gear
    if not gear:
        raise ConfigError(scen.aircraft.source, "gear", None,
                          "the aircraft has no struts: a sweep measures a strut's response")
    if strut is None:
        mains = [s.name for s in gear if not s.steerable]
        return mains[0] if mains else gear[0].name
    if strut not in scen.aircraft.strut_names:
        raise ConfigError("--strut", "strut", strut,
                          "no such strut (struts: " + ", ".join(scen.aircraft.strut_names) + ")")
    return strut


# --- telemetry text: a compiled %.10g ---------------------------------------------------------------
_POW10 = np.array([10.0 ** k for k in range(23)])   # 1e0 .. 1e22: every one an exact double
_CELL_BYTES = 24          # '%.10g' text is at most 17 characters ('-1.234567891e-100')
_SIG_DIGITS = 10          # the %.10g of telemetry.csv_text
# The scaled value a * 10**k below carries at most two rounding errors, < 3e-6 absolute at
# 1e10; a fraction this close to one half is left to Python's exactly rounded formatting.
_TIE_MARGIN = 1e-4


@njit(cache=True, nogil=True)
def _scale(a, k):
    """``a * 10**k`` with at most two correctly rounded operations by exact powers of ten,
    or -1.0 when ``|k| > 44`` (then Python formats the number)."""
    if 0 <= k <= 22:
        return a * _POW10[k]
    if 22 < k <= 44:
        return (a * _POW10[22]) * _POW10[k - 22]
    if -22 <= k < 0:
        return a / _POW10[-k]
    if -44 <= k < -22:
        return (a / _POW10[22]) / _POW10[-k - 22]
    return -1.0


@njit(cache=True, nogil=True)
def _put_digits(out, pos, N, n, point):
    """Write the ``n`` decimal digits of ``N`` at ``out[pos:]``, with a '.' after the first
    ``point`` of them when ``0 < point < n``; returns the position after them."""
    end = pos + n + (1 if 0 < point < n else 0)
    at = end
    ten = np.uint64(10)
    for i in range(n - 1, -1, -1):
        at -= 1
        out[at] = np.uint8(48 + N % ten)
        N //= ten
        if i == point and 0 < point < n:
            at -= 1
            out[at] = 46  # '.'
    return end


@njit(cache=True, nogil=True)
def _format_g10(v, out, o):
    """Write ``'%.10g' % v`` into ``out[o:]`` (uint8) and return its length, or -1 when the
    rounding is too close to call in double arithmetic (Python then formats ``v``).

    The 10 significant digits N (1e9 <= N < 1e10) and the exponent X of the first digit follow
    from v * 10**(9 - X) rounded to an integer; then %g's rules: fixed notation when
    -4 <= X < 10, else d.ddde+XX, trailing zeros and a bare point removed."""
    if v != v:
        out[o], out[o + 1], out[o + 2] = 110, 97, 110   # 'nan'
        return 3
    pos = o
    if v < 0.0 or (v == 0.0 and math.copysign(1.0, v) < 0.0):
        out[pos] = 45  # '-'
        pos += 1
    a = abs(v)
    if a == math.inf:
        out[pos], out[pos + 1], out[pos + 2] = 105, 110, 102   # 'inf'
        return pos + 3 - o
    if a == 0.0:
        out[pos] = 48
        return pos + 1 - o
    X = int(math.floor(math.log10(a)))
    s = -1.0
    for _attempt in range(3):            # log10 may be one off near a power of ten
        s = _scale(a, 9 - X)
        if s < 0.0:
            return -1
        if s >= 1e10:
            X += 1
        elif s < 1e9:
            X -= 1
        else:
            break
    if not (1e9 <= s < 1e10):
        return -1
    whole = math.floor(s)
    frac = s - whole
    if abs(frac - 0.5) < _TIE_MARGIN:
        return -1
    N = np.uint64(whole) + np.uint64(1 if frac > 0.5 else 0)
    if N == np.uint64(10 ** _SIG_DIGITS):
        N = np.uint64(10 ** (_SIG_DIGITS - 1))
        X += 1
    n_sig = _SIG_DIGITS                  # significant digits once trailing zeros are dropped
    ten = np.uint64(10)
    while n_sig > 1 and N % ten == 0:
        N //= ten
        n_sig -= 1
    if 0 <= X < _SIG_DIGITS:             # fixed notation, X + 1 digits before the point
        if n_sig <= X:                   # a whole number ending in zeros
            pos = _put_digits(out, pos, N, n_sig, 0)
            for _i in range(X + 1 - n_sig):
                out[pos] = 48
                pos += 1
            return pos - o
        return _put_digits(out, pos, N, n_sig, X + 1) - o
    if -4 <= X < 0:                      # fixed notation, 0.000ddd
        out[pos], out[pos + 1] = 48, 46  # '0.'
        pos += 2
        for _i in range(-X - 1):
            out[pos] = 48
            pos += 1
        return _put_digits(out, pos, N, n_sig, 0) - o
    pos = _put_digits(out, pos, N, n_sig, 1)   # exponential notation, d.ddde+XX
    out[pos] = 101  # 'e'
    out[pos + 1] = 45 if X < 0 else 43
    pos += 2
    e = abs(X)
    if e >= 100:
        out[pos] = 48 + e // 100
        pos += 1
    out[pos] = 48 + (e // 10) % 10
    out[pos + 1] = 48 + e % 10
    return pos + 2 - o


@njit(cache=True, nogil=True, parallel=True)
def _format_cells(tab, cells, lens):
    """Format every value of ``tab`` (n x m) into ``cells`` (flat, _CELL_BYTES per value,
    row-major); -1 in ``lens`` (n x m) marks a value left to Python. Rows in parallel."""
    n, m = tab.shape
    for i in prange(n):
        for j in range(m):
            lens[i, j] = _format_g10(tab[i, j], cells, (i * m + j) * _CELL_BYTES)


@njit(cache=True, nogil=True, parallel=True)
def _join_cells(cells, lens, row_start):
    """The cells of each row joined by ',' and ended by '\\n' (as ``numpy.savetxt`` writes
    them), row i starting at byte ``row_start[i]``. Rows in parallel."""
    n, m = lens.shape
    buf = np.empty(row_start[n], np.uint8)
    for i in prange(n):
        pos = row_start[i]
        for j in range(m):
            o = (i * m + j) * _CELL_BYTES
            for c in range(lens[i, j]):
                buf[pos] = cells[o + c]
                pos += 1
            buf[pos] = 44 if j < m - 1 else 10
            pos += 1
    return buf


def fast_csv_bytes(tab: np.ndarray) -> bytes:
    """``telemetry.csv_text(tab)`` as bytes, about 10x faster (the few values too close to a
    rounding tie go to Python)."""
    return fast_csv_blocks([tab])[0]


def fast_csv_blocks(tabs: list[np.ndarray], scratch: np.ndarray | None = None) -> list[bytes]:
    """``fast_csv_bytes`` of several tables with the same columns, formatted in one parallel
    pass (starting the threads costs more than formatting a hundred rows). ``scratch``: a uint8
    buffer to format into, reused if it is large enough (fresh memory costs page faults)."""
    tab = np.ascontiguousarray(np.concatenate(tabs), dtype=np.float64)
    n, m = tab.shape
    need = n * m * _CELL_BYTES
    cells = scratch[:need] if scratch is not None and scratch.size >= need else np.empty(need, np.uint8)
    lens = np.empty((n, m), np.int64)
    _format_cells(tab, cells, lens)
    for i, j in zip(*np.nonzero(lens < 0)):
        text = ("%.10g" % tab[i, j]).encode("ascii")
        o = (i * m + j) * _CELL_BYTES
        cells[o:o + len(text)] = np.frombuffer(text, np.uint8)
        lens[i, j] = len(text)
    row_start = np.zeros(n + 1, np.int64)          # byte offset of each row in the text
    np.cumsum(lens.sum(axis=1) + m, out=row_start[1:])
    text = _join_cells(cells, lens, row_start)
    ends = np.cumsum([t.shape[0] for t in tabs])
    return [text[row_start[e - t.shape[0]]:row_start[e]].tobytes() for t, e in zip(tabs, ends)]


class CsvFormatter:
    """Telemetry rows to CSV bytes: ``fast_csv_bytes`` once it has matched ``telemetry.csv_text``
    on the first rows it sees, else ``telemetry.csv_text`` itself."""

    def __init__(self) -> None:
        self.fast: bool | None = None   # undecided until the first rows
        self._scratch = np.empty(0, np.uint8)

    def __call__(self, tabs: list[np.ndarray]) -> list[bytes]:
        """The CSV text of each table."""
        if self.fast is None:
            probe = np.concatenate(tabs)[:16]
            if probe.shape[0]:
                self.fast = fast_csv_bytes(probe) == telemetry.csv_text(probe).encode("ascii")
        if self.fast:
            need = sum(t.size for t in tabs) * _CELL_BYTES
            if self._scratch.size < need:
                self._scratch = np.empty(need, np.uint8)
            return fast_csv_blocks(tabs, self._scratch)
        return [telemetry.csv_text(t).encode("ascii") for t in tabs]


# --- the batch path -------------------------------------------------------------------------------
class _VariantRecorder:
    """The runner's recording of one variant: ``RunRecorder.add_rows`` (the telemetry table of
    each kernel call's rows, never a non-finite row), its text appended to ``telemetry.csv`` once
    per chunk, and the columns the metrics need kept in memory."""

    def __init__(self, v: Variant, strut: str, every: int, files: bool = True):
        self.sim = v.sim
        self.elev = v.scenario.environment.runway_elevation_m
        self.columns = telemetry.columns(self.sim.strut_names)
        self.files = files
        self.path = v.dir / "telemetry.csv"
        if files:
            v.dir.mkdir(parents=True, exist_ok=True)
            save_run_inputs(v.scenario, v.dir)
            (v.dir / "record.json").write_text(json.dumps({"record_every": every}) + "\n")
            (v.dir / "inputs.jsonl").write_text("")
            self.path.write_text(",".join(self.columns) + "\n")
        self._pending: list[np.ndarray] = []
        self.metric_names = _metric_sources(strut)
        self._metric_idx = [self.columns.index(c) for c in self.metric_names]
        self._metric_parts: list[np.ndarray] = []
        self._last: np.ndarray | None = None
        self._last_raw: tuple[np.ndarray, Any] | None = None   # (row, mask) of a last row not yet tabled

    def add_rows(self, rows: np.ndarray, failed_mask) -> None:
        """``rows``: one kernel call's record rows."""
        self.add_table(telemetry.table(rows, self.sim.strut_names, failed_mask, self.elev))

    def add_metric_rows(self, metric_cols: np.ndarray, last_row: np.ndarray, failed_mask: np.ndarray) -> None:
        """With no files written: ``add_rows`` of one kernel call's rows as only their metrics'
        columns ``metric_cols`` (``_scan_rows``: the same values), for rows whose every
        value is below ``FINITE_TABLE_BOUND`` (so no telemetry row would be dropped as
        non-finite). ``last_row`` is the call's last record row (1 x width) and ``failed_mask``
        its failures; they are tabled only if asked for (``last_row``). The arrays are kept, not
        copied: the caller gives arrays that nothing writes to afterwards."""
        assert not self.files and metric_cols.shape[1] == len(self.metric_names)
        self._metric_parts.append(metric_cols)
        self._last_raw = (last_row, failed_mask)

    def add_table(self, tab: np.ndarray) -> None:
        """``add_rows`` of rows already turned into telemetry rows (``telemetry.table``)."""
        if not np.all(np.isfinite(tab)):
            good = np.all(np.isfinite(tab), axis=1)
            tab = tab[: int(np.argmin(good))] if not good.all() else tab
        if tab.shape[0] == 0:
            return
        if self.files:
            self._pending.append(tab)
        self._metric_parts.append(tab[:, self._metric_idx])
        self._last = tab[-1]
        self._last_raw = None

    @property
    def last_row(self) -> dict[str, float] | None:
        """The last row written, as RunRecorder.last_row."""
        if self._last_raw is not None:
            row, mask = self._last_raw
            self._last = telemetry.table(row, self.sim.strut_names, mask, self.elev)[-1]
            self._last_raw = None
        return None if self._last is None else dict(zip(self.columns, self._last.tolist()))

    def take_pending(self) -> np.ndarray:
        """The rows added since the last call, as one table."""
        tab = np.concatenate(self._pending) if self._pending else np.zeros((0, len(self.columns)))
        self._pending = []
        return tab

    def metric_signals(self) -> np.ndarray:
        if not self._metric_parts:
            return np.zeros((0, len(self._metric_idx)))
        return np.concatenate(self._metric_parts)


@njit(cache=True, nogil=True)
def _centre_near(x, interval_s):
    """Whether the centre of the state ``x`` (a state vector, or a record row's state part),
    moving at its body velocity, comes within ``NEAR_EDGE_M`` plus the travel in ``interval_s``
    of a runway edge or end (a non-finite value is near)."""
    n, e = x[ix.X_N], x[ix.X_E]
    speed = math.sqrt(x[ix.U] * x[ix.U] + x[ix.V] * x[ix.V] + x[ix.W] * x[ix.W])
    if not (math.isfinite(n) and math.isfinite(e) and math.isfinite(speed)):
        return True
    room = min(min(n, RUNWAY_LENGTH_M - n), RUNWAY_WIDTH_M / 2 - abs(e))
    margin = NEAR_EDGE_M + 2.0 * speed * interval_s + 0.5 * NEAR_EDGE_ACCEL_MPS2 * interval_s ** 2
    return not room > margin


# The passes over a launch's rows below run on one core, between the kernel's launches. Shared
# among the cores (numba's parallel=True, OpenMP here), they took a few ms less, but OpenMP's
# idle worker then spins for a while on one core, which the next launch's two kernel threads
# need: the 100-variant metrics-only sweep's kernel took x0.977 of its time with these on one
# core, its whole wall time x0.989 (docs/speed.md, twenty-first round).
@njit(cache=True, nogil=True)
def _near_edge(rec, which, first, last, X, interval_s):
    """For each variant ``k = which[q]``: whether its centre, at any of its kernel record rows
    ``rec[k, first[q]:last[q]]`` (t, then the state) or at its state ``X[k]``, comes within
    ``NEAR_EDGE_M`` (plus the travel between rows ``interval_s`` apart) of a runway edge or end:
    ahead of the threshold, past the far end or off a side. All variants in one pass (on one
    core: see above); rows outside first..last are another launch's or not written, and are not
    looked at."""
    out = np.zeros(which.size, dtype=np.bool_)
    for q in range(which.size):
        k = which[q]
        near = _centre_near(X[k], interval_s)
        for r in range(first[q], last[q]):
            if near:
                break
            near = _centre_near(rec[k, r, 1:], interval_s)
        out[q] = near
    return out


@njit(cache=True, nogil=True)
def _scan_rows(rec, which, first, last, X, interval_s, bound, sources, near, small, cols):
    """A metrics-only sweep's pass over one launch's rows of the variants ``which`` (one core:
    a kernel thread calls it for a block's variants as soon as they are through the launch,
    ``sliced.run_batch_sliced``'s ``on_block_done``), each variant ``k = which[q]``'s rows
    ``rec[k, first[q]:last[q]]`` read once, into that variant's own entries of the outputs:

    - ``near[k]``: ``_near_edge``'s answer (the rows, then the state ``X[k]``);
    - ``small[k]``: whether every value of those rows lies strictly between -``bound`` and
      ``bound`` (a NaN does not);
    - ``cols[k, first[q]:last[q]]``: the columns ``telemetry.table_columns`` gives for
      ``sources`` (``telemetry.column_sources``; no ``SRC_ALT``: the elevation is not passed),
      the same values (an Euler angle as ``rotations.euler_from_quat`` gives it, in degrees as
      ``np.degrees``); filled only for a variant whose rows are all small (rows outside
      first..last, and a variant's rows after a value out of range, are left as they were).

    Rows outside first..last are another launch's or not written, and are not looked at."""
    nc = rec.shape[2]
    nm = sources.shape[0]
    for q in range(which.size):
        k = which[q]
        small[k] = True
        nr = _centre_near(X[k], interval_s)
        for r in range(first[q], last[q]):
            if not nr:
                nr = _centre_near(rec[k, r, 1:], interval_s)
            if small[k]:
                # a row's values without a branch each (the loop vectorises), the row then tested
                bad = False
                for c in range(nc):
                    v = rec[k, r, c]
                    bad |= not (v < bound and v > -bound)
                if bad:
                    small[k] = False
                else:
                    for m in range(nm):
                        src = sources[m, 1]
                        kind = sources[m, 0]
                        if kind == telemetry.SRC_COPY:
                            cols[k, r, m] = rec[k, r, src]
                        elif kind == telemetry.SRC_NEG:
                            cols[k, r, m] = -rec[k, r, src]
                        else:   # SRC_EULER (the caller passes no SRC_ALT)
                            angles = euler_from_quat(rec[k, r, src], rec[k, r, src + 1], rec[k, r, src + 2],
                                                     rec[k, r, src + 3])
                            cols[k, r, m] = angles[sources[m, 2]] * (180.0 / math.pi)
            elif nr:
                break
        near[k] = nr


def _scan_block(rec, n_rec0, out, X, interval_s, sources, near, small, cols, which) -> None:
    """``_scan_rows`` of the variants ``which`` after a launch (``n_rec0`` their rows before it,
    ``out[:, 2]`` after): ``run_batch_sliced``'s ``on_block_done`` in a metrics-only sweep."""
    _scan_rows(rec, which, n_rec0[which], out[which, 2], X, interval_s, telemetry.FINITE_TABLE_BOUND, sources,
               near, small, cols)


def launch_seconds(n: int, second: int, every: int, width: int) -> int:
    """Simulated seconds per launch of a metrics-only sweep of ``n`` variants (``second`` steps
    a second, a row every ``every`` steps, ``width`` values a row): ``METRICS_ONLY_CHUNK_S``, or
    fewer (at least 1) where all variants' rows of a launch would not fit in
    ``METRICS_ONLY_ROWS_BYTES``."""
    fits = METRICS_ONLY_ROWS_BYTES // (8 * width * max(1, n))   # rows per variant
    return max(1, min(METRICS_ONLY_CHUNK_S, (fits - 2) * every // second))


def _run_batch(variants: list[Variant], strut: str, progress: Callable[[float], None] | None,
               files: bool = True) -> dict:
    """All variants through ``run_batch`` at once (module docstring). Fills each variant's
    ``sim``, ``summary`` and ``metrics`` and writes its files (none with ``files=False``);
    returns timing figures."""
    wall0 = time.perf_counter()
    for v in variants:
        try:   # the initial condition may be refused (an approach that cannot be trimmed)
            v.sim = Simulation(v.scenario)
        except ConfigError as exc:
            raise _variant_error(v, exc) from None
    sims = [v.sim for v in variants]
    n = len(sims)
    ns = len(sims[0].strut_names)
    dt = sims[0].dt
    every = variants[0].scenario.record_every
    # the batch's arrays: row k is variant k; each Simulation's state and peaks are views of them
    X = np.stack([s.x for s in sims])
    peaks = np.zeros((n, ns, 2))
    for k, s in enumerate(sims):
        s.x = X[k]
        s.peaks = peaks[k]
    B = np.stack([s.B for s in sims])
    S = np.stack([s.S for s in sims])
    P = np.stack([s.P for s in sims])
    U = np.stack([s.U for s in sims])
    flags = np.stack([s.flags for s in sims])
    formatter = CsvFormatter()
    recorders = [_VariantRecorder(v, strut, every, files) for v in variants]
    timing = {"setup_s": time.perf_counter() - wall0, "kernel_wall_s": 0.0, "record_s": 0.0,
              "telemetry_write_s": 0.0}
    total = np.array([v.scenario.steps for v in variants], dtype=np.int64)
    second = max(1, int(round(1.0 / dt)))  # run_scenario's chunk: one simulated second per advance()
    width = record_width(ns)
    seconds = 1 if files else launch_seconds(n, second, every, width)
    chunk = seconds * second
    # one chunk's rows, reused
    rec = np.zeros((n, chunk // every + 2, width))
    step0 = np.zeros(n, dtype=np.int64)
    n_steps = np.zeros(n, dtype=np.int64)
    n_rec0 = np.zeros(n, dtype=np.int64)
    out = np.zeros((n, 3), dtype=np.int64)
    # contact events the kernel keeps and steps past (run_batch), handled here afterwards: the
    # kernel need not stop the variant and relaunch it. A flooded runway's touchdown changes the
    # state (a wheel that hydroplanes), so those variants stop there (a buffer that starts full).
    nf = flags.shape[1]
    n_buf = EVENT_BUFFER * seconds
    ev_step = np.zeros((n, n_buf), dtype=np.int64)
    ev_flags = np.zeros((n, n_buf, nf), dtype=np.int64)
    ev_x = np.zeros((n, n_buf, X.shape[1]))
    ev_full = np.array([n_buf if s.runway.flooded else 0 for s in sims], dtype=np.int64)
    n_ev = ev_full.copy()
    ev_full_at = ev_full.tolist()
    n_chunks = -(-int(total.max()) // chunk)
    relaunches = 0
    # each variant's failure mask. Batch variants have no failures nor thresholds (the module
    # docstring's batch path), so it stays all zeros; it is taken again after a stop's handling,
    # the one place a failure could start, so that a wider batch path stays right
    masks = [s.failures.failed_mask() for s in sims]
    # variants near a runway edge leave the batch for the simulation path (NEAR_EDGE_M)
    interval_s = every * dt
    near = _near_edge(rec, np.arange(n), n_rec0, n_rec0, X, interval_s)
    sources = telemetry.column_sources(sims[0].strut_names, recorders[0].metric_names)
    assert not np.any(sources[:, 0] == telemetry.SRC_ALT), "the variants' runway elevations are not passed"
    near_k = np.zeros(n, dtype=np.bool_)   # a metrics-only launch's _scan_rows answers, by variant
    small_k = np.ones(n, dtype=np.bool_)
    for c in range(n_chunks):
        targets = np.minimum(total, (c + 1) * chunk)
        n_rec0[:] = 0
        while True:   # relaunch until every variant has reached this chunk's end
            for k, s in enumerate(sims):
                step0[k] = s.step
                n_steps[k] = (targets[k] - s.step if s.stopped_reason is None and s.step < targets[k]
                              and not near[k] else 0)
            if not n_steps.any():
                break
            t0 = time.perf_counter()
            n_ev[:] = ev_full
            # the blocks shared among the cores as they go (sim_core.sliced)
            # (and, metrics only, the pass over the rows, _scan_rows, made by the kernel's threads
            # block by block as each block is through the launch, while the other thread goes on
            # with its slices; its columns in a new array each launch: the recorders keep views)
            scan_block = None
            if not files:
                cols_k = np.empty((n, rec.shape[1], sources.shape[0]))
                scan_block = functools.partial(_scan_block, rec, n_rec0, out, X, interval_s, sources,
                                               near_k, small_k, cols_k)
            run_batch_sliced(X, step0, n_steps, dt, B, S, P, U, flags, every, rec, n_rec0, peaks, out,
                             ev_step, ev_flags, ev_x, n_ev, BLOCK_LANE_COST, get_num_threads(),
                             on_block_done=scan_block)
            t1 = time.perf_counter()
            # (a metrics-only sweep's pass over the rows, some 2 % of it, is inside this time now:
            # the kernel's threads make it as they go)
            timing["kernel_wall_s"] += t1 - t0
            relaunches += 1
            # every launched variant's rows: the runway edges, and the metrics' columns
            launched = np.flatnonzero(n_steps)
            first, last = n_rec0[launched], out[launched, 2]
            if files:
                near_now = _near_edge(rec, launched, first, last, X, interval_s).tolist()
            else:   # scan_block's answers, by variant
                near_now, small = near_k[launched].tolist(), small_k[launched].tolist()
                # each variant's last row of this launch, in one copy (the buffer is reused)
                last_rows = rec[launched, np.maximum(last - 1, 0)]
            # Python ints, read once: cheaper than numpy scalars in the loop
            outs, firsts, n_evs = out[launched].tolist(), first.tolist(), n_ev[launched].tolist()
            for q, k in enumerate(launched.tolist()):
                s = sims[k]
                for e in range(ev_full_at[k], n_evs[q]):   # the events the kernel stepped past, in order
                    s.replay_contact_event(ev_step[k, e], ev_x[k, e], ev_flags[k, e])
                done, reason, nrec = outs[q]
                if near_now[q]:
                    near[k] = True   # run again on the simulation path, below
                    continue
                a = firsts[q]
                if nrec > a:   # this call's rows, with the mask from before its stop
                    if not files and small[q]:
                        recorders[k].add_metric_rows(cols_k[k, a:nrec], last_rows[q:q + 1], masks[k])
                    else:
                        recorders[k].add_rows(rec[k, a:nrec], masks[k])
                n_rec0[k] = nrec
                s.step += done
                if reason != ix.STOP_DONE:
                    s.handle_stop(reason)   # new flags, events (and a threshold's failure)
                    flags[k] = s.flags
                    S[k] = s.S
                    masks[k] = s.failures.failed_mask()
            timing["record_s"] += time.perf_counter() - t1
        t0 = time.perf_counter()
        if files:
            _append_telemetry(recorders, formatter)
        timing["telemetry_write_s"] += time.perf_counter() - t0
        if progress is not None:
            progress(0.95 * (c + 1) / n_chunks)
    # the closing row and summary of RecordedRun.close; the kernel's time shared by steps
    t0 = time.perf_counter()
    all_steps = max(1, sum(s.step for s, off in zip(sims, near) if not off))
    wall_s = t0 - wall0
    kept = [(v, s, r) for v, s, r, off in zip(variants, sims, recorders, near) if not off]
    _add_closing_rows([(s, r) for _v, s, r in kept], every)
    if files:
        _append_telemetry([r for _v, _s, r in kept], formatter)
    for v, s, r in kept:
        s.physics_wall_s = timing["kernel_wall_s"] * s.step / all_steps
        if files:
            (v.dir / "events.jsonl").write_text("".join(json.dumps(json_safe(ev)) + "\n" for ev in s.events))
        v.summary = summarize(s, wall_s * s.step / all_steps, r.last_row)
        v.summary["complete"] = True   # as RunRecorder.close: every row was written (a failed write raises)
        sig = r.metric_signals()
        v.metrics = variant_metrics(v, strut, dict(zip(_SIGNALS, sig.T)))
    timing["finish_s"] = time.perf_counter() - t0
    # the variants near a runway edge, from the start, as the runner runs them
    moved = [v for v, off in zip(variants, near) if off]
    if moved:
        for v in moved:
            if files:
                shutil.rmtree(v.dir, ignore_errors=True)
            v.sim = None
        timing["kernel_wall_s"] += _run_simulations(moved, strut, None, files)["kernel_wall_s"]
    return {**timing, "relaunches": relaunches, "near_edge_variants": [v.name for v in moved]}


def _add_closing_rows(runs: list[tuple[Simulation, _VariantRecorder]], every: int) -> None:
    """Each run's closing row (``closing_rows``, as ``runner.RunDriver.close`` adds it) added to
    its recorder, the rows of runs with the same runway elevation and failure mask tabled in one
    ``telemetry.table`` call (elementwise: the same values as one call per row)."""
    # (elevation, strut names, mask bytes) -> (the mask, [(recorder, row)])
    groups: dict[tuple, tuple[np.ndarray, list[tuple[_VariantRecorder, np.ndarray]]]] = {}
    for s, r in runs:
        row = closing_rows(s, every)
        if row is None:
            continue
        mask = s.failures.failed_mask()
        groups.setdefault((r.elev, tuple(s.strut_names), mask.tobytes()), (mask, []))[1].append((r, row))
    for (elev, names, _), (mask, items) in groups.items():
        tab = telemetry.table(np.concatenate([row for _r, row in items]), names, mask, elev)
        for j, (r, _row) in enumerate(items):
            r.add_table(tab[j:j + 1])


def _append_telemetry(recorders: list[_VariantRecorder], formatter: CsvFormatter) -> None:
    """Append every variant's new rows to its telemetry.csv."""
    tabs = [r.take_pending() for r in recorders]
    for r, text in zip(recorders, formatter(tabs)):
        if text:
            with r.path.open("ab") as fh:
                fh.write(text)


# --- the simulation path --------------------------------------------------------------------------
def _run_simulations(variants: list[Variant], strut: str, progress: Callable[[float], None] | None,
                     files: bool = True) -> dict:
    """Each variant through ``run_scenario`` in turn; metrics from its telemetry file (with
    ``files=False``: the same run recorded in memory, ``_run_in_memory``)."""
    n = len(variants)
    physics_s = 0.0
    for i, v in enumerate(variants):
        sub = None if progress is None else (lambda f, i=i: progress(0.95 * (i + f) / n))
        try:
            if files:
                v.summary = run_scenario(v.scenario, v.dir, progress=sub)
                tel = _read_telemetry(v.dir / "telemetry.csv")
            else:
                v.summary, tel = _run_in_memory(v.scenario, sub, _metric_sources(strut))
        except ConfigError as exc:
            raise _variant_error(v, exc) from None
        physics_s += v.summary["physics_wall_s"]
        sig = {name: tel[col] for name, col in zip(_SIGNALS, _metric_sources(strut))}
        v.metrics = variant_metrics(v, strut, sig)
    return {"kernel_wall_s": physics_s, "relaunches": None, "near_edge_variants": []}


def _run_in_memory(scen: Scenario, progress: Callable[[float], None] | None,
                   keep: Sequence[str]) -> tuple[dict, dict]:
    """``run_scenario`` without files: the one run driver (``runner.run_in_memory``) recording
    in memory. Returns (summary, the telemetry columns ``keep``, as a telemetry.csv holds them)."""
    run, _cols = run_in_memory(scen, progress=progress)
    tab = run.rec.array()
    good = np.all(np.isfinite(tab), axis=1)   # as RunRecorder: never a non-finite row
    if not good.all():
        tab = tab[: int(np.argmin(good))]
    # the values a telemetry.csv holds (%.10g), so that the metrics equal those of the files
    names = run.rec.names
    cols = {name: np.array([float("%.10g" % x) for x in tab[:, names.index(name)]]) for name in keep}
    summary = dict(run.summary)
    summary["final"] = None if tab.shape[0] == 0 else dict(zip(names, tab[-1].tolist()))
    summary["complete"] = True
    return summary, cols


def _read_telemetry(path: Path) -> dict[str, np.ndarray]:
    """A telemetry file's columns (empty ones when it holds only the header)."""
    with path.open() as fh:
        header = fh.readline().strip().split(",")
        has_rows = bool(fh.readline())
    return telemetry.read_csv(path) if has_rows else {name: np.zeros(0) for name in header}


def _variant_error(v: Variant, exc: ConfigError) -> ConfigError:
    """``exc`` with the variant named in its one line."""
    return ConfigError(exc.file, exc.field, exc.value,
                       f"{exc.message} (sweep variant {v.name}, factor {v.factor:g})")


# --- metrics and outputs --------------------------------------------------------------------------
_SIGNALS = ("t_s", "theta_deg", "h_cg_m", "force", "tire", "hub")


def _metric_sources(strut: str) -> list[str]:
    """The telemetry columns behind ``_SIGNALS``."""
    return ["t_s", "theta_deg", "h_cg_m", f"{strut}_oleo_force_N", f"{strut}_tire_force_N",
            f"{strut}_hub_dist_m"]


def variant_metrics(v: Variant, strut: str, sig: dict[str, np.ndarray]) -> dict[str, float]:
    """``response_metrics`` of the measured strut's oleo force (with its tire force, the pitch
    and the CG height), plus ``settled_stroke_m``: the strut's settled compression below its
    unloaded length, hub_unloaded_m - settled |ZaZw| [m]. All zeros for a run with fewer than
    two telemetry rows."""
    if sig["t_s"].size < 2:
        return {name: 0.0 for name in METRIC_COLUMNS}
    m = response_metrics(sig["t_s"], sig["force"], sig["theta_deg"], sig["h_cg_m"], sig["tire"])
    m["settled_stroke_m"] = (v.scenario.aircraft.strut(strut).hub_unloaded_m
                             - settled_mean(sig["t_s"], sig["hub"]))
    return m


def metric_columns(params: Sequence[str]) -> list[str]:
    """Header of metrics.csv: the variant, its factor, the measured strut, the swept values,
    the metrics."""
    return ["variant", "factor", "strut", *params, *METRIC_COLUMNS]


def _cell(x: Any) -> str:
    if isinstance(x, str):
        return x
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"metrics.csv: non-finite value {x!r}")
    return "%.10g" % x


def write_metrics_csv(path: Path, params: Sequence[str], rows: list[dict]) -> None:
    cols = metric_columns(params)
    lines = [",".join(cols)] + [",".join(_cell(row[c]) for c in cols) for row in rows]
    path.write_text("\n".join(lines) + "\n")


def run_sweep(scenario_path: str | Path | Scenario, params: Sequence[str], factors: Sequence[float],
              out_dir: str | Path, strut: str | None = None,
              progress: Callable[[float], None] | None = None,
              sets: Sequence[tuple[str, Any]] = (), metrics_only: bool = False) -> list[dict]:
    """Run one variant of ``scenario_path`` per factor, every parameter in ``params`` (dotted
    keys, as for ``--set``) scaled by it, and write the outputs of the module docstring into
    ``out_dir``. ``strut``: the strut whose response the metrics describe (default: the main).
    ``progress`` is called with the fraction done (0..1). ``sets``: (key, value) overrides
    applied to every variant before the scaling. ``metrics_only``: write only ``metrics.csv`` and
    ``sweep.json`` (no variant folders).

    Returns one dict per variant, in the order of ``factors``: the metrics.csv row plus ``dir``
    (the variant's folder; None with ``metrics_only``) and ``stopped`` (None, or why the run
    stopped early).
    Raises ``ConfigError`` (one line naming the file or variant, field and value) on bad input.
    """
    wall0 = time.perf_counter()
    variants = make_variants(scenario_path, params, factors, out_dir, sets)
    load_s = time.perf_counter() - wall0
    first = variants[0].scenario
    strut = measured_strut(first, strut)
    reasons = {simulation_reason(v.scenario) for v in variants} - {None}
    same_layout = {(v.scenario.dt_s, v.scenario.record_every, v.scenario.aircraft.strut_names,
                    len(v.scenario.aircraft.structure.points)) for v in variants}
    reason = sorted(reasons)[0] if reasons else None
    if reason is None and len(same_layout) > 1:
        reason = "the variants differ in dt_s, record rate or aircraft layout"
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    files = not metrics_only
    if reason is None:
        timing = _run_batch(variants, strut, progress, files)
    else:
        timing = _run_simulations(variants, strut, progress, files)
    rows = []
    moved = set(timing.get("near_edge_variants") or ())
    for v in variants:
        path = "batch" if reason is None and v.name not in moved else "simulation"
        v.summary.update({"variant": v.name, "factor": v.factor, "params": v.values, "strut": strut,
                          "metrics": v.metrics, "path": path})
        if files:
            (v.dir / "summary.json").write_text(json.dumps(json_safe(v.summary), indent=2) + "\n")
        rows.append({"variant": v.name, "factor": v.factor, "strut": strut, **v.values, **v.metrics})
    out = Path(out_dir)
    write_metrics_csv(out / "metrics.csv", params, rows)
    name = (scenario_path.source or "<in memory>") if isinstance(scenario_path, Scenario) else str(scenario_path)
    info = {"scenario": name, "params": list(params), "factors": [v.factor for v in variants],
            "variants": [v.name for v in variants], "sets": [[k, val] for k, val in sets], "strut": strut,
            "path": "batch" if reason is None else "simulation", "simulation_reason": reason,
            "metrics_only": metrics_only, "wall_s": time.perf_counter() - wall0, "load_s": load_s, **timing}
    (out / "sweep.json").write_text(json.dumps(json_safe(info), indent=2) + "\n")
    if progress is not None:
        progress(1.0)
    return [{**row, "dir": None if metrics_only else str(v.dir), "stopped": v.summary.get("stopped")}
            for row, v in zip(rows, variants)]


def format_table(rows: list[dict]) -> str:
    """The metrics as a short fixed-width text table (the CLI prints it)."""
    head = ("variant", "factor", "pitch_deg", "h_cg_m", "peak_N", "peak_tire_N", "overshoot",
            "settle_s", "freq_Hz")
    keys = ("variant", "factor", "settled_pitch_deg", "settled_h_cg_m", "peak_strut_force_N",
            "peak_tire_force_N", "overshoot", "settling_time_s", "frequency_hz")
    fmts = ("{}", "{:g}", "{:.3f}", "{:.4f}", "{:.0f}", "{:.0f}", "{:.3f}", "{:.2f}", "{:.2f}")
    table = [head] + [tuple(f.format(r[k]) for f, k in zip(fmts, keys)) for r in rows]
    widths = [max(len(line[i]) for line in table) for i in range(len(head))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(line, widths)) for line in table)
