"""The instructor's view in a real browser: real-time and predetermined failures reach the sim
at the right step, lesson uploads are checked, and the token gate refuses a wrong token."""
from __future__ import annotations

import json

import pytest

from sim_core.scenario import load_scenario, scenario_from_dict
from support import PAGE_TIMEOUT_MS, ROOT, start_station


def make_station(tmp_path, scen, require_token=None):
    return start_station(scen, tmp_path / "runs", require_token=require_token)


def events(run_dir):
    return [json.loads(l) for l in (run_dir / "events.jsonl").read_text().splitlines() if l.strip()]


def pick(page, label, option):
    page.get_by_label(label).click()
    page.get_by_role("option", name=option, exact=True).click()


def open_instructor(browser, st):
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.goto(f"http://127.0.0.1:{st.ports[1]}/?fixedDpr=0.25")
    return page


def test_realtime_nose_blowout_reaches_the_sim_within_two_steps(browser, tmp_path):
    st = make_station(tmp_path, load_scenario(ROOT / "assets/scenarios/half_thrust.toml"))
    try:
        page = open_instructor(browser, st)
        page.get_by_role("button", name="Real-time failures").click(timeout=PAGE_TIMEOUT_MS)
        page.get_by_role("button", name="Continue to the control module").click()
        pick(page, "Failure location", "Nose")
        pick(page, "Failure type", "Tire blowout")
        page.wait_for_timeout(300)
        page.get_by_role("button", name="Load failure (now)").click()
        page.wait_for_timeout(1500)
        run_dir = st.sim.run_dirs[-1]
        ev = events(run_dir)
        fail = [e for e in ev if e["type"] == "failure"]
        cmds = [json.loads(l) for l in (run_dir / "inputs.jsonl").read_text().splitlines()]
        assert fail and fail[0]["kind"] == "tire_blowout" and fail[0]["strut"] == "nose" and fail[0]["trigger"] == "now"
        step_cmd = [c for c in cmds if c["command"]["type"] == "failure"][0]["step"]
        assert abs(fail[0]["t_s"] / 0.001 - step_cmd) <= 2
        assert st.sim.frame.snap.gs_mps > 1.0        # it was rolling
        # the event log shows it
        page.wait_for_timeout(500)
        assert "FAILURE Nose: Tire blowout" in page.inner_text("body")
        # no silent re-selection: the type is to be chosen again, a second click injects nothing
        assert page.get_by_role("button", name="Load failure (now)").count() == 0
        page.close()
    finally:
        st.shutdown()


def test_predetermined_failure_two_seconds_after_touchdown(browser, tmp_path):
    # a landing that starts just above the runway, so the touchdown comes at once
    scen = scenario_from_dict({"aircraft": "bizjet", "duration_s": 60.0,
                               "initial": {"wheel_height_m": 0.05, "euler_deg": [0.0, 4.0, 0.0],
                                           "forward_speed_mps": 60.0, "sink_rate_mps": 0.4},
                               "controls": {"flaps": "landing"}}, ROOT / "assets/scenarios/x.toml")
    st = make_station(tmp_path, scen)
    try:
        page = open_instructor(browser, st)
        page.get_by_role("button", name="Predetermined failures").click(timeout=PAGE_TIMEOUT_MS)
        page.get_by_role("button", name="Nose").click()
        pick(page, "Failure type", "Tire lost")
        page.get_by_role("button", name="Load failure", exact=True).click()
        page.get_by_role("button", name="Continue to the trigger").click()
        pick(page, "Trigger", "seconds after touchdown")
        page.wait_for_timeout(300)
        page.get_by_role("button", name="Continue to the flight condition").click()
        page.get_by_role("button", name="Continue to the control module").click()
        page.get_by_role("button", name="Start / Restart").click()
        page.wait_for_timeout(5000)
        run_dir = st.sim.run_dirs[-1]
        ev = events(run_dir)
        td = [e for e in ev if e["type"] == "touchdown"]
        fail = [e for e in ev if e["type"] == "failure" and e["kind"] == "tire_loss"]
        assert td and fail, ev
        assert fail[0]["trigger"] == "after_contact"
        assert abs(fail[0]["t_s"] - (td[0]["t_s"] + 2.0)) <= 0.001 + 1e-9
        page.close()
    finally:
        st.shutdown()


