"""The output contract of a run folder (docs/formats.md), as a check anyone can run.

``check_run_dir(path)`` returns the list of what is missing or malformed in a folder written by
``python -m sim_core run``, ``replay``, a sweep variant or the station (empty: it conforms);
``python -m sim_core.contract RUN_DIR [RUN_DIR ...]`` prints "contract ok" or the problems and
exits 0 or 1.

The names below are written out from docs/formats.md on purpose, not imported from
``telemetry``: the check compares the files with the documented contract, not the code with
itself. Extra columns, events and keys are allowed (the interfaces are extended compatibly).
"""
from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

REQUIRED_COLUMNS = (
    "t_s x_m y_m h_cg_m alt_m u_mps v_mps w_mps gs_mps tas_mps p_degps q_degps r_degps "
    "phi_deg theta_deg psi_deg throttle brake_left brake_right steering elevator aileron rudder "
    "gear_Fx_N gear_Fy_N gear_Fz_N gear_Mx_Nm gear_My_Nm gear_Mz_Nm structure_contacts"
).split()
STRUT_COLUMNS = (
    "hub_dist_m hub_rate_mps hub_accel_mps2 ground_dist_m oleo_force_N tire_force_N normal_force_N "
    "roll_force_N side_force_N turn_angle_rad wow failed hub_height_m wheel_bottom_height_m"
).split()
# every column name ends in its SI unit, or is one of these dimensionless quantities
UNIT_SUFFIXES = ("_s", "_m", "_mps", "_mps2", "_degps", "_deg", "_rad", "_N", "_Nm", "_kg_per_m3")
DIMENSIONLESS = {"throttle", "brake_left", "brake_right", "steering", "elevator", "aileron", "rudder",
                 "structure_contacts", "engine_frac", "gear_pos", "flap_pos", "flaps_cmd", "gear_cmd"}
STRUT_DIMENSIONLESS = {"wow", "failed", "mu_x", "mu_y"}   # mu: friction coefficients
# event type -> keys it must carry besides t_s and type (other types may be added: readers skip them)
EVENT_KEYS = {
    "failure": ("strut", "kind", "severity", "trigger"),
    "touchdown": ("strut", "sink_rate_mps"),
    "liftoff": ("strut",),
    "threshold": ("strut", "threshold", "force_N"),
    "structure_contact": ("point",),
    "command": ("action",),
    "slip": (),
    "error": ("message",),
}
SUMMARY_KEYS = ("duration_s", "steps", "wall_s", "rt_factor", "touchdown", "max_force_N", "failures", "final")
# what a recorded run adds, so that ``python -m sim_core replay`` can reproduce it
REPLAY_FILES = ("scenario.toml", "aircraft.toml", "inputs.jsonl")


