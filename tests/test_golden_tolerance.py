"""Golden runs within a tolerance (issue 17): the telemetry and events of the runs of
tests/data/golden_hashes.json, compared with references made from the kernel BEFORE its
last-bit rewrites (tests/data/golden_reference/, built once by ``make_reference.py`` there from
a copy of the code as it was).

Each run is made the way ``python -m sim_core run`` makes it, in memory and in full double
precision (``make_reference.run_full_precision``), and by the CLI itself, whose telemetry.csv
must be that run's table printed (``%.10g``) and whose events.jsonl must be that run's events.
The comparison is on the full-precision table: the CSV's 10 significant digits alone could not
tell a last-digit flip (up to 1e-9 of a value) from a real difference of that size.

The issue allows the results to move beyond floating-point reordering only while "the largest
difference stays under 1e-9 relative". Relative here means relative to the scale of the
quantity, per column: for each telemetry column c the reference has (columns added since, the
struts' friction limits, come after them and are not compared),

    max over rows |new[r, c] - ref[r, c]|  <=  RTOL * max over rows |ref[r, c]|,   RTOL = 1e-9,

and for a column that is identically zero in the reference, |new| <= ABS_FLOOR (1e-12: a
column such as the aileron's may hold rounding residues like 3.8e-17). The row count must be
the same, and the header the reference's followed by the columns added since. The events must be the same events in the same order with the same
keys, the same types and non-float values (strut names, ...), and the same step numbers; their
float values obey the same rule, with the scale of a key the largest |value| that key has among
the run's events (so t_s within 1e-9 of the run's last event time: well within one 1 ms step).

One exception, by error propagation rather than by choice: the flow angles ``alpha_deg`` and
``beta_deg`` are the direction of the air-relative velocity, so a velocity difference dv moves
them by up to dv / tas radians. At rest (tas ~ 1e-9 m/s in the ``rest`` run) a last-bit change
of the velocities moves them by degrees although nothing physical moves (their force is
qbar ~ tas^2 ~ 0). Their allowed difference in each row is therefore the rule above plus the
propagated velocity tolerance, ``degrees(RTOL * max|tas| / tas[row])`` (unbounded where the
reference tas is 0: no direction). At flying speeds this adds about a third to their allowance.

The references store each column to 0.5e-12 of its scale (0.05 % of the tolerance). The exact
bytes are still pinned by tests/test_golden.py; this test is what allows them to be re-pinned.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, SCENARIOS
from sim_core import telemetry

REF = ROOT / "tests" / "data" / "golden_reference"
sys.path.insert(0, str(REF))
from make_reference import decode, read_table, run_full_precision  # noqa: E402

RTOL = 1e-9
ABS_FLOOR = 1e-12
DT_S = 1e-3   # the golden runs' step (their scenarios leave the default)
NAMES = sorted(json.loads((ROOT / "tests" / "data" / "golden_hashes.json").read_text())["runs"])


def load_reference(name: str):
    z = np.load(REF / f"{name}.npz")
    tab = decode(z["shape"], z["step"], z["blob"])
    events = [json.loads(line) for line in str(z["events"]).splitlines() if line.strip()]
    return str(z["header"]), tab, events


FLOW_ANGLES = ("alpha_deg", "beta_deg")


def column_excess(new: np.ndarray, ref: np.ndarray, cols=None) -> np.ndarray:
    """Per column: the largest |new - ref| over the allowed difference (> 1 fails). ``cols``:
    the column names, for the flow angles' propagated allowance (see the module docstring)."""
    if not ref.size:
        return np.zeros(ref.shape[1])
    scale = np.abs(ref).max(axis=0)
    allowed = np.broadcast_to(np.where(scale > 0.0, RTOL * scale, ABS_FLOOR), ref.shape).copy()
    if cols is not None and "tas_mps" in cols:
        tas = ref[:, cols.index("tas_mps")]
        with np.errstate(divide="ignore"):
            extra = np.degrees(RTOL * np.abs(tas).max() / np.abs(tas))
        for name in FLOW_ANGLES:
            if name in cols:
                allowed[:, cols.index(name)] += extra
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        diff = np.where(new == ref, 0.0, np.abs(new - ref))    # equal infinities: no difference
        ratio = np.where(diff == 0.0, 0.0, diff / allowed)
    ratio = np.where(np.isnan(ratio), np.inf, ratio)           # a NaN where the reference has none
    return ratio.max(axis=0)


def compare_events(new: list[dict], ref: list[dict]) -> list[str]:
    problems = []
    if len(new) != len(ref):
        return [f"{len(new)} events, reference {len(ref)}"]
    scale: dict[str, float] = {}
    for e in ref:
        for key, val in e.items():
            if isinstance(val, float):
                scale[key] = max(scale.get(key, 0.0), abs(val))
    for n, (a, b) in enumerate(zip(new, ref)):
        if a.get("type") != b.get("type") or sorted(a) != sorted(b):
            problems.append(f"event {n}: {a.get('type')} {sorted(a)} != {b.get('type')} {sorted(b)}")
            continue
        if "t_s" in b and round(a["t_s"] / DT_S) != round(b["t_s"] / DT_S):
            problems.append(f"event {n} ({b['type']}): step {round(a['t_s'] / DT_S)} != {round(b['t_s'] / DT_S)}")
        for key, vb in b.items():
            va = a[key]
            if isinstance(vb, float) and isinstance(va, (float, int)) and not isinstance(va, bool):
                allowed = RTOL * scale[key] if scale[key] > 0.0 else ABS_FLOOR
                if not (va == vb or abs(va - vb) <= allowed):   # NaN fails
                    problems.append(f"event {n} ({b['type']}) {key}: {va!r} != {vb!r}")
            elif va != vb or type(va) is not type(vb):
                problems.append(f"event {n} ({b['type']}) {key}: {va!r} != {vb!r}")
    return problems


