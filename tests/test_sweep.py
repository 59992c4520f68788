"""Parameter sweeps (sim_core.sweep, ``python -m sim_core sweep``): the batch path reproduces the
headless runner byte for byte, a sweep of the main oleo spring moves the response the way the
physics says, bad input is one line and exit 2, and failure scenarios take the Simulation path
with the same outputs."""
from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from conftest import ROOT
from sim_core import telemetry
from sim_core.config import ConfigError
from sim_core.scenario import parse_set_args
from sim_core.sweep import (CsvFormatter, fast_csv_blocks, fast_csv_bytes, metric_columns, run_sweep,
                            variant_names)

SCEN = ROOT / "assets" / "scenarios"
MAINS_K = ["aircraft.gear.left.k_oleo_N_per_m", "aircraft.gear.right.k_oleo_N_per_m"]
DROP = ["initial.wheel_height_m=0.3", "initial.sink_rate_mps=1.5"]   # bounces: many relaunches
REQUIRED = ["variant", "factor", "settled_pitch_deg", "settled_h_cg_m", "peak_strut_force_N",
            "peak_tire_force_N", "overshoot", "settling_time_s", "frequency_hz"]
RUN_FILES = {"telemetry.csv", "events.jsonl", "summary.json", "scenario.toml", "aircraft.toml",
             "record.json", "inputs.jsonl"}


def cli(*args):
    return subprocess.run([sys.executable, "-m", "sim_core", *map(str, args)], capture_output=True,
                          text=True, cwd=ROOT)


def read_metrics(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_baseline_variant_is_byte_identical_to_a_run(tmp_path):
    """A drop with bounces (touchdowns and liftoffs: the batch stops and relaunches) and a
    duration that ends inside a one-second chunk."""
    sets = [a for s in DROP + ["duration_s=2.5"] for a in ("--set", s)]
    p = cli("sweep", SCEN / "rest.toml", *[a for k in MAINS_K for a in ("--param", k)],
            "--factors", "0.75,1,1.25", "--out", tmp_path / "sw", "--quiet", *sets)
    assert p.returncode == 0, p.stderr
    p = cli("run", SCEN / "rest.toml", "--out", tmp_path / "run", "--quiet", *sets)
    assert p.returncode == 0, p.stderr
    base, run = tmp_path / "sw" / "f1", tmp_path / "run"
    assert {f.name for f in base.iterdir()} == {f.name for f in run.iterdir()} == RUN_FILES
    for name in ("telemetry.csv", "events.jsonl", "scenario.toml", "aircraft.toml", "record.json"):
        assert (base / name).read_bytes() == (run / name).read_bytes(), name
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    assert sum(e["type"] == "liftoff" for e in events) >= 2     # the relaunches were exercised
    got, want = json.loads((base / "summary.json").read_text()), json.loads((run / "summary.json").read_text())
    for key in set(want) - {"wall_s", "physics_wall_s", "rt_factor"}:
        assert got[key] == want[key], key
    assert got["path"] == "batch" and got["factor"] == 1.0 and got["params"] == {k: 623000.0 for k in MAINS_K}
    # and a variant other than the baseline is its own plain run, too (623000 x 1.25 is exact)
    p = cli("run", SCEN / "rest.toml", "--out", tmp_path / "stiff", "--quiet", *sets,
            *[a for k in MAINS_K for a in ("--set", f"{k}=778750.0")])
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "sw" / "f1.25" / "telemetry.csv").read_bytes() == (tmp_path / "stiff" / "telemetry.csv").read_bytes()


def test_events_kept_by_the_kernel_give_the_same_files_as_stopping_there(tmp_path, monkeypatch):
    """The batch kernel steps past contact changes and keeps them in an event buffer
    (``run_batch``): the files equal those of a kernel that stops at every event (a buffer of
    0) and of one whose buffer fills at once (1), and it relaunches fewer times. Eight
    variants, in one block of the batch (a lane cost of 0 puts every aircraft in a block) and
    one at a time (a huge lane cost), which keep their events the same way."""
    import sim_core.sweep as sweep_mod
    sets = [("initial.wheel_height_m", 0.3), ("initial.sink_rate_mps", 1.5), ("duration_s", 2.5)]
    factors = [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.4]
    infos = {}
    full = sweep_mod.EVENT_BUFFER
    runs = [(0, 0.0), (1, 0.0), (full, 0.0), (full, 1e9), (0, 1e9)]
    for size, lane_cost in runs:
        monkeypatch.setattr(sweep_mod, "EVENT_BUFFER", size)
        monkeypatch.setattr(sweep_mod, "BLOCK_LANE_COST", lane_cost)
        run_sweep(SCEN / "rest.toml", MAINS_K, factors, tmp_path / f"b{size}-{lane_cost:g}", sets=sets)
        infos[size, lane_cost] = json.loads((tmp_path / f"b{size}-{lane_cost:g}" / "sweep.json").read_text())
    ref = tmp_path / "b0-0"
    events = (ref / "f1" / "events.jsonl").read_text().splitlines()
    assert sum('"liftoff"' in e for e in events) >= 2 and sum('"touchdown"' in e for e in events) >= 4
    for size, lane_cost in runs[1:]:
        for v in infos[0, 0.0]["variants"]:
            for name in ("telemetry.csv", "events.jsonl"):
                assert ((tmp_path / f"b{size}-{lane_cost:g}" / v / name).read_bytes()
                        == (ref / v / name).read_bytes()), (size, lane_cost, v, name)
    assert infos[full, 0.0]["relaunches"] < infos[1, 0.0]["relaunches"] < infos[0, 0.0]["relaunches"]
    assert infos[full, 0.0]["relaunches"] == infos[full, 1e9]["relaunches"] == 3   # one launch per second
    assert infos[0, 1e9]["relaunches"] == infos[0, 0.0]["relaunches"]   # a stop at every event either way


