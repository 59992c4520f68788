"""The headless runner's fixed interface (docs/architecture.md, docs/formats.md): outputs, exit
codes, messages, and the output contract of a run folder (``sim_core.contract``)."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT
from sim_core.contract import check_run_dir

SCEN = ROOT / "assets" / "scenarios"
# the team's external checker, beside the repository in the team's work tree (not in a plain clone):
# run in addition to the project's own check when it is there
EXTERNAL_CONTRACT = ROOT.parent / "shared" / "tools" / "check_contract.py"


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "sim_core", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd)


def test_run_writes_contract_outputs(tmp_path):
    out = tmp_path / "r"
    p = run("run", SCEN / "rest.toml", "--out", out, "--set", "duration_s=3", "--quiet")
    assert p.returncode == 0, p.stderr
    summary = json.loads((out / "summary.json").read_text())
    for key in ("duration_s", "steps", "wall_s", "rt_factor", "touchdown", "max_force_N", "failures", "final"):
        assert key in summary
    assert summary["duration_s"] == pytest.approx(3.0)
    assert summary["steps"] == 3000
    assert summary["final"]["t_s"] == pytest.approx(3.0)
    lines = (out / "telemetry.csv").read_text().splitlines()
    assert len(lines) == 1 + 301  # header, 100 Hz for 3 s including both ends
    assert check_run_dir(out, recorded=True) == []
    c = subprocess.run([sys.executable, "-m", "sim_core.contract", str(out)], capture_output=True, text=True,
                       cwd=ROOT)
    assert c.returncode == 0 and "contract ok" in c.stdout, c.stdout + c.stderr
    if EXTERNAL_CONTRACT.exists():
        c = subprocess.run([sys.executable, str(EXTERNAL_CONTRACT), str(out)], capture_output=True, text=True)
        assert c.returncode == 0 and "contract ok" in c.stdout, c.stdout


_KERNEL_LOADED_BEFORE_THE_CLOCK = """
import gc
from sim_core import simulation
from sim_core.physics import kernel
from sim_core.scenario import load_scenario
calls = []
def timed(*args):   # every call advance makes: the kernel must be compiled before a timed one
    calls.append((args[2], len(kernel.run_aircraft.signatures)))
    return kernel.run_aircraft(*args)
collect = gc.collect
def collected(*args):
    calls.append("gc")
    return collect(*args)
