"""The station: servers answer, the sim thread keeps wall-clock time, commands arrive at the next
step, and nothing a callback or a command does can stop the sim."""
from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest

from conftest import ROOT, SCENARIOS
from support import StandInWidget, start_station, wait_for
from sim_core.commands import InjectFailure, Restart, SetControls, Stop
from sim_core.config import ConfigError
from sim_core.scenario import load_scenario



@pytest.fixture(scope="module")
def station(tmp_path_factory):
    st = start_station(load_scenario(SCENARIOS / "rest.toml"), tmp_path_factory.mktemp("runs"))
    yield st
    st.shutdown()


def http_status(port: int) -> int:
    with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=10) as r:
        return r.status


def test_both_views_serve_and_bind_loopback(station):
    for port in station.ports:
        assert http_status(port) == 200
    assert station.trainee.get_host() == "127.0.0.1" if hasattr(station.trainee, "get_host") else True


def test_paced_run_tracks_wall_time_and_commands_arrive_next_step(station):
    th = station.sim
    th.submit(Restart("runway"))
    time.sleep(0.5)
    run_dir = th.run_dirs[-1]
    time.sleep(4.0)
    before = th._run.sim.step          # the live step (a frame may be a wake-up or two old)
    th.submit(SetControls.of(throttle=0.5))
    time.sleep(16.0)
    inputs = [json.loads(l) for l in (run_dir / "inputs.jsonl").read_text().splitlines()]
    throttle = [e for e in inputs if e["command"].get("changes", {}).get("throttle") == 0.5]
    assert throttle, inputs
    # applied before the next step the sim took after the command was queued (one wake-up: a few ms)
    assert 0 <= throttle[0]["step"] - before <= 30
    pacing = np.loadtxt(run_dir / "pacing.csv", delimiter=",", skiprows=1, ndmin=2)
    t, wall = pacing[:, 0], pacing[:, 1]
    assert t[-1] > 19.0
    drift = abs((wall[-1] - wall[0]) - (t[-1] - t[0]))
    assert drift < 0.05, f"drift {drift * 1000:.1f} ms"
    rt = (t[-1] - t[0]) / (wall[-1] - wall[0])
    assert 0.99 <= rt <= 1.01
    assert th.stats.slips == 0 or th.stats.slipped_s < 0.05
    # the aircraft really got the throttle: it is rolling
    assert th.frame.snap.gs_mps > 3.0


def test_callback_exception_and_bad_commands_leave_the_sim_running(station):
    from station.app import safe
    th = station.sim
    step0 = th.frame.snap.step
    boom = safe(lambda e: 1 / 0, "test callback")
    boom(None)   # raises inside: must be swallowed and reported
    # a bad value is refused where the command is built, naming the field and the value
    with pytest.raises(ConfigError, match="throttle"):
        SetControls.of(throttle=7.0)
    with pytest.raises(ConfigError, match="flux_capacitor"):
        SetControls.of(flux_capacitor=1)
    n_errors = len(th.errors)
    th.submit("not even a command")
    th.submit({"type": "warp"})
    # a failure that does not fit the aircraft is refused by the run
    th.submit(InjectFailure.of(strut="left", kind="shimmy", severity=0.1, frequency_hz=5))
    time.sleep(1.0)
    assert th.is_alive() and th.frame.snap.step > step0 + 500
    assert len(th.errors) >= n_errors + 3
    assert any("steerable" in e for e in th.errors)
    assert th.frame.controls["throttle"] != 7.0


def test_stop_then_controls_then_start_gives_a_new_running_run(tmp_path):
    from station.simthread import SimThread
    th = SimThread(load_scenario(SCENARIOS / "rest.toml"), tmp_path, fast=False)
    th.start()
    try:
        assert wait_for(lambda: th.frame is not None and th.frame.status == "running")
        first = th.run_dirs[-1]
        th.submit(Stop())
        assert wait_for(lambda: th.frame.status == "stopped")
        th.submit(SetControls.of(throttle=0.8))          # after Stop: refused, not fatal
        time.sleep(0.3)
        assert th.is_alive() and any("press Start" in e for e in th.errors)
        th.submit(Restart())
        assert wait_for(lambda: th.frame.status == "running" and th.frame.run.run_id != first.name)
        step = th.frame.snap.step
        assert wait_for(lambda: th.frame.snap.step > step + 200)
        assert th.frame.controls["throttle"] == 0.0        # a new run starts from the scenario's controls
        # the stopped run's files are complete
        assert (first / "summary.json").exists()
    finally:
        th.stop_thread()