def test_metrics_only_equals_the_full_sweep_across_relaunches(tmp_path, monkeypatch):
    """A metrics-only sweep takes its metrics' columns of every variant's rows of a launch
    (``sweep._scan_rows``, block by block as the kernel's threads finish them): with a kernel
    that stops at every contact event (a buffer of 0: relaunches within a chunk, so a variant's
    rows of a launch start part-way) and variants
    that end in different chunks, its metrics.csv is the full sweep's byte for byte."""
    import sim_core.sweep as sweep_mod
    monkeypatch.setattr(sweep_mod, "EVENT_BUFFER", 0)
    sets = [("initial.wheel_height_m", 0.3), ("initial.sink_rate_mps", 1.5), ("duration_s", 2.5)]
    factors = [0.35, 0.7, 1.0]
    for only in (False, True):
        run_sweep(SCEN / "rest.toml", ["duration_s"], factors, tmp_path / str(only), sets=sets, metrics_only=only)
    info = json.loads((tmp_path / "True" / "sweep.json").read_text())
    # more launches than the full sweep's one per second of the longest variant (let alone the
    # metrics-only sweep's longer chunks, launch_seconds): relaunches within a chunk
    assert info["relaunches"] > 3
    assert (tmp_path / "True" / "metrics.csv").read_bytes() == (tmp_path / "False" / "metrics.csv").read_bytes()
    rows = read_metrics(tmp_path / "True" / "metrics.csv")
    # the variants' metrics differ (each its own rows), beyond the swept duration itself
    assert len({tuple(v for k, v in r.items() if k not in ("variant", "factor", "duration_s")) for r in rows}) == 3


def test_metrics_only_launches_several_seconds_at_a_time(tmp_path, monkeypatch):
    """With no telemetry text to write, a metrics-only sweep launches the kernel for up to
    ``METRICS_ONLY_CHUNK_S`` seconds at a time (its event buffer as much longer), fewer seconds
    when all variants' rows of a launch would not fit in ``METRICS_ONLY_ROWS_BYTES``; its
    metrics.csv is the full sweep's (one-second launches) byte for byte either way."""
    import sim_core.sweep as sweep_mod
    from sim_core.physics.kernel import record_width
    sets = [("initial.wheel_height_m", 0.3), ("initial.sink_rate_mps", 1.5), ("duration_s", 4.5)]
    factors = [0.8, 1.0, 1.25]
    width = record_width(3)
    # the bound: whole seconds, at least one, at most METRICS_ONLY_CHUNK_S
    assert sweep_mod.launch_seconds(3, 1000, 10, width) == sweep_mod.METRICS_ONLY_CHUNK_S > 1
    run_sweep(SCEN / "rest.toml", MAINS_K, factors, tmp_path / "full", sets=sets)
    # rest.toml records at 100 Hz: 2 s of rows per variant (plus the two spare rows), in bytes
    two_s = 8 * width * len(factors) * (2 * 100 + 2)
    for budget, launches in ((10 * two_s, 1), (two_s, 3)):   # 4.5 s in one launch; in 2 s launches
        monkeypatch.setattr(sweep_mod, "METRICS_ONLY_ROWS_BYTES", budget)
        run_sweep(SCEN / "rest.toml", MAINS_K, factors, tmp_path / str(budget), sets=sets, metrics_only=True)
        info = json.loads((tmp_path / str(budget) / "sweep.json").read_text())
        assert info["relaunches"] == launches, budget
        assert (tmp_path / str(budget) / "metrics.csv").read_bytes() == (tmp_path / "full" / "metrics.csv").read_bytes()
    assert json.loads((tmp_path / "full" / "sweep.json").read_text())["relaunches"] == 5   # one a second
    assert sweep_mod.launch_seconds(3, 1000, 10, width) == 2
    assert sweep_mod.launch_seconds(3, 1000, 1, width) == 1   # rows at 1 kHz: 1 s, not 0


