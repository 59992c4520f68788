"""The debrief's logic (station/debrief.py) without a browser: the run table of good, old,
truncated, live and broken folders; the recorded state at any time (interpolated, never
extrapolated); stepping, events, plots; and the view driven by hand on a real viser server."""
from __future__ import annotations

import os
import shutil
import time

import numpy as np
import pytest

from sim_core.commands import SetControls
from sim_core.report import read_run
from sim_core.runner import run_scenario
from sim_core.scenario import load_scenario
from sim_core.telemetry import read_csv
from station.debrief import DebriefRun, DebriefView, Releases, list_runs, runs_md

from conftest import SCENARIOS
from support import StandInWidget, free_port

RUN = "20261216-120000-runway"


@pytest.fixture(scope="module")
def record_dir(tmp_path_factory):
    """A record folder: a run with a failure and the trainee's brake and gear actions, a
    truncated copy, a live copy, an old-format copy, and two folders that are no runs."""
    root = tmp_path_factory.mktemp("runs")
    scen = load_scenario(SCENARIOS / "fail_brake_jam_right.toml", [("duration_s", 5.0)])
    run_scenario(scen, root / RUN, commands=[(2800, SetControls.of(brake_left=1.0)),
                                             (2850, SetControls.of(brake_left=0.9)),
                                             (4000, SetControls.of(gear_down=False))])
    text = (root / RUN / "telemetry.csv").read_text()
    old = time.time() - 120
    for name, keep in (("20261216-110000-runway", ("events.jsonl", "scenario.toml", "aircraft.toml")),
                       ("20261216-130000-runway", ("events.jsonl", "scenario.toml", "aircraft.toml")),
                       ("20261216-100000-runway", ("events.jsonl", "summary.json"))):
        d = root / name
        d.mkdir()
        for f in keep:
            shutil.copy(root / RUN / f, d / f)
        (d / "telemetry.csv").write_text(text[: len(text) // 2 + 11] if name != "20261216-100000-runway" else text)
    for f in (root / "20261216-110000-runway").iterdir():      # truncated: old files
        os.utime(f, (old, old))
    (root / "notes").mkdir()
    (root / "20261216-090000-runway").mkdir()
    (root / "20261216-090000-runway" / "telemetry.csv").write_text("")
    for f in (root / "20261216-090000-runway").iterdir():
        os.utime(f, (old, old))
    return root


def test_run_table_describes_every_folder_and_never_raises(record_dir):
    rows = {r.run_id: r for r in list_runs(record_dir)}
    assert rows[RUN].state == "complete" and rows[RUN].failures == "Right main brake jam"
    assert rows[RUN].condition == "runway" and rows[RUN].date == "2026-12-16 12:00:00"
    assert rows["20261216-110000-runway"].state == "truncated"
    assert "did not end cleanly" in rows["20261216-110000-runway"].message
    assert "last row incomplete" in rows["20261216-110000-runway"].message
    assert rows["20261216-130000-runway"].state == "live" and rows["20261216-130000-runway"].outcome == "live"
    assert rows["20261216-100000-runway"].state == "old"
    assert "older recording format" in rows["20261216-100000-runway"].message
    assert rows["notes"].state == "broken" and "no telemetry.csv" in rows["notes"].message
    assert rows["20261216-090000-runway"].state == "broken"
    md = runs_md(list(rows.values()))
    assert all(name in md for name in rows)
    assert list_runs(record_dir / "nope") == []


def test_the_state_at_t_is_the_recorded_state(record_dir):
    run = DebriefRun(read_run(record_dir / RUN))
    tel = read_csv(record_dir / RUN / "telemetry.csv")
    k = 123
    f = run.frame_at(tel["t_s"][k])
    assert f.snap.pos_ned_m[0] == pytest.approx(tel["x_m"][k], abs=1e-9)
    assert f.snap.gs_mps == pytest.approx(tel["gs_mps"][k], abs=1e-9)
    # halfway between two records: linear
    tm = 0.5 * (tel["t_s"][k] + tel["t_s"][k + 1])
    assert run.frame_at(tm).snap.pos_ned_m[0] == pytest.approx(0.5 * (tel["x_m"][k] + tel["x_m"][k + 1]))
    # never extrapolated
    assert run.frame_at(run.end + 10).snap.pos_ned_m[0] == pytest.approx(tel["x_m"][-1])
    assert run.frame_at(-5).snap.pos_ned_m[0] == pytest.approx(tel["x_m"][0])
    # failures active from their event on
    right = lambda fr: next(s for s in fr.snap.struts if s.name == "right")  # noqa: E731
    assert not right(run.frame_at(1.99)).failed and right(run.frame_at(2.01)).failed
    # a record back and forth
    t = tel["t_s"][k]
    assert run.step(t, 1) == pytest.approx(tel["t_s"][k + 1])
    assert run.step(t, -1) == pytest.approx(tel["t_s"][k - 1])
    assert run.step(tm, -1) == pytest.approx(tel["t_s"][k]) and run.step(tm, 1) == pytest.approx(tel["t_s"][k + 1])
    assert run.step(run.end, 5) == run.end and run.step(run.start, -1) == run.start


def test_events_to_jump_to_marks_plots_and_report(record_dir):
    run = DebriefRun(read_run(record_dir / RUN))
    labels = [lab for _t, lab, _ty in run.jumps]
    fail = next(lab for lab in labels if "FAILURE" in lab)
    assert run.jump_time(fail) == pytest.approx(2.0, abs=0.001)
    brakes = [lab for lab in labels if "brake_left" in lab]
    assert len(brakes) == 1, labels          # the 2.80 s and 2.85 s inputs are one burst
    assert any("gear_down False" in lab for lab in labels)
    assert len(set(labels)) == len(labels)
    assert any(isinstance(m, tuple) and m[1] == "failure" for m in run.marks())
    lab, arrays = run.plot("strut forces", 2.5)
    assert lab[-1] == "now" and len({len(a) for a in arrays}) == 1
    x, now = arrays[0], arrays[-1]
    assert np.all(np.diff(x) >= 0) and np.all(x[now > 0] == 2.5)
    rep = run.report()
    react = next(r for r in rep["criteria"] if r["name"].startswith("reaction_"))
    assert react["value"] == pytest.approx(0.8, abs=0.001)
    assert (record_dir / RUN / "report.json").exists()
    assert "Overall" in run.report_md()


def test_view_plays_jumps_scrubs_and_releases(record_dir):
    releases = Releases()
    seen = []
    releases.on_change = seen.append
    view = DebriefView(free_port(), record_dir, releases=releases, start_thread=False)
    trainee = DebriefView(free_port(), record_dir, releases=releases, trainee=True, start_thread=False)
    try:
        assert RUN in view.gui_runs.content and "truncated" in view.gui_runs.content
        assert trainee.refresh() == [] and trainee.open(RUN) is None
        run = view.open(RUN)
        tel = read_csv(record_dir / RUN / "telemetry.csv")
        view.jump(next(lab for _t, lab, _ty in run.jumps if "FAILURE" in lab))
        assert view.tick(0.0) and view.drawn_t == pytest.approx(2.0, abs=0.001)
        assert "**t**     2.0 s" in view.gui_instruments.content
        view.seek(1e9)
        view.tick(0.0)
        assert view.frame.snap.pos_ned_m[0] == pytest.approx(tel["x_m"][-1])
        assert f"x {tel['x_m'][-1]:.1f} m" in view.gui_where.content
        view.set_speed(4.0)
        view.seek(1.0)
        view.set_playing(True)
        view.tick(0.0)
        view.tick(0.25)
        assert view.t == pytest.approx(2.0, abs=1e-6)        # 0.25 s of wall time at 4x
        view.tick(100.0)
        assert view.t == pytest.approx(run.end) and not view.playing
        view.step(-1)
        assert view.t == pytest.approx(run.step(run.end, -1))
        # a bad folder gives a message, never an exception
        assert view.open("notes") is None and "cannot open notes" in view.gui_message.content
        # releasing the run to the trainee
        view.release(RUN)
        assert view.released == (RUN,) and seen == [RUN]
        assert [r.run_id for r in trainee.refresh()] == [RUN]
        assert trainee.open(RUN) is not None
    finally:
        view.stop()
        trainee.stop()


def test_run_table_cache_and_callbacks_that_cannot_raise(record_dir, tmp_path):
    cache: dict = {}
    first = {r.run_id: r for r in list_runs(record_dir, cache)}
    again = {r.run_id: r for r in list_runs(record_dir, cache)}
    assert again[RUN] is first[RUN]                           # unchanged folder: not read again
    assert again["20261216-130000-runway"] is not first["20261216-130000-runway"]   # live: read again
    view = DebriefView(free_port(), tmp_path, start_thread=False)
    try:
        assert "no recorded runs" in view.gui_runs.content
        for fn in (lambda: view.jump("nothing"), lambda: view.step(1), lambda: view.seek(3.0),
                   lambda: view.set_playing(True), lambda: view.tick(0.1)):
            fn()                                              # no run open: nothing happens
        assert view.export() is None
        from station.debrief import _safe
        notes = []
        _safe(lambda e: 1 / 0, "boom", notes.append)(None)    # a failing callback is reported, not raised
        assert notes and "boom failed" in notes[0]
    finally:
        view.stop()


def test_two_opens_at_once_leave_one_timeline_on_the_screen(tmp_path):
    """viser runs callbacks on several threads: two opens at once (a double click on "Open the
    run") each replace the timeline slider. They must not remove the same old slider twice and
    each add one (two timelines on the screen). A stand-in slider that takes a moment to appear,
    as a message to the browser does; 2 threads x 40 swaps started together."""
    import threading
    from types import SimpleNamespace
    from unittest import mock

    view = DebriefView(free_port(), tmp_path, start_thread=False)
    problems: list[str] = []
    live: list[object] = []

    run = SimpleNamespace(start=0.0, end=10.0, record_dt=0.01, marks=lambda: ())
    barrier = threading.Barrier(2)

    def swap():
        try:
            for _ in range(40):
                barrier.wait(timeout=10)
                view._make_slider(run)
        except Exception as exc:   # viser refuses a folder entered from two threads at once
            problems.append(repr(exc))
            barrier.abort()

    try:
        with mock.patch.object(view.server.gui, "add_slider",
                               side_effect=lambda *a, **k: StandInWidget(live, problems)):
            threads = [threading.Thread(target=swap) for _ in range(2)]
            for t in threads:
                t.start()
            for t in threads:
                t.join(timeout=30)
        assert not problems
        assert not any(t.is_alive() for t in threads)
        assert len(live) == 1 and view.gui_time is live[0]
    finally:
        view.stop()


def test_a_recording_that_stopped_early_is_truncated(record_dir, tmp_path):
    import json
    d = tmp_path / "20261216-080000-runway"
    shutil.copytree(record_dir / RUN, d)
    s = json.loads((d / "summary.json").read_text())
    s.update(complete=False, recording_error="No space left on device")
    (d / "summary.json").write_text(json.dumps(s))
    row = next(r for r in list_runs(tmp_path) if r.run_id == d.name)
    assert row.state == "truncated" and "No space left" in row.message
    data = read_run(d)
    assert data.state == "truncated" and data.playable and "stopped early" in data.problems[0]