def _finite(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def _has_unit(name: str, struts: list[str]) -> bool:
    if name in DIMENSIONLESS:
        return True
    for s in struts:
        if name.startswith(s + "_") and name[len(s) + 1:] in STRUT_DIMENSIONLESS:
            return True
    return name.endswith(UNIT_SUFFIXES)


def check_telemetry(path: Path) -> tuple[list[str], list[str], list[str]]:
    """(problems, header, strut names) of a ``telemetry.csv``."""
    if not path.exists():
        return [f"no {path.name}"], [], []
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    if len(rows) < 2:
        return [f"{path.name} has no data rows"], rows[0] if rows else [], []
    head = rows[0]
    problems: list[str] = []
    struts = [c[: -len("_hub_dist_m")] for c in head if c.endswith("_hub_dist_m")]
    missing = [c for c in REQUIRED_COLUMNS if c not in head]
    for s in struts:
        missing += [f"{s}_{c}" for c in STRUT_COLUMNS if f"{s}_{c}" not in head]
    if missing:
        problems.append(f"{path.name} lacks columns: " + ", ".join(missing))
    dup = sorted({c for c in head if head.count(c) > 1})
    if dup:
        problems.append(f"{path.name} repeats columns: " + ", ".join(dup))
    unitless = [c for c in head if not _has_unit(c, struts)]
    if unitless:
        problems.append(f"{path.name}: no SI unit in the column names " + ", ".join(unitless))
    t_prev = -math.inf
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(head):
            problems.append(f"{path.name} line {i}: {len(row)} values for {len(head)} columns")
            break
        bad = [head[j] for j, v in enumerate(row) if not _finite(v)]
        if bad:
            problems.append(f"{path.name} line {i}: not a finite number in {bad[:5]}")
            break
        t = float(row[0])
        if not t > t_prev:
            problems.append(f"{path.name} line {i}: t_s = {t:g} does not increase")
            break
        t_prev = t
        for s in struts:
            for flag in ("wow", "failed"):
                col = f"{s}_{flag}"
                if col in head and float(row[head.index(col)]) not in (0.0, 1.0):
                    problems.append(f"{path.name} line {i}: {col} must be 0 or 1")
                    return problems, head, struts
    if head and head[0] != "t_s":
        problems.append(f"{path.name}: the first column must be t_s, not {head[0]!r}")
    return problems, head, struts


def check_events(path: Path) -> list[str]:
    if not path.exists():
        return [f"no {path.name}"]
    problems: list[str] = []
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            ev = json.loads(line)
        except json.JSONDecodeError:
            problems.append(f"{path.name} line {n} is not JSON")
            break
        if (not isinstance(ev, dict) or not _finite(str(ev.get("t_s"))) or not isinstance(ev.get("type"), str)
                or not ev["type"]):
            problems.append(f"{path.name} line {n}: needs a number t_s and a type (such as {', '.join(EVENT_KEYS)})")
            break
        lacking = [k for k in EVENT_KEYS.get(ev["type"], ()) if k not in ev]
        if lacking:
            problems.append(f"{path.name} line {n}: a {ev['type']} event lacks " + ", ".join(lacking))
            break
    return problems


def check_summary(path: Path, head: list[str], struts: list[str]) -> list[str]:
    if not path.exists():
        return [f"no {path.name}"]
    try:
        s = json.loads(path.read_text())
    except json.JSONDecodeError:
        return [f"{path.name} is not JSON"]
    if not isinstance(s, dict):
        return [f"{path.name} is not a JSON object"]
    problems: list[str] = []
    lacking = [k for k in SUMMARY_KEYS if k not in s]
    if lacking:
        problems.append(f"{path.name} lacks: " + ", ".join(lacking))
    td = s.get("touchdown")
    if td is not None and not (isinstance(td, dict) and "t_s" in td and "sink_rate_mps" in td):
        problems.append(f"{path.name}: touchdown must be null or have t_s and sink_rate_mps")
    peaks = s.get("max_force_N")
    if "max_force_N" in s and (not isinstance(peaks, dict) or sorted(peaks) != sorted(struts)):
        problems.append(f"{path.name}: max_force_N must have one value per strut {struts}")
    if "failures" in s and not isinstance(s["failures"], list):
        problems.append(f"{path.name}: failures must be a list")
    final = s.get("final")
    if "final" in s and head and not (isinstance(final, dict) and set(head) <= set(final)):
        problems.append(f"{path.name}: final must be the last telemetry row (an object with every column)")
    return problems


def check_run_dir(run_dir: str | Path, recorded: bool | None = None) -> list[str]:
    """What in ``run_dir`` does not conform to docs/formats.md (empty: it conforms).
    ``recorded``: also require the replay files (None: check them only if there are any)."""
    run = Path(run_dir)
    if not run.is_dir():
        return [f"{run} is not a folder"]
    problems, head, struts = check_telemetry(run / "telemetry.csv")
    problems += check_events(run / "events.jsonl")
    problems += check_summary(run / "summary.json", head, struts)
    if recorded is None:
        recorded = any((run / f).exists() for f in REPLAY_FILES)
    if recorded:
        problems += [f"no {f} (a recorded run has it)" for f in REPLAY_FILES if not (run / f).exists()]
        inputs = run / "inputs.jsonl"
        if inputs.exists():
            for n, line in enumerate(inputs.read_text().splitlines(), start=1):
                try:
                    entry = json.loads(line) if line.strip() else {"step": 0, "command": {"type": ""}}
                    ok = isinstance(entry["step"], int) and "type" in entry["command"]
                except (ValueError, KeyError, TypeError):
                    ok = False
                if not ok:
                    problems.append(f"inputs.jsonl line {n}: needs step and command with a type")
                    break
    return problems


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if not args or any(a.startswith("-") for a in args):
        print("usage: python -m sim_core.contract RUN_DIR [RUN_DIR ...]", file=sys.stderr)
        return 2
    bad = 0
    for d in args:
        problems = check_run_dir(d)
        for p in problems:
            print(f"{d}: contract: {p}")
        bad += bool(problems)
    if not bad:
        print("contract ok")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