def test_variants_of_different_durations_match_their_runs(tmp_path):
    """Sweeping duration_s gives variants that end in different chunks of one batch."""
    sets = [("initial.wheel_height_m", 0.3), ("initial.sink_rate_mps", 1.5), ("duration_s", 2.0)]
    rows = run_sweep(SCEN / "rest.toml", ["duration_s"], [0.35, 1.0], tmp_path / "sw", sets=sets)
    assert [r["variant"] for r in rows] == ["f0.35", "f1"]
    for factor, row in zip((0.35, 1.0), rows):
        p = cli("run", SCEN / "rest.toml", "--out", tmp_path / row["variant"], "--quiet",
                *[a for k, v in sets[:2] for a in ("--set", f"{k}={v}")], "--set", f"duration_s={2.0 * factor}")
        assert p.returncode == 0, p.stderr
        assert ((tmp_path / "sw" / row["variant"] / "telemetry.csv").read_bytes()
                == (tmp_path / row["variant"] / "telemetry.csv").read_bytes())


def test_variants_that_leave_the_runway_have_the_excursions_of_their_runs(tmp_path):
    """The headless runner looks for a runway excursion every 0.1 s on the ground; a batch
    variant that comes near an edge is run as ``python -m sim_core run`` runs it, so it has the
    same overrun event and files. Rolling at 5, 10 and 20 m/s from 30 m before the far end for
    4 s: the first stops short (and stays in the batch), the other two run off the end."""
    sets = [("initial.x_m", 2470.0), ("initial.forward_speed_mps", 10.0), ("duration_s", 4.0)]
    factors = [0.5, 1.0, 2.0]
    run_sweep(SCEN / "rest.toml", ["initial.forward_speed_mps"], factors, tmp_path / "sw", sets=sets)
    info = json.loads((tmp_path / "sw" / "sweep.json").read_text())
    assert info["path"] == "batch" and info["near_edge_variants"] == ["f1", "f2"]
    overruns = {}
    for factor, v in zip(factors, info["variants"]):
        p = cli("run", SCEN / "rest.toml", "--out", tmp_path / v, "--quiet",
                *[a for k, val in sets[:1] + sets[2:] for a in ("--set", f"{k}={val}")],
                "--set", f"initial.forward_speed_mps={10.0 * factor}")
        assert p.returncode == 0, p.stderr
        for name in ("telemetry.csv", "events.jsonl"):
            assert (tmp_path / "sw" / v / name).read_bytes() == (tmp_path / v / name).read_bytes(), (v, name)
        events = [json.loads(line) for line in (tmp_path / v / "events.jsonl").read_text().splitlines()]
        overruns[v] = [e for e in events if e["type"] == "excursion" and e["where"] == "overrun"]
        summary = json.loads((tmp_path / "sw" / v / "summary.json").read_text())
        assert summary["path"] == ("simulation" if v in info["near_edge_variants"] else "batch")
    assert not overruns["f0.5"] and len(overruns["f1"]) == 1 and len(overruns["f2"]) == 1


@pytest.fixture(scope="module")
def spring_sweep(tmp_path_factory):
    """The mains' oleo spring at 0.75, 1 and 1.25 of the calibrated value, released at rest."""
    out = tmp_path_factory.mktemp("spring")
    fractions = []
    rows = run_sweep(SCEN / "rest.toml", MAINS_K, [0.75, 1.0, 1.25], out, progress=fractions.append)
    return out, rows, fractions


def test_metrics_csv_has_the_required_columns_and_one_row_per_variant(spring_sweep):
    out, rows, fractions = spring_sweep
    table = read_metrics(out / "metrics.csv")
    assert list(table[0]) == metric_columns(MAINS_K)
    assert set(REQUIRED) <= set(table[0])
    assert [r["variant"] for r in table] == ["f0.75", "f1", "f1.25"]
    assert [float(r["factor"]) for r in table] == [0.75, 1.0, 1.25]
    for r in table:
        assert r["strut"] == "left"          # the first non-steerable strut
        assert all(math.isfinite(float(r[c])) for c in metric_columns(MAINS_K)[3:])
        assert float(r[MAINS_K[0]]) == float(r[MAINS_K[1]]) == pytest.approx(623000.0 * float(r["factor"]))
        summary = json.loads((out / r["variant"] / "summary.json").read_text())
        assert summary["metrics"]["frequency_hz"] == pytest.approx(float(r["frequency_hz"]), rel=1e-9)
        assert summary["steps"] == 15000 and summary["duration_s"] == 15.0
    assert fractions == sorted(fractions) and fractions[-1] == 1.0


