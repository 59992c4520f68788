"""The classroom (``--seats N``, docs/classroom.md) without a browser: each seat its own sim and
run folder, commands reach only their seat (a trainee client's only the client's own seat), a
seat whose simulation raises or dies leaves the others running and shows on the overview, and
the headless seats record one folder each. No timing is asserted (shared machine)."""
from __future__ import annotations

import json
import subprocess
import sys
import time
from types import SimpleNamespace

import pytest

from conftest import ROOT, SCENARIOS
from support import free_port, start_station, wait_for as _wait_for
from sim_core.commands import InjectFailure, SetControls
from sim_core.failures import FailureSpec
from sim_core.scenario import load_scenario


def wait_for(pred, timeout=60.0):
    """A seat's thread may wait behind the others on the 2 shared cores: a minute by default."""
    return _wait_for(pred, timeout)


def lines(path):
    return [json.loads(l) for l in path.read_text().splitlines() if l.strip()]


@pytest.fixture
def classroom(tmp_path):
    st = start_station(load_scenario(SCENARIOS / "rest.toml"), tmp_path / "runs", seats=3, designer_port=None)
    assert wait_for(lambda: all(s.sim.frame is not None and s.sim.frame.status == "running"
                                for s in st.classroom.seats))
    yield st
    st.shutdown()


def steps(st):
    return [s.sim.frame.snap.step for s in st.classroom.seats]


def test_each_seat_has_its_own_sim_and_run_folder(classroom, tmp_path):
    seats = classroom.classroom.seats
    assert len({id(s.sim) for s in seats}) == 3 and len({id(s.bus) for s in seats}) == 3
    for k, s in enumerate(seats):
        run = s.sim.run_dirs[-1]
        assert run.parent == tmp_path / "runs" / f"seat-{k + 1}"
        assert (run / "inputs.jsonl").exists() and (run / "pacing.csv").exists()
    # the single-seat layout (record_dir/<run id>) is not used
    assert sorted(p.name for p in (tmp_path / "runs").iterdir()) == ["seat-1", "seat-2", "seat-3"]


def test_commands_reach_only_their_seat(classroom):
    st = classroom
    cr = st.classroom
    st.submit(SetControls.of(throttle=0.7), "operator", seat=1)
    st.submit(InjectFailure(FailureSpec(strut="left", kind="tire_loss")), "instructor", seat=2)
    assert wait_for(lambda: cr.seats[1].sim.frame.controls["throttle"] == 0.7), ([dict(s.sim.frame.controls) for s in cr.seats], [s.sim.errors for s in cr.seats], cr.seats[1].sim.commands.qsize())
    assert wait_for(lambda: cr.seats[2].sim.frame.active_failures)
    assert cr.seats[0].sim.frame.controls["throttle"] == 0.0 and cr.seats[2].sim.frame.controls["throttle"] == 0.0
    assert not cr.seats[0].sim.frame.active_failures and not cr.seats[1].sim.frame.active_failures
    # a classroom command without a seat, or with one that does not exist, goes nowhere
    for bad in (None, 3, -1):
        with pytest.raises(ValueError):
            st.submit(SetControls.of(throttle=1.0), "operator", seat=bad)
    # a trainee client's commands go to the client's seat, whatever it asks: the only path
    cr.seat_of[9001] = 2
    cr.submit_from_client(9001, SetControls.of(brake_left=0.4))
    cr.submit_from_client(9002, SetControls.of(brake_left=0.9))   # not seated: refused
    assert wait_for(lambda: cr.seats[2].sim.frame.controls["brake_left"] == 0.4)
    time.sleep(0.3)
    assert [s.sim.frame.controls["brake_left"] for s in cr.seats] == [0.0, 0.0, 0.4]
    for k, s in enumerate(cr.seats):
        inputs = lines(s.sim.run_dirs[-1] / "inputs.jsonl")
        kinds = [e["command"]["type"] for e in inputs]
        assert ("failure" in kinds) == (k == 2), (k, kinds)


def test_a_seat_whose_simulation_raises_leaves_the_others_running(classroom):
    st = classroom
    cr = st.classroom
    bad = cr.seats[1].sim

    def broken(n):
        raise RuntimeError("seat two exploded")
    bad._run.advance = broken
    assert wait_for(lambda: bad.frame.status == "error")
    before = steps(st)
    assert wait_for(lambda: all(a > b + 200 for i, (a, b) in enumerate(zip(steps(st), before)) if i != 1))
    assert bad.is_alive() and steps(st)[1] == before[1]
    # the overview (what the instructor's table shows) names the error on seat 2's row only
    assert wait_for(lambda: "seat two exploded" in cr.overview_rows()[1]["error"])
    rows = cr.overview_rows()
    assert rows[0]["error"] == rows[2]["error"] == "" and rows[1]["status"] == "error"
    md = cr.overview_md()
    assert "seat two exploded" in md.splitlines()[3] and "error" in md.splitlines()[3]