simulation.run_aircraft = timed
simulation.gc.collect = collected
sim = simulation.Simulation(load_scenario(%r))
sim.advance(50)
sim.advance(50)
assert calls[0] == (0, 0), calls            # the zero-step load, in a process that had not compiled it
rest = calls[2:] if %r else calls[1:]      # after a compilation, its garbage collected, then the clock
assert calls[1:2] == (["gc"] if %r else [(50, 1)]), calls
assert [c for c in rest if c[0] > 0] and all(c == (c[0], 1) for c in rest), calls
print("ok")
"""


def test_the_step_kernel_is_compiled_before_the_physics_clock_starts():
    """``rt_factor`` is the physics loop only (DESIGN: summary.json): before its first timed
    call ``Simulation.advance`` compiles or loads the stepping kernel with a zero-step call of the
    same argument types, so no timed call compiles (on a fresh install the first one took 144 s,
    and rest.toml's summary said 0.1x real time). A fresh process, so that nothing else compiled
    the kernel first."""
    script = _KERNEL_LOADED_BEFORE_THE_CLOCK % (str(SCEN / "rest.toml"), False, False)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0 and p.stdout.strip() == "ok", p.stderr[-2000:]


def test_a_compiling_kernel_load_collects_its_garbage_before_the_clock(tmp_path):
    """On a fresh install (an empty numba cache: a compilation of a few minutes) the load leaves
    millions of objects to the garbage collector; ``advance`` collects them before its first
    timed call, so that no full collection falls in ``physics_wall_s`` (a cold rest.toml timed
    52 ms of physics against 27 ms warm). With the cache warm, no collection is made (the test
    above)."""
    import os
    script = _KERNEL_LOADED_BEFORE_THE_CLOCK % (str(SCEN / "rest.toml"), True, True)
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "xdg"))
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=ROOT, env=env)
    assert p.returncode == 0 and p.stdout.strip() == "ok", p.stderr[-2000:]


def test_contract_check_finds_what_is_wrong(tmp_path):
    """The project's own contract check is not a rubber stamp: each kind of damage is named."""
    good = tmp_path / "good"
    p = run("run", SCEN / "fail_tire_blowout_nose.toml", "--out", good, "--set", "duration_s=2.5", "--quiet")
    assert p.returncode == 0, p.stderr
    assert check_run_dir(good) == []
    events = [json.loads(line) for line in (good / "events.jsonl").read_text().splitlines()]
    assert any(e["type"] == "failure" for e in events)

    def damaged(name, edit):
        d = tmp_path / name
        shutil.copytree(good, d)
        edit(d)
        return " | ".join(check_run_dir(d))

    def drop_column(d, col):
        lines = (d / "telemetry.csv").read_text().splitlines()
        head = lines[0].split(",")
        k = head.index(col)
        (d / "telemetry.csv").write_text("\n".join(",".join(v for j, v in enumerate(line.split(",")) if j != k)
                                                   for line in lines) + "\n")

    assert "gs_mps" in damaged("col", lambda d: drop_column(d, "gs_mps"))
    assert "nose_wow" in damaged("strut_col", lambda d: drop_column(d, "nose_wow"))

    def rename(d, old, new):
        t = d / "telemetry.csv"
        t.write_text(t.read_text().replace(old, new, 1))
    assert "SI unit" in damaged("unit", lambda d: rename(d, "thrust_N", "thrust"))

    def nan(d):
        t = d / "telemetry.csv"
        lines = t.read_text().splitlines()
        lines[2] = "nan," + lines[2].split(",", 1)[1]
        t.write_text("\n".join(lines) + "\n")
    assert "finite" in damaged("nan", nan)

    def bad_event(d):
        (d / "events.jsonl").write_text(json.dumps({"t_s": 0.0, "type": "failure", "strut": "nose"}) + "\n")
    assert "failure event lacks" in damaged("event", bad_event)

    def bad_summary(d):
        s = json.loads((d / "summary.json").read_text())
        del s["rt_factor"]
        s["max_force_N"].pop("left")
        (d / "summary.json").write_text(json.dumps(s))
    msg = damaged("summary", bad_summary)
    assert "rt_factor" in msg and "max_force_N" in msg
    assert "inputs.jsonl" in damaged("inputs", lambda d: (d / "inputs.jsonl").unlink())
    assert "no summary.json" in damaged("nosummary", lambda d: (d / "summary.json").unlink())


def test_set_overrides_aircraft_and_scenario_values(tmp_path):
    out = tmp_path / "r"
    p = run("run", SCEN / "rest.toml", "--out", out, "--quiet", "--set", "duration_s=2",
            "--set", "aircraft.gear.nose.k_oleo_N_per_m=18000", "--record-hz", "10")
    assert p.returncode == 0, p.stderr
    lines = (out / "telemetry.csv").read_text().splitlines()
    assert len(lines) == 1 + 21
    # a softer nose oleo lets the nose sink further than the calibrated 1.67 m
    header = lines[0].split(",")
    last = dict(zip(header, map(float, lines[-1].split(","))))
    assert last["nose_hub_dist_m"] < 1.66


@pytest.mark.parametrize("args, expect", [
    (["--set", "aircraft.gear.nose.tire_radius_m=-0.2"], ["gear.nose.tire_radius_m", "-0.2"]),
    (["--set", "aircraft.mass.mass_kg=-5"], ["mass.mass_kg", "-5"]),
    (["--set", "aircraft.gear.left.hub_min_m=1.2"], ["gear.left.hub_min_m", "1.2", "hub_unloaded_m"]),
    (["--set", "duration_s=abc"], ["duration_s", "abc"]),
    (["--set", "condition=moon"], ["condition", "moon"]),
    (["--set", "dt_s=0.01"], ["dt_s", "0.01", "too large"]),
    (["--set", "controls.throttle=2"], ["controls.throttle", "2"]),
    (["--set", "aircraft.gear.nose.wheel_mass_kg=0"], ["wheel_mass_kg", "0"]),
    (["--set", "nonsense=1"], ["nonsense"]),
    (["--set", "aircraft=no_such_plane"], ["no_such_plane"]),
    (["--set", "aircraft.gear.left.brake=\"both\""], ["brake", "both"]),
    (["--set", "aircraft.gear.left.k_oleo_N_per_m=\"stiff\""], ["k_oleo_N_per_m", "stiff"]),
])
def test_bad_input_exits_2_with_one_line(tmp_path, args, expect):
    p = run("run", SCEN / "rest.toml", "--out", tmp_path / "r", "--quiet", *args)
    assert p.returncode == 2, (p.stdout, p.stderr)
    err = p.stderr.strip()
    assert "Traceback" not in p.stderr and len(err.splitlines()) == 1, err
    for word in expect:
        assert word in err, err


@pytest.mark.parametrize("text, expect", [
    ("this is = not [ toml", "not valid TOML"),
    ("aircraft = 'bizjet'\nduration_s = -1\n", "duration_s"),
    ("aircraft = 'bizjet'\n[controls]\nflaps = 'half'\n", "controls.flaps"),
    ("aircraft = 'bizjet'\n[[failures]]\nstrut = 'left'\nkind = 'shimmy'\nseverity = 0.1\nfrequency_hz = 5.0\n", "shimmy"),
    ("aircraft = 'bizjet'\n[initial]\neuler_deg = [0, 1]\n", "initial.euler_deg"),
])
def test_bad_scenario_file(tmp_path, text, expect):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    p = run("run", f, "--out", tmp_path / "r", "--quiet")
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert str(f) in p.stderr and expect in p.stderr, p.stderr


def test_missing_file_and_bad_aircraft_file(tmp_path):
    p = run("run", tmp_path / "nope.toml", "--out", tmp_path / "r")
    assert p.returncode == 2 and "nope.toml" in p.stderr and "not found" in p.stderr
    ac = tmp_path / "plane.toml"
    ac.write_text((ROOT / "assets/aircraft/bizjet.toml").read_text().replace("mass_kg = 6218.0", "mass_kg = 'heavy'"))
    scen = tmp_path / "s.toml"
    scen.write_text(f"aircraft = '{ac}'\nduration_s = 1.0\n")
    p = run("run", scen, "--out", tmp_path / "r")
    assert p.returncode == 2 and str(ac) in p.stderr and "mass.mass_kg" in p.stderr and "heavy" in p.stderr


def test_identical_runs_are_byte_identical(tmp_path):
    outs = []
    for k in range(2):
        out = tmp_path / f"r{k}"
        p = run("run", SCEN / "half_thrust.toml", "--out", out, "--quiet", "--set", "duration_s=5")
        assert p.returncode == 0, p.stderr
        outs.append((out / "telemetry.csv").read_bytes())
    assert outs[0] == outs[1]


def test_replay_cli_reproduces_a_run(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    p = run("run", SCEN / "rest.toml", "--out", a, "--quiet", "--set", "duration_s=2", "--set", "controls.throttle=0.3")
    assert p.returncode == 0, p.stderr
    p = run("replay", a, "--out", b, "--quiet")
    assert p.returncode == 0, p.stderr
    assert (a / "telemetry.csv").read_bytes() == (b / "telemetry.csv").read_bytes()
    p = run("replay", tmp_path, "--out", tmp_path / "c")
    assert p.returncode == 2 and "scenario.toml" in p.stderr and "Traceback" not in p.stderr


def test_untrimmable_approach_is_refused_cleanly(tmp_path):
    p = run("run", SCEN / "short_approach.toml", "--out", tmp_path / "r", "--set", "initial.forward_speed_mps=40")
    assert p.returncode == 2 and "no trim" in p.stderr and "40" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.parametrize("kind", ["file", "readonly"])
def test_unwritable_out_folder_is_one_line_exit_2(tmp_path, kind):
    import os
    if kind == "file":
        out = tmp_path / "afile"
        out.write_text("x")
    else:
        if os.geteuid() == 0:
            out = Path("/proc/version") / "r"      # root writes anywhere a folder exists: use a non-folder
        else:
            ro = tmp_path / "ro"
            ro.mkdir()
            ro.chmod(0o500)
            out = ro / "r"
    p = run("run", SCEN / "rest.toml", "--out", out, "--set", "duration_s=1", "--quiet")
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr and len(p.stderr.strip().splitlines()) == 1
    assert str(out) in p.stderr and "cannot write" in p.stderr


def test_corrupt_record_json_is_one_line_exit_2(tmp_path):
    p = run("run", SCEN / "rest.toml", "--out", tmp_path / "r", "--set", "duration_s=1", "--quiet")
    assert p.returncode == 0
    (tmp_path / "r" / "record.json").write_text("{garbage")
    p = run("replay", tmp_path / "r", "--out", tmp_path / "re", "--quiet")
    assert p.returncode == 2 and "record.json" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.parametrize("hz,why", [(5000.0, "physics rate"), (1e-300, "less than one row")])
def test_record_rate_bounds_in_the_file(tmp_path, hz, why):
    scen = tmp_path / "s.toml"
    scen.write_text(f'aircraft = "bizjet"\nduration_s = 2.0\nrecord_hz = {hz!r}\n')
    p = run("run", scen, "--out", tmp_path / "r", "--quiet")
    assert p.returncode == 2 and why in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "r" / "telemetry.csv").exists()


@pytest.mark.parametrize("name", ["left,main", "no se", "x" * 40, "1st"])
def test_strut_names_must_be_identifiers(tmp_path, name):
    import tomllib
    import tomli_w
    from sim_core.assets import aircraft_path
    ac = tomllib.loads(aircraft_path("bizjet").read_text())
    ac["gear"][name] = ac["gear"].pop("nose")
    (tmp_path / "ac.toml").write_text(tomli_w.dumps(ac))
    (tmp_path / "s.toml").write_text('aircraft = "ac.toml"\nduration_s = 1.0\n')
    p = run("run", tmp_path / "s.toml", "--out", tmp_path / "r", "--quiet")
    assert p.returncode == 2 and "strut name" in p.stderr and "Traceback" not in p.stderr


class _FullDisk:
    """A file that takes ``n`` writes, then fails as a full disk does."""

    def __init__(self, fh, n):
        self.fh, self.n = fh, n

    def write(self, text):
        import errno
        if self.n <= 0:
            self.fh.write(text[: len(text) // 2])      # a partial line reaches the disk first
            self.fh.flush()
            raise OSError(errno.ENOSPC, "No space left on device")
        self.n -= 1
        return self.fh.write(text)

    def __getattr__(self, name):
        return getattr(self.fh, name)


def test_a_disk_filling_mid_run_stops_the_recording_cleanly(tmp_path):
    from sim_core.runner import RecordedRun
    from sim_core.scenario import load_scenario
    scen = load_scenario(SCEN / "rest.toml", [("duration_s", 3.0)])
    run = RecordedRun(scen, tmp_path / "r")
    run.rec._tel = _FullDisk(run.rec._tel, 3)
    run.run()
    summary = run.close()
    assert run.sim.step == scen.steps                    # the run went on to its end
    assert summary["complete"] is False and "No space left" in summary["recording_error"]
    text = (tmp_path / "r" / "telemetry.csv").read_text()
    assert text.endswith("\n") and len(text.splitlines()) > 1
    n = len(text.splitlines()[0].split(","))
    assert all(len(l.split(",")) == n for l in text.splitlines())     # no partial row
    saved = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert saved["complete"] is False


def test_a_recording_stops_at_its_size_cap_and_the_replay_says_so(tmp_path):
    from sim_core.runner import RecordedRun
    from sim_core.scenario import load_scenario
    scen = load_scenario(SCEN / "rest.toml", [("duration_s", 3.0)])
    cap = 20_000
    rec = RecordedRun(scen, tmp_path / "r", max_record_bytes=cap)
    rec.run()
    summary = rec.close()
    assert rec.sim.step == scen.steps                    # the run went on to its end
    assert summary["complete"] is False and "size cap" in summary["recording_error"]
    data = (tmp_path / "r" / "telemetry.csv").read_bytes()
    assert len(data) <= cap and data.endswith(b"\n")
    lines = data.decode().splitlines()
    n = len(lines[0].split(","))
    assert len(lines) > 2 and all(len(l.split(",")) == n for l in lines)     # whole rows only
    # the cap stops short of the run: a full recording of these 3 s is longer than the cap
    full = RecordedRun(scen, tmp_path / "full")
    full.run()
    assert full.close()["complete"] is True
    full_lines = (tmp_path / "full" / "telemetry.csv").read_text().splitlines()
    assert len(full_lines) > len(lines) and full_lines[:len(lines)] == lines
    p = run("replay", tmp_path / "r", "--out", tmp_path / "re")
    assert p.returncode == 0 and "size cap" in p.stderr
    assert (tmp_path / "re" / "telemetry.csv").read_text().splitlines() == lines


def test_replay_of_a_killed_run_says_so(tmp_path):
    p = run("run", SCEN / "rest.toml", "--out", tmp_path / "r", "--set", "duration_s=2", "--quiet")
    assert p.returncode == 0
    (tmp_path / "r" / "summary.json").unlink()            # as if killed before the end
    lines = (tmp_path / "r" / "telemetry.csv").read_text().splitlines()
    (tmp_path / "r" / "telemetry.csv").write_text("\n".join(lines[:120]) + "\n" + lines[120][:7])
    p = run("replay", tmp_path / "r", "--out", tmp_path / "re")
    assert p.returncode == 0 and "no summary.json" in p.stderr
    summ = json.loads((tmp_path / "re" / "summary.json").read_text())
    assert summ["replayed_incomplete_run"] and summ["duration_s"] == pytest.approx(float(lines[119].split(",")[0]))
    re_lines = (tmp_path / "re" / "telemetry.csv").read_text().splitlines()
    assert re_lines[:120] == lines[:120]                  # the same rows as far as it had recorded


def test_numerical_library_warnings_do_not_reach_the_user():
    """The CLI's entry silences numpy's floating-point warnings and numba's notes (the user gets
    one-line messages), unless a developer asked for warnings with -W."""
    code = ("import numpy as np, sys\n"
            "from sim_core.__main__ import quiet_numerical_warnings\n"
            "quiet_numerical_warnings()\n"
            "np.log(np.zeros(3)); np.ones(2) / np.zeros(2); np.nanmean(np.array([np.nan]))\n"
            "import warnings; warnings.warn('a user warning stays', UserWarning)\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0
    assert "encountered" not in p.stderr and "Mean of empty" not in p.stderr
    assert "a user warning stays" in p.stderr            # only the numerical ones are silenced
    p = subprocess.run([sys.executable, "-W", "always", "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert "divide by zero encountered" in p.stderr      # a developer's -W wins


def test_a_recorded_run_keeps_its_applied_commands_on_disk_not_in_memory(tmp_path):
    """A station run of hours at 30 Hz of controls must not hold every command twice: the ones
    written to inputs.jsonl leave the simulation's list, and the replay still has them all."""
    from sim_core.commands import SetControls
    from sim_core.runner import RecordedRun
    from sim_core.scenario import load_scenario
    scen = load_scenario(SCEN / "rest.toml", [("duration_s", 2.0)])
    rec = RecordedRun(scen, tmp_path / "r")
    for i in range(200):
        rec.apply(SetControls.of(throttle=(i % 10) / 10.0))
        rec.advance(10)
        assert len(rec.sim.inputs) == 0
    rec.close()
    lines = (tmp_path / "r" / "inputs.jsonl").read_text().splitlines()
    assert len(lines) == 200 and json.loads(lines[-1])["command"]["changes"] == {"throttle": 0.9}
    p = run("replay", tmp_path / "r", "--out", tmp_path / "re")
    assert p.returncode == 0
    assert (tmp_path / "re" / "telemetry.csv").read_bytes() == (tmp_path / "r" / "telemetry.csv").read_bytes()


def test_events_handed_on_can_be_forgotten_and_the_summary_still_counts_them(tmp_path):
    """The station's sim thread forgets events once it has published them (they are in
    events.jsonl): the summary's count and failure list still cover the whole run."""
    from sim_core.commands import InjectFailure, SetControls
    from sim_core.runner import RecordedRun
    from sim_core.scenario import load_scenario
    scen = load_scenario(SCEN / "half_thrust.toml", [("duration_s", 2.0)])
    rec = RecordedRun(scen, tmp_path / "r")
    for i in range(100):
        rec.apply(SetControls.of(steering=(i % 5) / 10.0))
        if i == 50:
            rec.apply(InjectFailure.of(strut="nose", kind="tire_loss"))
        rec.advance(10)
        rec.sim.forget_events(len(rec.sim.events))
        assert rec.sim.events == []
    summary = rec.close()
    lines = (tmp_path / "r" / "events.jsonl").read_text().splitlines()
    assert summary["events"] == len(lines) >= 102
    assert [f["kind"] for f in summary["failures"]] == ["tire_loss"]