def test_stiffer_main_springs_give_the_expected_physics(spring_sweep):
    _out, rows, _ = spring_sweep
    stroke = np.array([r["settled_stroke_m"] for r in rows])
    force = np.array([r["settled_force_N"] for r in rows])
    factor = np.array([r["factor"] for r in rows])
    freq = np.array([r["frequency_hz"] for r in rows])
    # a stiffer spring: less compression at rest, a stiffer (higher) main-force ringing, and the
    # aircraft stands higher, with the mains (behind the CG) less sunk: nose lower
    assert np.all(np.diff(stroke) < 0)
    assert np.all(np.diff(freq) > 0)
    assert np.all(np.diff([r["settled_h_cg_m"] for r in rows]) > 0)
    assert np.all(np.diff([r["settled_pitch_deg"] for r in rows]) < 0)
    # statics: the tricycle is statically determinate, so a main's load does not depend on its
    # spring except through the small pitch change (arm change ~ 1.2 m x 0.006 rad on a 4 m
    # wheelbase: 0.2 %)
    assert np.ptp(force) / force.mean() < 0.01
    # and the oleo is a spring with a preload: k (L0 - L) = F - F_threshold, so at a fixed load
    # the stroke scales as 1 / k
    preload = 2500.0   # bizjet.toml gear.left.oleo_threshold_N
    k = 623000.0 * factor
    assert k * stroke == pytest.approx(force - preload, rel=1e-3)
    assert stroke * factor == pytest.approx(np.full(3, stroke[1]), rel=0.01)


def test_failure_scenario_takes_the_simulation_path(tmp_path):
    sets = [("duration_s", 3.0)]
    rows = run_sweep(SCEN / "fail_oleo_spring_left.toml", ["aircraft.gear.left.c_oleo_N_s_per_m"],
                     [0.8, 1.0], tmp_path / "sw", sets=sets)
    assert [r["variant"] for r in rows] == ["f0.8", "f1"]
    info = json.loads((tmp_path / "sw" / "sweep.json").read_text())
    assert info["path"] == "simulation" and info["simulation_reason"] == "failures"
    for r in rows:
        d = tmp_path / "sw" / r["variant"]
        assert {f.name for f in d.iterdir()} == RUN_FILES
        summary = json.loads((d / "summary.json").read_text())
        assert summary["path"] == "simulation" and summary["failures"][0]["kind"] == "oleo_spring"
        assert set(summary["metrics"]) == set(metric_columns([])[3:])
    table = read_metrics(tmp_path / "sw" / "metrics.csv")
    assert list(table[0]) == metric_columns(["aircraft.gear.left.c_oleo_N_s_per_m"]) and len(table) == 2
    p = cli("run", SCEN / "fail_oleo_spring_left.toml", "--out", tmp_path / "run", "--quiet", "--set", "duration_s=3")
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "run" / "telemetry.csv").read_bytes() == (tmp_path / "sw" / "f1" / "telemetry.csv").read_bytes()


@pytest.mark.parametrize("args, expect", [
    (["--param", "aircraft.gear.left.no_such_key"], ["gear.left.no_such_key", "unknown"]),
    (["--param", "environment.nonsense"], ["environment.nonsense", "unknown"]),
    (["--param", "aircraft.gear.left.attach_b_m"], ["attach_b_m", "list"]),
    (["--param", "aircraft.gear.left.brake"], ["brake", "not a number"]),
    (["--param", "aircraft.gear.left.steerable"], ["steerable", "not a number"]),
    (["--param", "duration_s", "--factors", "0.5,fast"], ["--factors", "fast"]),
    (["--param", "duration_s", "--factors", ""], ["--factors", "empty"]),
    (["--param", "duration_s", "--factors", ","], ["--factors", "empty"]),
    (["--param", "duration_s", "--factors", "0,1"], ["factor", "> 0"]),
    (["--param", "duration_s", "--factors=-0.5,1"], ["factor", "-0.5", "> 0"]),
    (["--param", "duration_s", "--factors", "1,1"], ["factor", "twice"]),
    (["--param", "aircraft.gear.left.hub_min_m", "--factors", "1,1.2"], ["f1.2", "gear.left.hub_min_m"]),
    (["--param", "duration_s", "--strut", "tail"], ["--strut", "tail"]),
    (["--param", "duration_s", "--set", "aircraft.gear.nose.k_oleo_N_per_m=-1"], ["k_oleo_N_per_m", "-1"]),
    ([], ["--param"]),
])
def test_bad_input_exits_2_with_one_line(tmp_path, args, expect):
    p = cli("sweep", SCEN / "rest.toml", "--out", tmp_path / "sw", "--quiet", *args)
    assert p.returncode == 2, (p.stdout, p.stderr)
    err = p.stderr.strip()
    assert "Traceback" not in p.stderr and len(err.splitlines()) == 1, err
    for word in expect:
        assert word in err, err