def test_a_dead_seat_thread_is_replaced_and_the_others_keep_theirs(classroom):
    cr = classroom.classroom
    old = [s.sim for s in cr.seats]
    old[2].stop_thread()                       # as if it had died
    assert wait_for(lambda: cr.seats[2].sim is not old[2] and cr.seats[2].sim.is_alive())
    assert cr.seats[0].sim is old[0] and cr.seats[1].sim is old[1]
    assert wait_for(lambda: cr.seats[2].bus.latest().status == "running")
    assert cr.seats[2].restarts == 1
    assert cr.seats[2].sim.run_dirs[-1].parent.name == "seat-3"
    assert wait_for(lambda: "restarted 1x" in cr.overview_rows()[2]["error"])


def test_apply_to_all_seats_starts_the_exercise_on_every_seat(classroom):
    st = classroom
    cr = st.classroom
    iv = st.instructor_view
    from station import flow as F
    with iv.lock:
        iv.flow.choose_mode("predetermined")
        iv.flow.choose_location("nose")
        iv.flow.choose_kind("tire_loss")
        iv.flow.load_failure()
    first = [s.sim.run_dirs[-1] for s in cr.seats]
    assert cr.apply_to_all(iv) == 3
    assert wait_for(lambda: all(s.sim.run_dirs[-1] != d for s, d in zip(cr.seats, first)))
    for s in cr.seats:
        scen = (s.sim.run_dirs[-1] / "scenario.toml").read_text()
        assert "tire_loss" in scen
        assert s.flow is iv.flow or s.flow.state == iv.flow.state
    assert iv.flow.state != F.MODE


def test_selecting_a_seat_points_the_instructor_at_it(classroom):
    st = classroom
    cr = st.classroom
    iv = st.instructor_view
    cr.select(2)
    assert wait_for(lambda: cr.applied == 2 and iv.seat == 2)
    assert iv.log is cr.seats[2].log and iv.flow is cr.seats[2].flow
    iv.submit(SetControls.of(throttle=0.3))
    assert wait_for(lambda: cr.seats[2].sim.frame.controls["throttle"] == 0.3)
    assert [s.sim.frame.controls["throttle"] for s in cr.seats[:2]] == [0.0, 0.0]


