"""The station survives its own buttons (issue: usability): Stop then a control then Start gives a
new running run; the trainee's page cannot shut the station down; after a restart every slider
reads the sim's value; the Freeze box follows the F key."""
from __future__ import annotations

import time

import pytest

from sim_core.commands import SetControls
from sim_core.scenario import load_scenario
from support import PAGE_TIMEOUT_MS, ROOT, start_station


@pytest.fixture()
def station(tmp_path):
    st = start_station(load_scenario(ROOT / "assets/scenarios/rest.toml"), tmp_path / "runs")
    yield st
    st.shutdown()


def open_page(browser, port):
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.goto(f"http://127.0.0.1:{port}/?fixedDpr=0.25")
    page.get_by_text("Throttle", exact=True).first.wait_for(timeout=PAGE_TIMEOUT_MS)
    page.wait_for_timeout(1000)
    return page


def wait_until(page, pred, timeout_s=PAGE_TIMEOUT_MS / 1000):
    """Poll ``pred`` (which may read the page) until it holds or ``timeout_s`` of wall time pass."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        page.wait_for_timeout(100)
    return bool(pred())


def slider_value(page, label) -> float:
    return float(page.get_by_role("slider").nth(label).get_attribute("aria-valuenow"))


def test_stop_then_a_key_then_start_gives_a_running_new_run(station, browser):
    page = open_page(browser, station.ports[0])
    first = station.sim.frame.run.run_id
    page.get_by_role("button", name="Stop").click()
    assert wait_until(page, lambda: station.sim.frame.status == "stopped")
    page.mouse.click(400, 400)                       # focus the 3D view, not a widget
    page.keyboard.press("t")                         # a control after Stop: refused, not fatal
    page.wait_for_timeout(500)
    assert station.sim.is_alive()
    page.get_by_text("press Start", exact=False).first.wait_for(timeout=PAGE_TIMEOUT_MS)
    page.get_by_role("button", name="Start / Restart").click()
    assert wait_until(page, lambda: station.sim.frame.status == "running" and station.sim.frame.run.run_id != first)
    step = station.sim.frame.snap.step
    assert wait_until(page, lambda: station.sim.frame.snap.step > step + 500)
    page.close()


def test_trainee_page_cannot_shut_the_station_down(station, browser):
    page = open_page(browser, station.ports[0])
    assert page.get_by_role("button", name="Exit").count() == 0
    assert "shut down" not in page.inner_text("body").lower()
    inst = browser.new_page(viewport={"width": 1280, "height": 900})
    inst.goto(f"http://127.0.0.1:{station.ports[1]}/?fixedDpr=0.25")
    inst.get_by_role("button", name="Real-time failures").click(timeout=PAGE_TIMEOUT_MS)
    inst.get_by_role("button", name="Continue to the control module").wait_for(timeout=PAGE_TIMEOUT_MS)
    assert not station.stop_event.is_set()
    page.close()
    inst.close()


def test_after_a_restart_every_slider_reads_the_sims_value(station, browser):
    page = open_page(browser, station.ports[0])
    station.submit(SetControls.of(throttle=0.4, elevator=0.3, brake_left=0.5))
    assert wait_until(page, lambda: abs(slider_value(page, 0) - 0.4) < 1e-6)   # the frame moved the slider
    page.get_by_role("button", name="Start / Restart").click()
    assert wait_until(page, lambda: station.sim.frame.controls["throttle"] == 0.0)
    assert wait_until(page, lambda: all(slider_value(page, i) == 0.0 for i in range(7)))
    page.mouse.click(400, 400)
    page.keyboard.press("t")                        # one step up from the sim's 0, not from a stale 0.4
    assert wait_until(page, lambda: abs(station.sim.frame.controls["throttle"] - 0.05) < 1e-9)
    page.close()


def test_freeze_box_follows_the_f_key(station, browser):
    page = open_page(browser, station.ports[0])
    box = page.get_by_role("checkbox", name="Freeze")
    assert not box.is_checked()
    page.mouse.click(400, 400)
    page.keyboard.press("f")
    assert wait_until(page, lambda: station.sim.frame.status == "frozen")
    assert wait_until(page, lambda: box.is_checked())
    page.keyboard.press("f")
    assert wait_until(page, lambda: station.sim.frame.status == "running")
    assert wait_until(page, lambda: not box.is_checked())
    page.close()


def test_gamepad_in_the_trainee_page_reaches_the_recorded_inputs(station, browser):
    """The input page embedded in the trainee's panel: full aft stick on an emulated gamepad is
    recorded as elevator +1 (nose up) in inputs.jsonl, release as 0, through the same command
    path as the sliders."""
    import json
    from test_input_browser import FAKE_PAD, SET_AXIS
    ctx = browser.new_context(viewport={"width": 1280, "height": 800})
    ctx.add_init_script(FAKE_PAD)
    page = ctx.new_page()
    page.goto(f"http://127.0.0.1:{station.ports[0]}/?fixedDpr=0.25")
    page.wait_for_selector("iframe[title='Flight controls']", state="attached", timeout=PAGE_TIMEOUT_MS)
    frame = None
    want = f":{station.inputs.port}/"
    for _ in range(300):                       # the input page's frame, once its document loaded
        frame = next((f for f in page.frames if want in f.url), None)
        if frame is not None:
            break
        page.wait_for_timeout(100)
    assert frame is not None, [f.url for f in page.frames]
    frame.wait_for_function("() => window.__lgInput && window.__lgInput.clientId", timeout=PAGE_TIMEOUT_MS)
    run_dir = station.sim.run_dirs[-1]

    def elevators():
        lines = (run_dir / "inputs.jsonl").read_text().splitlines()
        return [json.loads(l)["command"].get("changes", {}).get("elevator") for l in lines]
    frame.evaluate(SET_AXIS, [1, 1.0])
    assert wait_until(page, lambda: 1.0 in elevators())
    assert wait_until(page, lambda: station.sim.frame.controls["elevator"] == 1.0)
    frame.evaluate(SET_AXIS, [1, 0.0])
    assert wait_until(page, lambda: elevators()[-1] == 0.0)
    ctx.close()


def test_held_brakes_release_to_the_pedals_before(station, browser):
    """B (hold) brakes fully; released, the brakes return to where the pilot had them. Read from
    the run's inputs.jsonl, every command in order: the hold lasts a quarter second, which a
    frame polled every 100 ms on a loaded machine can miss."""
    import json
    page = open_page(browser, station.ports[0])
    station.submit(SetControls.of(brake_left=0.2, brake_right=0.2))
    assert wait_until(page, lambda: station.sim.frame.controls["brake_left"] == 0.2)
    run_dir = station.sim.run_dirs[-1]

    def brakes():
        lines = (run_dir / "inputs.jsonl").read_text().splitlines()
        changes = [json.loads(l)["command"].get("changes", {}) for l in lines]
        return [(c["brake_left"], c.get("brake_right")) for c in changes if "brake_left" in c]
    assert brakes()[-1] == (0.2, 0.2)
    page.wait_for_timeout(300)
    page.mouse.click(400, 400)
    page.keyboard.press("b")
    assert wait_until(page, lambda: (1.0, 1.0) in brakes())
    held = brakes().index((1.0, 1.0))
    assert wait_until(page, lambda: (0.2, 0.2) in brakes()[held:]), brakes()
    assert wait_until(page, lambda: station.sim.frame.controls["brake_left"] == 0.2)
    assert station.sim.frame.controls["brake_right"] == 0.2
    page.close()