def test_library_refuses_what_the_cli_refuses(tmp_path):
    with pytest.raises(ConfigError, match="is a list"):
        run_sweep(SCEN / "rest.toml", ["aircraft.gear.nose.sdl_angles_deg"], [1.0], tmp_path)
    with pytest.raises(ConfigError, match="no value to scale"):
        run_sweep(SCEN / "rest.toml", ["initial.sink_rate_mps"], [1.0], tmp_path)
    with pytest.raises(ConfigError, match="empty"):
        run_sweep(SCEN / "rest.toml", MAINS_K, [], tmp_path)
    with pytest.raises(ConfigError, match="at least one parameter"):
        run_sweep(SCEN / "rest.toml", [], [1.0], tmp_path)


def test_variant_names_are_unique_and_filesystem_safe():
    assert variant_names([0.75, 1.0, 1.25]) == ["f0.75", "f1", "f1.25"]
    close = list(np.linspace(0.5, 1.5, 100)) + [1.0 + 1e-9]
    names = variant_names(close)
    assert len(set(names)) == len(names)
    assert all(set(n) <= set("f0123456789.e-+") for n in names)


def test_cli_prints_a_table(tmp_path):
    p = cli("sweep", SCEN / "rest.toml", "--param", MAINS_K[0], "--factors", "0.9,1.1",
            "--out", tmp_path / "sw", "--set", "duration_s=1")
    assert p.returncode == 0, p.stderr
    lines = p.stdout.strip().splitlines()
    assert lines[0].split()[:2] == ["variant", "factor"] and lines[1].split()[0] == "f0.9"
    assert lines[2].split()[0] == "f1.1"


# --- the compiled %.10g ------------------------------------------------------------------------
EDGES = [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
         1e-5, 1e-4, 9.9999999995e-5, 0.00099999999995, 9999999999.5, 9999999999.4, 99999999995.0,
         1e10, 1e16, 1e22, 1e23, 1e-22, 1e-23, 0.1, 0.5, 2.5, 12345678905.0, 1234567890.5, 380.0,
         1.2345678905, -28500.0, 123456789.05, 1e100, 1e-100, 0.30000000000000004]


def test_fast_csv_matches_savetxt_on_edge_values():
    tab = np.array(EDGES * 3).reshape(-1, 3)
    assert fast_csv_bytes(tab) == telemetry.csv_text(tab).encode()


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True), min_size=1, max_size=60),
       st.integers(1, 6))