def added_columns(ref_cols: list[str]) -> list[str]:
    """The telemetry columns added after the references were made, in their order: each
    strut's friction limits (``telemetry.STRUT_EXTRA_COLUMNS``), after the extras."""
    struts = [c[:-len("_hub_dist_m")] for c in ref_cols if c.endswith("_hub_dist_m")]
    return [f"{s}_{c}" for s in struts for c in telemetry.STRUT_EXTRA_COLUMNS]


def run_golden(name: str, out: Path) -> None:
    p = subprocess.run([sys.executable, "-m", "sim_core", "run", str(SCENARIOS / f"{name}.toml"), "--out", str(out),
                        "--quiet"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr


@pytest.mark.parametrize("name", NAMES)
def test_runner_output_within_tolerance(name, tmp_path):
    header_ref, tab_ref, events_ref = load_reference(name)
    header, tab, events_text = run_full_precision(SCENARIOS / f"{name}.toml")
    # the CLI's files are this run's
    out = tmp_path / name
    run_golden(name, out)
    csv_header, csv_tab = read_table(out / "telemetry.csv")
    assert csv_header == header and csv_tab.shape == tab.shape
    printed = np.array([float(f"{v:.10g}") for v in tab.ravel()]).reshape(tab.shape)
    assert np.array_equal(printed, csv_tab), "telemetry.csv is not the in-memory run's table"
    assert (out / "events.jsonl").read_text() == events_text

    # the reference's columns first, in its order; after them only the columns added since
    cols, ref_cols = header.split(","), header_ref.split(",")
    assert cols[:len(ref_cols)] == ref_cols
    assert cols[len(ref_cols):] == added_columns(ref_cols)
    assert tab.shape == (tab_ref.shape[0], len(cols)), f"{tab.shape[0]} rows, reference {tab_ref.shape[0]}"
    cols = ref_cols
    tab = tab[:, :len(ref_cols)]
    excess = column_excess(tab, tab_ref, cols)
    bad = [f"{cols[c]}: {excess[c]:.3g} x the allowed difference" for c in np.flatnonzero(excess > 1.0)]
    assert not bad, f"{name}/telemetry.csv: " + "; ".join(bad)
    events = [json.loads(line) for line in events_text.splitlines() if line.strip()]
    problems = compare_events(events, events_ref)
    assert not problems, f"{name}/events.jsonl: " + "; ".join(problems)


def test_the_comparison_catches_differences():
    """The checks themselves: a change of 2e-9 of a column's scale, an extra row's worth of
    shape, or an event one step late must fail; 0.5e-9 must pass."""
    _, tab, events = load_reference("short_approach")
    c = int(np.argmax(np.abs(tab).max(axis=0)))
    moved = tab.copy()
    moved[len(tab) // 2, c] += 2e-9 * np.abs(tab[:, c]).max()
    assert column_excess(moved, tab)[c] > 1.0
    moved[len(tab) // 2, c] = tab[len(tab) // 2, c] + 0.5e-9 * np.abs(tab[:, c]).max()
    assert column_excess(moved, tab).max() <= 1.0
    moved = tab.copy()
    moved[-1, c] = np.nan
    assert column_excess(moved, tab)[c] > 1.0
    zero = int(np.flatnonzero(np.abs(tab).max(axis=0) == 0.0)[0])
    moved = tab.copy()
    moved[0, zero] = 1e-9
    assert column_excess(moved, tab)[zero] > 1.0
    assert events, "short_approach has events"
    late = [dict(e) for e in events]
    late[0]["t_s"] = late[0]["t_s"] + DT_S
    assert compare_events(late, events)
    assert compare_events(events[:-1], events)
    key = next(k for k, v in events[0].items() if isinstance(v, float) and k != "t_s")
    bad = [dict(e) for e in events]
    bad[0][key] = float("nan")
    assert compare_events(bad, events)
    assert not compare_events([dict(e) for e in events], events)


def test_the_flow_angle_allowance_is_the_propagated_one():
    """alpha 1e-6 deg off at 67 m/s fails (the allowance there is ~2.6e-7 deg); 1e-3 deg off
    at a tas of 1e-9 m/s of a 67 m/s run passes (allowance ~3.8 deg)."""
    cols = ["tas_mps", "alpha_deg"]
    ref = np.array([[67.0, 3.0], [1e-9, 45.0]])
    assert column_excess(ref + [[0.0, 1e-6], [0.0, 0.0]], ref, cols)[1] > 1.0
    assert column_excess(ref + [[0.0, 0.0], [0.0, 1e-3]], ref, cols)[1] <= 1.0
    assert column_excess(ref + [[0.0, 0.0], [0.0, 1e-3]], ref)[1] > 1.0
    at_rest = np.array([[67.0, 3.0], [0.0, 0.0]])   # no airspeed: any angle, but not NaN
    assert column_excess(at_rest + [[0.0, 0.0], [0.0, 90.0]], at_rest, cols)[1] <= 1.0
    assert column_excess(at_rest + [[0.0, 0.0], [0.0, np.nan]], at_rest, cols)[1] > 1.0