def test_headless_seats_record_one_folder_each(tmp_path):
    p = subprocess.run([sys.executable, "-m", "station", "--headless", "--seats", "2", "--duration", "2", "--fast",
                        "--record-dir", str(tmp_path)], capture_output=True, text=True, cwd=ROOT, timeout=180)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout.strip().splitlines()[-1])
    assert [s["seat"] for s in out["seats"]] == [1, 2] and out["errors"] == 0
    assert out["sim_s"] == pytest.approx(2.0)
    for k, s in enumerate(out["seats"]):
        run = tmp_path / f"seat-{k + 1}" / s["run_dir"].split("/")[-1]
        assert (run / "telemetry.csv").exists() and (run / "summary.json").exists()
    r = subprocess.run([sys.executable, "-m", "station", "--headless", "--seats", "0", "--duration", "2",
                        "--record-dir", str(tmp_path / "x")], capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert r.returncode == 2 and "--seats" in r.stderr


def test_one_seat_is_todays_station(tmp_path):
    st = start_station(load_scenario(SCENARIOS / "rest.toml"), tmp_path, designer_port=None)
    try:
        assert st.classroom is None and st.panel is not None
        assert wait_for(lambda: st.sim.run_dirs and st.sim.run_dirs[-1].parent == tmp_path)
        st.submit(SetControls.of(throttle=0.2), "operator", seat=0)
        with pytest.raises(ValueError):
            st.submit(SetControls.of(throttle=0.2), "operator", seat=1)
    finally:
        st.shutdown()


def test_ghosts_show_the_other_seats_only_when_asked(classroom):
    from station.classroom import Ghosts

    class Handle(SimpleNamespace):
        pass

    class Scene:
        def __init__(self):
            self.nodes = {}

        def add_frame(self, name, **kw):
            self.nodes[name] = Handle(visible=kw.get("visible", True), position=None, wxyz=None)
            return self.nodes[name]

        def add_box(self, name, *a, **kw):
            self.nodes[name] = Handle()

        def add_label(self, name, *a, **kw):
            self.nodes[name] = Handle()
    cr = classroom.classroom
    assert wait_for(lambda: all(s.latest is not None and s.latest.snap is not None for s in cr.seats))
    scene = Scene()
    g = Ghosts(scene, 3)
    frames = [scene.nodes[f"/ghosts/seat-{k}"] for k in (1, 2, 3)]
    g.update(cr.seats, own=1, show=False)
    assert [f.visible for f in frames] == [False, False, False]
    g.update(cr.seats, own=1, show=True)
    assert [f.visible for f in frames] == [True, False, True]      # never the own aircraft
    assert frames[0].position is not None and frames[2].wxyz is not None
    g.update(cr.seats, own=1, show=False)
    assert [f.visible for f in frames] == [False, False, False]


def test_the_input_page_flies_the_seat_of_its_capability_only(tmp_path):
    """A classroom page's joystick page carries its seat's capability (?seat=): its controls reach
    that seat's sim; a page with none, or a made-up one, moves nothing."""
    from websockets.sync.client import connect
    st = start_station(load_scenario(SCENARIOS / "rest.toml"), tmp_path / "runs", seats=2, designer_port=None,
                       input_port=0)
    try:
        cr = st.classroom
        assert wait_for(lambda: all(s.sim.frame is not None and s.sim.frame.status == "running" for s in cr.seats))
        # what a seated trainee's panel embeds
        html = st.inputs.embed_html(240, seat=cr.seats[1].input_token)
        assert f"seat={cr.seats[1].input_token}" in html and cr.seats[0].input_token not in html

        def fly(seat_query, throttle):
            ws = connect(f"ws://127.0.0.1:{st.inputs.port}/ws{seat_query}")
            assert json.loads(ws.recv(timeout=5))["type"] == "hello"
            ws.send(json.dumps({"type": "controls", "values": {"throttle": throttle}}))
            return ws
        a = fly(f"?seat={cr.seats[1].input_token}", 0.6)
        assert wait_for(lambda: cr.seats[1].sim.frame.controls["throttle"] == 0.6)
        b = fly("", 0.9)                                    # no capability
        c = fly("?seat=not-a-seat", 0.8)                    # a made-up one
        time.sleep(1.0)
        assert [s.sim.frame.controls["throttle"] for s in cr.seats] == [0.0, 0.6]
        # a blowout on seat 2 shakes seat 2's pages only (the kick through the stick)
        d = fly(f"?seat={cr.seats[0].input_token}", 0.0)
        st.submit(InjectFailure(FailureSpec(strut="nose", kind="tire_blowout", severity=0.3)), "instructor", seat=1)

        def rumbles(ws, seconds):
            got, t_end = [], time.monotonic() + seconds
            while time.monotonic() < t_end:
                try:
                    m = json.loads(ws.recv(timeout=max(0.01, t_end - time.monotonic())))
                except TimeoutError:
                    break
                if m.get("type") == "rumble":
                    got.append(m)
            return got
        assert rumbles(a, 20.0), "seat 2's page felt no blowout"
        assert not rumbles(d, 1.0) and not rumbles(b, 0.2), "another seat's page was shaken"
        for ws in (a, b, c, d):
            ws.close()
    finally:
        st.shutdown()


def test_each_seat_has_its_own_trainee_debrief_and_releases(tmp_path):
    """A seat's trainee debrief lists its own folder and only the runs released to that seat; the
    instructor's debrief follows the selected seat, so a release goes to that seat's trainee
    only, even when two seats' runs have the same id (started in the same second)."""
    st = start_station(load_scenario(SCENARIOS / "rest.toml"), tmp_path / "runs", seats=2, designer_port=None,
                       debrief_port=free_port(), trainee_debrief_port=free_port())
    try:
        cr = st.classroom
        a, b = cr.seats
        assert wait_for(lambda: all(s.sim.frame is not None and s.sim.run_dirs for s in cr.seats))
        assert a.debrief is not b.debrief and a.releases is not b.releases
        assert a.debrief.trainee and b.debrief.trainee and not st.debrief.trainee
        assert (a.debrief.record_dir, b.debrief.record_dir) == (a.record_dir, b.record_dir)
        assert a.debrief.server.get_port() != b.debrief.server.get_port()
        assert st.trainee_debriefs == [a.debrief, b.debrief]
        assert st.debrief.record_dir == a.record_dir and st.debrief.releases is a.releases
        cr.select(1)
        assert wait_for(lambda: cr.applied == 1)
        assert st.debrief.record_dir == b.record_dir and st.debrief.releases is b.releases
        run_id = b.sim.run_dirs[-1].name
        st.debrief.release(run_id)
        assert run_id in b.releases and run_id not in a.releases
        assert b.debrief.released == (run_id,) and a.debrief.released == ()
    finally:
        st.shutdown()


def test_browser_drops_are_counted_on_the_seat_of_the_page_that_sent_them(classroom):
    """A guard's rate-limit drops (station/guard.py) are recorded as ``commands_dropped`` on a sim
    thread: a seated trainee page's on its seat's, the instructor page's on the selected seat's,
    an unseated page's on seat 1's."""
    st = classroom
    cr = st.classroom
    cr.seat_of[9101] = 1   # a trainee page on seat 2; 9102 has no seat
    cr.selected = 2        # the instructor works on seat 3
    before = [s.sim.dropped for s in cr.seats]
    trainee, instructor = st.guards["trainee"], st.guards["instructor"]
    for g, sent in ((trainee, {9101: 5, 9102: 2}), (instructor, {4242: 3})):
        for client_id, n in sent.items():
            for _ in range(n):
                g._drop(client_id, "rate:gui")
        g._report(client_id)   # the report the guard's loop makes at most once a second
        assert g.take_rate_limited() == (0, {})   # all of them reported, once
    got = [s.sim.dropped - b for s, b in zip(cr.seats, before)]
    assert got == [2, 5, 3], got
    # each seat's thread records its own drops in its own run
    assert wait_for(lambda: all(s.sim._dropped_logged == s.sim.dropped for s in cr.seats))