def test_fast_csv_matches_savetxt(values, width):
    tab = np.array(values[: len(values) // width * width] or values[:1] * width).reshape(-1, width)
    assert fast_csv_bytes(tab) == telemetry.csv_text(tab).encode()


def test_fast_csv_matches_savetxt_on_telemetry_like_values():
    rng = np.random.default_rng(11)
    tab = rng.normal(0.0, 1.0, (400, 8)) * 10.0 ** rng.integers(-12, 8, (400, 8))
    tab[::7, 3] = np.round(tab[::7, 3], 3)   # short decimals as well
    assert fast_csv_bytes(tab) == telemetry.csv_text(tab).encode()


def test_fast_csv_blocks_split_like_separate_tables():
    rng = np.random.default_rng(5)
    tabs = [rng.normal(0.0, 1e3, (n, 5)) for n in (3, 0, 1, 40)]
    assert fast_csv_blocks(tabs) == [telemetry.csv_text(t).encode() for t in tabs]


def test_formatter_steps_aside_if_csv_text_changes(monkeypatch):
    """Should telemetry.csv_text ever change its format, the sweep follows it, not the copy."""
    monkeypatch.setattr(telemetry, "csv_text", lambda tab: "".join("%.12g\n" % row[0] for row in tab))
    tab = np.array([[1.0 / 3.0, 2.0], [4.0, 5.0]])
    fmt = CsvFormatter()
    assert fmt([tab]) == [b"0.333333333333\n4\n"] and fmt.fast is False


def test_strut_option_measures_that_strut(tmp_path):
    rows = run_sweep(SCEN / "rest.toml", ["aircraft.gear.nose.k_oleo_N_per_m"], [0.8, 1.2], tmp_path,
                     strut="nose", sets=[("duration_s", 2.0)])
    for r in rows:
        assert r["strut"] == "nose"
        tel = telemetry.read_csv(tmp_path / r["variant"] / "telemetry.csv")
        # the recorded rows' largest (the file holds them to 10 significant digits)
        assert r["peak_strut_force_N"] == pytest.approx(tel["nose_oleo_force_N"].max(), rel=1e-9)
        assert r["peak_tire_force_N"] == pytest.approx(tel["nose_tire_force_N"].max(), rel=1e-9)
    # a stiffer nose oleo compresses less under the nose's (statically fixed) load
    assert rows[1]["settled_stroke_m"] < rows[0]["settled_stroke_m"]


@pytest.mark.parametrize("scenario, params", [
    ("rest.toml", MAINS_K),                                            # the batch path
    ("fail_shimmy_nose.toml", ["aircraft.gear.left.k_oleo_N_per_m"]),   # the simulation path
])
def test_metrics_only_writes_the_table_and_nothing_else(tmp_path, scenario, params):
    """``--metrics-only``: metrics.csv and sweep.json only, the same metrics as a full sweep."""
    sets = [a for s in DROP + ["duration_s=2.5"] for a in ("--set", s)] if scenario == "rest.toml" \
        else ["--set", "duration_s=2.5"]
    args = [SCEN / scenario, *[a for k in params for a in ("--param", k)], "--factors", "0.9,1", "--quiet", *sets]
    full = cli("sweep", *args, "--out", tmp_path / "full")
    assert full.returncode == 0, full.stderr
    only = cli("sweep", *args, "--out", tmp_path / "only", "--metrics-only")
    assert only.returncode == 0, only.stderr
    assert {f.name for f in (tmp_path / "only").iterdir()} == {"metrics.csv", "sweep.json"}
    assert (tmp_path / "only" / "metrics.csv").read_bytes() == (tmp_path / "full" / "metrics.csv").read_bytes()
    info = json.loads((tmp_path / "only" / "sweep.json").read_text())
    assert info["metrics_only"] is True and info["variants"] == ["f0.9", "f1"]
    rows = run_sweep(SCEN / scenario, params, [1.0], tmp_path / "api", sets=parse_set_args(sets[1::2]),
                     metrics_only=True)
    assert rows[0]["dir"] is None and not (tmp_path / "api" / "f1").exists()
    assert {f.name for f in (tmp_path / "api").iterdir()} == {"metrics.csv", "sweep.json"}


def test_a_sweep_of_a_scenario_in_memory_equals_the_files(tmp_path):
    """The designer's sweep: a Scenario built in memory (its aircraft a table, no file) gives the
    same metrics as the same scenario swept from its file."""
    from conftest import SCENARIOS
    from sim_core.scenario import load_scenario, scenario_from_dict
    from sim_core.sweep import run_sweep
    path = SCENARIOS / "rest.toml"
    sets = [("duration_s", 3.0)]
    base = load_scenario(path, sets)
    mem = scenario_from_dict(base.raw, "designer", aircraft_dict=base.aircraft_raw)
    key = "aircraft.gear.left.k_oleo_N_per_m"
    a = run_sweep(path, [key], [0.8, 1.2], tmp_path / "a", sets=sets, metrics_only=True)
    b = run_sweep(mem, [key], [0.8, 1.2], tmp_path / "b", metrics_only=True)
    strip = lambda rows: [{k: v for k, v in r.items() if k != "dir"} for r in rows]  # noqa: E731
    assert strip(a) == strip(b)
    assert (tmp_path / "a" / "metrics.csv").read_text() == (tmp_path / "b" / "metrics.csv").read_text()


@pytest.mark.parametrize("struts", [("nose", "left", "right"), ("nose_wheel", "main_left", "main")])
def test_table_columns_equal_the_full_tables(struts):
    """The metrics-only sweep's few columns (``telemetry.table_columns``) are the full table's
    values, bit for bit, whatever the strut names (underscores in them too)."""
    from sim_core.physics.kernel import record_width
    rng = np.random.default_rng(3)
    rows = rng.normal(size=(50, record_width(len(struts)))) * 10.0
    names = ["t_s", "theta_deg", "h_cg_m", "alt_m", "phi_deg", "psi_deg"] + \
        [f"{s}_{c}" for s in struts for c in ("oleo_force_N", "tire_force_N", "hub_dist_m", "wow")]
    full = telemetry.table(rows, struts, [False] * len(struts), 12.5)
    cols = telemetry.columns(struts)
    part = telemetry.table_columns(rows, struts, 12.5, names)
    for j, name in enumerate(names):
        assert np.array_equal(part[:, j], full[:, cols.index(name)], equal_nan=True), name
    for bad in ("x_m", f"{struts[0]}_failed", "wing_oleo_force_N"):
        with pytest.raises(KeyError):
            telemetry.table_columns(rows, struts, 12.5, [bad])


def _scan(rec, which, first, last, X, interval_s, bound, sources):
    """``sweep._scan_rows`` into new arrays, its answers for the variants ``which`` in order."""
    from sim_core.sweep import _scan_rows
    near = np.zeros(rec.shape[0], dtype=bool)
    small = np.zeros(rec.shape[0], dtype=bool)   # _scan_rows sets it for each of ``which``
    cols = np.full((rec.shape[0], rec.shape[1], sources.shape[0]), np.nan)
    _scan_rows(rec, which, first, last, X, interval_s, bound, sources, near, small, cols)
    return near[which], small[which], cols[which]


def test_scan_rows_takes_the_columns_and_flags_the_variants_with_rows_out_of_range():
    """``sweep._scan_rows``: the metrics' columns (and the Euler angles, from unit and non-unit
    quaternions) of every variant's rows of a launch, equal bit for bit to
    ``telemetry.table_columns`` of those rows alone, and for each variant whether all of its
    rows are below ``FINITE_TABLE_BOUND`` (then no telemetry row would be dropped). A huge
    value or a NaN outside a variant's rows of the launch does not count against it."""
    from sim_core.physics.kernel import record_width
    from sim_core.physics import layout as ix
    from sim_core.sweep import _metric_sources
    struts = ("nose", "left", "right")
    rng = np.random.default_rng(7)
    rec = rng.normal(size=(4, 40, record_width(3)))
    q = rec[:, :, 1 + ix.Q0:1 + ix.Q3 + 1]
    q[:, :30] /= np.linalg.norm(q[:, :30], axis=2, keepdims=True)   # the last rows' norms are not 1
    rec[:, :, 1 + ix.X_N] = 1000.0   # every centre far from the runway's edges
    rec[:, :, 1 + ix.X_E] = 0.0
    X = np.zeros((4, rec.shape[2] - 1))
    X[:, ix.X_N] = 1000.0
    first = np.array([0, 2, 5, 1])
    last = np.array([40, 9, 37, 4])
    rec[0, 3, 10] = 1e200        # inside variant 0's rows
    rec[1, 10, 10] = np.nan      # after variant 1's rows
    rec[2, 1, 4] = -1e300        # before variant 2's rows
    rec[3, 2, 7] = np.inf        # inside variant 3's rows
    names = _metric_sources("left") + ["phi_deg", "psi_deg", "nose_wow"]
    sources = telemetry.column_sources(struts, names)
    which = np.arange(4)
    for w in (which, np.array([0, 2, 3])):   # every variant launched, or some
        near, small, cols = _scan(rec, w, first[w], last[w], X, 0.01, telemetry.FINITE_TABLE_BOUND, sources)
        assert small.tolist() == [k in (1, 2) for k in w]
        assert not near.any()
        for q, k in enumerate(w):
            if small[q]:
                want = telemetry.table_columns(rec[k, first[k]:last[k]], struts, 0.0, names)
                assert np.array_equal(cols[q, first[k]:last[k]], want), k
    # the Euler angles over many rows, some quaternions far from unit norm (the pitch's clip)
    many = rng.normal(size=(2, 3000, record_width(3)))
    many[..., 1 + ix.X_N] = 1000.0
    many[..., 1 + ix.X_E] = 0.0
    many[1, :, 1 + ix.Q0:1 + ix.Q3 + 1] *= 3.0
    near, small, cols = _scan(many, np.arange(2), np.zeros(2, int), np.full(2, 3000), X[:2], 0.01,
                                     telemetry.FINITE_TABLE_BOUND, sources)
    assert small.all() and not near.any()
    for k in range(2):
        assert np.array_equal(cols[k], telemetry.table_columns(many[k], struts, 0.0, names))
    with pytest.raises(KeyError):
        telemetry.column_sources(struts, ["nose_failed"])


def _near_edge_by_numpy(rec, which, first, last, X, interval_s):
    """The near-edge rule of ``sweep._near_edge``'s docstring, written with numpy over every row:
    a centre (a row in first..last, or the state X) whose room to the nearest runway edge or end
    is not more than NEAR_EDGE_M + 2 x speed x interval + half NEAR_EDGE_ACCEL_MPS2 x interval
    squared (a non-finite value is near)."""
    from sim_core.conditions import RUNWAY_LENGTH_M, RUNWAY_WIDTH_M
    from sim_core.physics import layout as ix
    from sim_core.sweep import NEAR_EDGE_ACCEL_MPS2, NEAR_EDGE_M
    out = []
    for q, k in enumerate(which):
        rows = np.concatenate([rec[k, first[q]:last[q], 1:], X[k][None, :]])
        n, e = rows[:, ix.X_N], rows[:, ix.X_E]
        with np.errstate(all="ignore"):
            speed = np.sqrt(rows[:, ix.U] ** 2 + rows[:, ix.V] ** 2 + rows[:, ix.W] ** 2)
            room = np.minimum(np.minimum(n, RUNWAY_LENGTH_M - n), RUNWAY_WIDTH_M / 2 - np.abs(e))
            margin = NEAR_EDGE_M + 2.0 * speed * interval_s + 0.5 * NEAR_EDGE_ACCEL_MPS2 * interval_s ** 2
            out.append(bool(np.any(~(room > margin))))
    return out


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2 ** 32 - 1), st.sampled_from([0.01, 0.1]))
def test_near_edge_flags_the_variants_the_rule_says(seed, interval_s):
    """``sweep._near_edge`` (compiled) flags exactly the
    variants that the rule, written out with numpy, flags: centres spread over the runway and
    round its edges and ends, some moving fast, with NaNs and infinities among them, in the rows
    of the launch or outside them (which do not count)."""
    from sim_core.conditions import RUNWAY_LENGTH_M, RUNWAY_WIDTH_M
    from sim_core.physics import layout as ix
    from sim_core.physics.kernel import record_width
    from sim_core.sweep import _near_edge
    sources = telemetry.column_sources(("nose", "left", "right"), ["t_s", "theta_deg"])
    rng = np.random.default_rng(seed)
    nv, nr = 9, 7
    rec = rng.normal(size=(nv, nr, record_width(3)))
    X = rng.normal(size=(nv, rec.shape[2] - 1))
    for a in (rec[..., 1 + ix.X_N], X[..., ix.X_N]):
        a[...] = rng.uniform(-5.0, RUNWAY_LENGTH_M + 5.0, size=a.shape)
    for a in (rec[..., 1 + ix.X_E], X[..., ix.X_E]):
        a[...] = rng.uniform(-RUNWAY_WIDTH_M / 2 - 5.0, RUNWAY_WIDTH_M / 2 + 5.0, size=a.shape)
    for a in (rec[..., 1 + ix.U], X[..., ix.U]):
        a[...] = rng.choice([0.0, 1.0, 80.0], size=a.shape) * rng.normal(size=a.shape)
    # most centres well inside, so that both answers come up
    inside = rng.random(size=(nv, nr)) < 0.85
    rec[..., 1 + ix.X_N][inside] = RUNWAY_LENGTH_M / 2
    rec[..., 1 + ix.X_E][inside] = 0.0
    X[rng.random(nv) < 0.7, ix.X_N] = RUNWAY_LENGTH_M / 2
    X[:, ix.X_E] *= rng.random(nv) < 0.3
    for _ in range(2):
        rec[rng.integers(nv), rng.integers(nr), 1 + rng.choice([ix.X_N, ix.X_E, ix.V])] = rng.choice([np.nan, np.inf])
    first = rng.integers(0, nr, size=nv)
    last = np.minimum(nr, first + rng.integers(0, nr, size=nv))
    for which in (np.arange(nv), np.sort(rng.choice(nv, size=4, replace=False))):
        want = _near_edge_by_numpy(rec, which, first[which], last[which], X, interval_s)
        assert _near_edge(rec, which, first[which], last[which], X, interval_s).tolist() == want
        # the metrics-only sweep's one pass over the rows gives the same answer
        near, _small, _cols = _scan(rec, which, first[which], last[which], X, interval_s,
                                           telemetry.FINITE_TABLE_BOUND, sources)
        assert near.tolist() == want