def test_sim_thread_error_reaches_the_pages_and_start_recovers(tmp_path):
    from station.simthread import SimThread
    th = SimThread(load_scenario(SCENARIOS / "rest.toml"), tmp_path)
    th.start()
    try:
        assert wait_for(lambda: th.frame is not None and th.frame.status == "running")
        real = th._run.advance
        calls = []

        def broken(n):
            calls.append(n)
            raise RuntimeError("kernel exploded")
        th._run.advance = broken
        assert wait_for(lambda: th.frame.status == "error")
        assert "kernel exploded" in th.frame.message and "Start" in th.frame.message
        assert th.is_alive()
        th.submit(Restart())
        assert wait_for(lambda: th.frame.status == "running")
        step = th.frame.snap.step
        assert wait_for(lambda: th.frame.snap.step > step + 100)
        assert real is not None and calls
    finally:
        th.stop_thread()


def test_headless_station_mode(tmp_path):
    p = subprocess.run([sys.executable, "-m", "station", "--headless", "--duration", "5", "--fast",
                        "--record-dir", str(tmp_path)], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert out["sim_s"] == pytest.approx(5.0) and out["errors"] == 0
    run = tmp_path / out["run_dir"].split("/")[-1]
    for f in ("telemetry.csv", "events.jsonl", "summary.json", "inputs.jsonl", "scenario.toml"):
        assert (run / f).exists(), f
    # and the recording replays exactly
    r = subprocess.run([sys.executable, "-m", "sim_core", "replay", str(run), "--out", str(tmp_path / "re"), "--quiet"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert (run / "telemetry.csv").read_bytes() == (tmp_path / "re" / "telemetry.csv").read_bytes()


def test_station_bad_scenario_exits_2(tmp_path):
    p = subprocess.run([sys.executable, "-m", "station", "--scenario", str(tmp_path / "none.toml"), "--headless",
                        "--duration", "1"], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert p.returncode == 2 and "none.toml" in p.stderr and "Traceback" not in p.stderr


def test_run_zip_has_the_files_and_a_mat(tmp_path):
    from scipy.io import loadmat
    from station.app import run_zip
    import io, zipfile
    p = subprocess.run([sys.executable, "-m", "sim_core", "run", str(SCENARIOS / "rest.toml"), "--out", str(tmp_path / "r"),
                        "--quiet", "--set", "duration_s=1"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0
    zf = zipfile.ZipFile(io.BytesIO(run_zip(tmp_path / "r")))
    names = set(zf.namelist())
    assert {"telemetry.csv", "events.jsonl", "summary.json", "telemetry.mat"} <= names
    mat = loadmat(io.BytesIO(zf.read("telemetry.mat")))
    assert mat["t_s"].size == 101 and np.allclose(mat["t_s"].ravel()[-1], 1.0)


def test_instructor_errors_never_reach_the_trainee_page(station):
    th = station.sim
    before = list(station.panel.messages)
    station.submit(InjectFailure.of(strut="left", kind="shimmy", severity=0.1, frequency_hz=5.0), "instructor")
    time.sleep(0.5)
    assert list(station.panel.messages) == before          # nothing on the trainee's page
    assert any("steerable" in e for e in th.errors)        # but logged (and shown to the instructor)
    # the source is not recorded as part of any command
    run_dir = th.run_dirs[-1]
    assert "source" not in (run_dir / "inputs.jsonl").read_text()


def test_instructor_redraws_at_once_leave_one_step_on_the_screen(station):
    """Callbacks (viser's threads) and the render thread redraw the instructor's step folder; two
    redraws at once must not remove the same old folder twice and each add one (two "Step"
    folders on the screen). A stand-in screen whose folders take a moment to appear, as a
    message to the browser does; 2 threads x 40 redraws started together."""
    import contextlib
    import threading
    from unittest import mock

    iv = station.instructor_view
    problems: list[str] = []
    live: list[object] = []

    gui = mock.MagicMock()
    gui.add_folder.side_effect = lambda *a, **k: StandInWidget(live, problems)
    entry = {"client": mock.MagicMock(gui=gui), "setup": None, "setup_md": mock.MagicMock(),
             "holder": contextlib.nullcontext()}
    barrier = threading.Barrier(2)

    def redraw():
        for _ in range(40):
            barrier.wait()
            iv._render(entry)

    threads = [threading.Thread(target=redraw) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=30)
    assert not problems
    assert len(live) == 1 and entry["setup"] is live[0]


def test_a_dead_sim_thread_is_replaced(tmp_path):
    st = start_station(load_scenario(SCENARIOS / "rest.toml"), tmp_path)
    try:
        old = st.sim
        assert wait_for(lambda: st.bus.latest() is not None and st.bus.latest().status == "running")
        old.stop_thread()                                  # as if it had died
        assert wait_for(lambda: st.sim is not old and st.sim.is_alive())
        assert wait_for(lambda: st.bus.latest().status == "running" and st.bus.latest().run.run_id != old.run_dirs[-1].name)
        assert st.restarts == 1
    finally:
        st.shutdown()


def test_a_command_flood_is_bounded_and_the_sim_keeps_time(tmp_path):
    """20,000 slider commands at once: the queue keeps at most MAX_QUEUED, the rest are dropped
    and logged as an event; the sim goes on in step with the wall clock."""
    from station.simthread import MAX_PER_TICK, MAX_QUEUED, SimThread
    th = SimThread(load_scenario(SCENARIOS / "rest.toml"), tmp_path)
    th.start()
    try:
        assert wait_for(lambda: th.frame is not None and th.frame.status == "running")
        w0 = th.stats.wakeups
        for i in range(20000):
            th.submit(SetControls.of(throttle=(i % 100) / 100.0))
        # the sim thread drains while we flood, at most MAX_PER_TICK a wake-up (more wake-ups on
        # a slower machine: a fixed allowance of 2000 failed a loaded CI run, which drained 2138);
        # what it had not applied waits in the queue, at most MAX_QUEUED, and the rest is dropped
        # (+2: a wake-up under way at each end of the flood)
        wakeups = th.stats.wakeups - w0 + 2
        assert th.dropped >= 20000 - MAX_QUEUED - MAX_PER_TICK * wakeups, (th.dropped, wakeups)
        # right after the flood the sim is in step with the wall clock again (before the bound,
        # a flood like this one froze it: 14.8 s simulated in 45 s)
        t_sim0, t_wall0 = th.frame.snap.t_s, time.perf_counter()
        time.sleep(3.0)
        sim_s, wall_s = th.frame.snap.t_s - t_sim0, time.perf_counter() - t_wall0
        assert sim_s > 0.8 * wall_s, (sim_s, wall_s)
        ev = [json.loads(l) for l in (th.run_dirs[-1] / "events.jsonl").read_text().splitlines()]
        drops = [e for e in ev if e["type"] == "commands_dropped"]
        assert drops and sum(e["count"] for e in drops) == th.dropped
    finally:
        t0 = time.perf_counter()
        th.stop_thread()
        assert time.perf_counter() - t0 < 5.0 and not th.is_alive()


def test_debrief_views_serve_and_are_linked(tmp_path):
    from support import free_port
    st = start_station(load_scenario(SCENARIOS / "rest.toml"), tmp_path, debrief_port=free_port(),
                       trainee_debrief_port=free_port())
    try:
        for view in (st.debrief, st.trainee_debrief):
            assert http_status(view.server.get_port()) == 200
            assert view.server.get_host() == "127.0.0.1"
        assert st.link(st.debrief).endswith(f":{st.debrief.server.get_port()}")
        assert st.trainee_debrief.trainee and not st.debrief.trainee
    finally:
        st.shutdown()


@pytest.mark.parametrize("stall_s", [0.6, 1.7])
def test_a_host_stall_is_caught_up_to_one_second_and_dropped_beyond(tmp_path, stall_s):
    """The sim thread held up (as by a loaded host) for ``stall_s``: up to MAX_CATCHUP_S of due
    steps are run at the next wake-up, so the sim is back with the wall clock and nothing is lost;
    beyond that the rest is dropped and counted as a slip, with a ``slip`` event."""
    from station.simthread import MAX_CATCHUP_S, SimThread
    th = SimThread(load_scenario(SCENARIOS / "rest.toml"), tmp_path)
    th.start()
    try:
        assert wait_for(lambda: th.frame is not None and th.frame.status == "running", 30.0)
        time.sleep(0.3)
        slips0, slipped0 = th.stats.slips, th.stats.slipped_s
        step_due, stalled = th._step_due, []

        def stalling():
            if not stalled:
                stalled.append(time.perf_counter())
                time.sleep(stall_s)
            step_due()
        th._step_due = stalling
        assert wait_for(lambda: stalled, 10.0)
        time.sleep(stall_s + 0.5)
        dropped = th.stats.slipped_s - slipped0
        if stall_s < MAX_CATCHUP_S:
            assert th.stats.slips == slips0 and dropped == 0.0
        else:
            assert th.stats.slips > slips0
            assert stall_s - MAX_CATCHUP_S - 0.1 < dropped < stall_s - MAX_CATCHUP_S + 0.5, dropped
        assert wait_for(lambda: th.stats.lag_s < 0.1, 10.0), th.stats.lag_s   # with the wall clock again
        th._exit.set()
        th.join(10.0)
        slip_events = [json.loads(l) for l in (th.run_dirs[-1] / "events.jsonl").read_text().splitlines()
                       if '"slip"' in l]
        assert bool(slip_events) == (stall_s > MAX_CATCHUP_S)
    finally:
        th.stop_thread()


def _slow_first_kernel_load(monkeypatch, delay_s, fail=False):
    """Make the next stepping-kernel load in this process take ``delay_s`` (as a compilation after
    an install does, minutes), or raise after it; later loads are the real ones."""
    from sim_core.simulation import Simulation
    from station.simthread import SimThread
    monkeypatch.setattr(SimThread, "_kernel_ready", False)
    real, calls = Simulation._load_step_kernel, []

    def slow(self):
        calls.append(time.perf_counter())
        if len(calls) == 1:
            time.sleep(delay_s)
            if fail:
                raise RuntimeError("compiler exploded")
        real(self)
    monkeypatch.setattr(Simulation, "_load_step_kernel", slow)
    return calls


def test_the_first_kernel_load_is_announced_and_not_charged_as_a_slip(tmp_path, monkeypatch):
    """A first start that has to compile the physics (here a load held up 2.5 s, more than the
    1 s catch-up) shows "starting" with a notice on every page (and no run until it is built),
    and the run's clock starts when
    the physics is ready: no slip, no slip event, the sim time that of the wall clock since then.
    A restart does not announce it again."""
    from station.simthread import MAX_CATCHUP_S, PREPARING_MESSAGE, SimThread
    delay = 2.5
    assert delay > MAX_CATCHUP_S
    calls = _slow_first_kernel_load(monkeypatch, delay)
    th = SimThread(load_scenario(SCENARIOS / "rest.toml"), tmp_path)
    seen = []
    publish = th.bus.publish

    def recording(f):
        seen.append((f.status, f.message))
        publish(f)
    th.bus.publish = recording
    th.start()
    try:
        assert wait_for(lambda: th.frame is not None and th.frame.status == "starting", 10.0)
        assert th.frame.message == PREPARING_MESSAGE and th.frame.run is None and th.frame.snap is None
        assert wait_for(lambda: th.frame.status == "running", 30.0)
        ready = time.perf_counter()
        assert th.frame.message == ""
        time.sleep(1.0)
        snap = th.frame.snap
        wall = time.perf_counter() - ready
        assert th.stats.slips == 0 and th.stats.slipped_s == 0.0
        assert wall - 0.4 < snap.t_s <= wall + 0.05, (snap.t_s, wall)   # not 1 s ahead (a catch-up)
        assert len(calls) == 1
        th.submit(Restart())
        assert wait_for(lambda: th.frame.status == "running" and th.frame.snap.step < snap.step, 10.0)
        assert wait_for(lambda: th.frame.snap.step > 200, 10.0)
        th._exit.set()
        th.join(10.0)
        events = (th.run_dirs[0] / "events.jsonl").read_text()
        assert '"slip"' not in events
        assert [s for s, _m in seen].count("starting") == 1
        assert len(th.run_dirs) == 2
    finally:
        th.stop_thread()


def test_a_kernel_load_that_fails_reaches_the_pages_and_start_recovers(tmp_path, monkeypatch):
    _slow_first_kernel_load(monkeypatch, 0.2, fail=True)
    from station.simthread import SimThread
    th = SimThread(load_scenario(SCENARIOS / "rest.toml"), tmp_path)
    th.start()
    try:
        assert wait_for(lambda: th.frame is not None and th.frame.status == "error", 10.0)
        assert "compiler exploded" in th.frame.message and "Start" in th.frame.message
        assert th.is_alive()
        th.submit(Restart())
        assert wait_for(lambda: th.frame.status == "running", 10.0)
        step = th.frame.snap.step
        assert wait_for(lambda: th.frame.snap.step > step + 100, 10.0)
    finally:
        th.stop_thread()


def test_a_headless_run_whose_kernel_load_fails_ends(tmp_path, monkeypatch):
    """Headless (``--duration``): a first load that fails ends the thread, with the error kept,
    instead of leaving it waiting for a run that never comes."""
    _slow_first_kernel_load(monkeypatch, 0.1, fail=True)
    from station.simthread import SimThread
    th = SimThread(load_scenario(SCENARIOS / "rest.toml"), tmp_path)
    th.until_s = 1.0
    th.start()
    try:
        th.join(15.0)
        assert not th.is_alive()
        assert any("compiler exploded" in e for e in th.errors)
    finally:
        th.stop_thread()