def test_lesson_upload_is_checked(browser, tmp_path):
    st = make_station(tmp_path, load_scenario(ROOT / "assets/scenarios/rest.toml"))
    try:
        page = open_instructor(browser, st)
        page.get_by_role("button", name="Predetermined failures").click(timeout=PAGE_TIMEOUT_MS)
        page.get_by_role("button", name="No predetermined failure").click()
        page.get_by_role("button", name="Continue to the flight condition").click()
        page.get_by_role("button", name="Continue to the control module").click()
        bad = tmp_path / "bad.toml"
        bad.write_text("[[failures]]\nstrut = 'left'\nkind = 'shimmy'\nseverity = 0.1\nfrequency_hz = 5.0\n")
        page.locator("input[type=file]").set_input_files(str(bad))
        page.get_by_text("steerable", exact=False).first.wait_for(timeout=PAGE_TIMEOUT_MS)
        huge = tmp_path / "huge.toml"
        huge.write_text("# " + "x" * 400_000 + "\n")
        page.locator("input[type=file]").set_input_files(str(huge))
        page.get_by_text("at most 256 KiB", exact=False).first.wait_for(timeout=PAGE_TIMEOUT_MS)
        assert st.instructor_view.flow.loaded == []       # nothing changed
        assert st.sim.is_alive()
        good = tmp_path / "good.toml"
        good.write_text("[[failures]]\nstrut = 'left'\nkind = 'oleo_spring'\nseverity = 0.5\n")
        page.locator("input[type=file]").set_input_files(str(good))
        page.get_by_text("Lesson loaded", exact=False).first.wait_for(timeout=PAGE_TIMEOUT_MS)
        assert [f.kind for f in st.instructor_view.flow.loaded] == ["oleo_spring"]
        page.close()
    finally:
        st.shutdown()


def test_token_gate_refuses_a_wrong_token(browser, tmp_path):
    st = make_station(tmp_path, load_scenario(ROOT / "assets/scenarios/rest.toml"), require_token=True)
    try:
        page = open_instructor(browser, st)
        box = page.get_by_role("dialog").locator("input").first
        box.wait_for(timeout=PAGE_TIMEOUT_MS)
        box.fill("not-the-token")
        page.get_by_role("button", name="Enter").click()
        page.get_by_text("Access refused", exact=False).first.wait_for(timeout=PAGE_TIMEOUT_MS)
        assert st.instructor_view.refused == 1
        assert "Predetermined failures" not in page.inner_text("body")
        assert "Exercise" not in page.inner_text("body")
        # no scene reaches a client before its token: the instructor port has no shared scene,
        # and this client has none of its own yet
        assert len(st.scenes) == 1 and not st.instructor_view.clients
        box.fill(st.instructor_view.token)
        page.get_by_role("button", name="Enter").click()       # at once: too soon, not tried
        page.get_by_text("Wait a second", exact=False).first.wait_for(timeout=PAGE_TIMEOUT_MS)
        assert st.instructor_view.refused == 1
        page.wait_for_timeout(1200)
        page.get_by_role("button", name="Enter").click()
        page.get_by_role("button", name="Real-time failures").wait_for(timeout=PAGE_TIMEOUT_MS)
        assert [e.get("scene") is not None for e in st.instructor_view.clients.values()] == [True]
        page.close()
    finally:
        st.shutdown()


def test_runway_and_wind_change_live_and_go_into_the_next_start(browser, tmp_path):
    """The instructor's "Runway and wind" panel: Apply now changes the running aircraft's runway
    (an event in the log and in events.jsonl); with "Use at Start" ticked, Start begins a run
    whose scenario has that runway."""
    import time
    st = make_station(tmp_path, load_scenario(ROOT / "assets/scenarios/half_thrust.toml"))
    try:
        page = open_instructor(browser, st)
        page.get_by_role("button", name="Real-time failures").click(timeout=PAGE_TIMEOUT_MS)
        page.get_by_role("button", name="Continue to the control module").click()
        page.get_by_text("Runway and wind", exact=True).first.click()
        pick(page, "Runway surface", "ice")
        page.wait_for_timeout(300)
        page.get_by_role("button", name="Apply now").click()
        run_dir = st.sim.run_dirs[-1]
        t0 = time.time()
        while time.time() - t0 < 10:
            rw = [e for e in events(run_dir) if e["type"] == "command" and e.get("action") == "runway"]
            if rw:
                break
            time.sleep(0.1)
        assert rw and "ice" in rw[0]["text"]
        wind = [e for e in events(run_dir) if e["type"] == "command" and e.get("action") == "wind"]
        assert wind                                             # the wind is set with it
        page.get_by_text("RUNWAY now", exact=False).first.wait_for(timeout=PAGE_TIMEOUT_MS)   # the event log
        page.get_by_text("Now:", exact=False).first.wait_for(timeout=PAGE_TIMEOUT_MS)
        assert "ice" in st.sim.frame.runway.describe()
        # into the next Start
        page.get_by_label("Use at Start and in lessons").check()
        page.wait_for_timeout(500)
        n = len(st.sim.run_dirs)
        page.get_by_role("button", name="Start / Restart").click()
        t0 = time.time()
        while time.time() - t0 < 10 and len(st.sim.run_dirs) == n:
            time.sleep(0.1)
        assert len(st.sim.run_dirs) == n + 1
        scen = load_scenario(st.sim.run_dirs[-1] / "scenario.toml")
        assert scen.runway.describe() == rw[0]["text"]
        page.close()
    finally:
        st.shutdown()