def test_variants_read_the_aircraft_file_once_and_equal_the_scenarios_loaded_alone(tmp_path, monkeypatch):
    """``make_variants`` reads the scenario's aircraft file once for all variants; each variant
    is the scenario ``load_scenario`` gives with its values set, and owns its tables."""
    from sim_core import scenario as scenario_mod
    from sim_core.scenario import load_scenario
    from sim_core.sweep import make_variants
    reads = []
    real = scenario_mod.load_aircraft_dict
    monkeypatch.setattr(scenario_mod, "load_aircraft_dict", lambda *a: reads.append(a) or real(*a))
    sets = parse_set_args(DROP)
    variants = make_variants(SCEN / "rest.toml", MAINS_K, [0.5, 1.0, 1.5], tmp_path, sets)
    assert len(reads) == 1
    monkeypatch.setattr(scenario_mod, "load_aircraft_dict", real)
    for v in variants:
        alone = load_scenario(SCEN / "rest.toml", sets + list(v.values.items()))
        assert v.scenario == alone
        assert v.scenario.aircraft.gear[1].k_oleo_N_per_m == alone.aircraft.gear[1].k_oleo_N_per_m
    assert variants[0].scenario.aircraft.gear[1].k_oleo_N_per_m != variants[2].scenario.aircraft.gear[1].k_oleo_N_per_m
    variants[0].scenario.aircraft_raw["gear"]["left"]["k_oleo_N_per_m"] = -1.0   # its own copy
    assert variants[1].scenario.aircraft_raw["gear"]["left"]["k_oleo_N_per_m"] > 0
