"""The debrief page in a real browser (Debian Chromium): open a recorded run with a failure, jump
to the failure event and the instruments show the recorded values at that time (within one
record); scrub to the end and the stop position matches the telemetry."""
from __future__ import annotations

import re

import numpy as np
import pytest

from sim_core.commands import SetControls
from sim_core.runner import run_scenario
from sim_core.scenario import load_scenario
from sim_core.telemetry import read_csv
from station.debrief import DebriefView
from support import PAGE_TIMEOUT_MS, ROOT, free_port

RUN = "20261216-120000-runway"


@pytest.fixture(scope="module")
def debrief(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    # the right brake jams at 2.0 s while rolling at 20 m/s; the trainee brakes at 2.8 s
    scen = load_scenario(ROOT / "assets/scenarios/fail_brake_jam_right.toml", [("duration_s", 8.0)])
    run_scenario(scen, root / RUN, commands=[(2800, SetControls.of(brake_left=1.0, brake_right=1.0))])
    view = DebriefView(free_port(), root)
    yield view, root / RUN
    view.stop()


def number(text: str, label: str) -> float:
    m = re.search(r"(?<![A-Za-z])" + label + r"\s+([-+]?\d+(?:\.\d+)?)", text)
    assert m, f"{label!r} not in {text[:400]!r}"
    return float(m.group(1))


def test_debrief_jump_to_the_failure_and_scrub_to_the_end(debrief, browser, tmp_path):
    view, run_dir = debrief
    tel = read_csv(run_dir / "telemetry.csv")
    port = view.server.get_port()
    page = browser.new_page(viewport={"width": 1280, "height": 1000})
    page.goto(f"http://127.0.0.1:{port}/?fixedDpr=0.25")
    page.get_by_role("button", name="Open the run").wait_for(timeout=PAGE_TIMEOUT_MS)
    page.get_by_label("Run", exact=True).click()
    page.get_by_role("option", name=RUN, exact=True).click()
    page.get_by_role("button", name="Open the run").click()
    page.get_by_text(f"{RUN}").first.wait_for(timeout=PAGE_TIMEOUT_MS)
    page.wait_for_function("document.body.innerText.includes('FAIL') || document.body.innerText.includes('PASS')",
                           timeout=PAGE_TIMEOUT_MS)

    # jump to the failure from the event list
    page.get_by_label("Jump to event").click()
    page.get_by_role("option").filter(has_text="FAILURE").first.click()
    page.get_by_role("button", name="Jump", exact=True).click()
    page.wait_for_function("document.body.innerText.includes('(stopped)') && "
                           "/t\\s+2\\.0 s/.test(document.body.innerText)", timeout=PAGE_TIMEOUT_MS)
    page.wait_for_timeout(500)
    body = page.inner_text("body")
    page.screenshot(path=str(tmp_path / "debrief_failure.png"))
    t_fail = 2.0
    k = int(np.searchsorted(tel["t_s"], t_fail))
    rec = slice(max(0, k - 1), k + 2)                  # within one record of the failure
    assert number(body, "t") == pytest.approx(t_fail, abs=0.05)
    gs = number(body, "GS")
    assert tel["gs_mps"][rec].min() - 0.05 <= gs <= tel["gs_mps"][rec].max() + 0.05, (gs, tel["gs_mps"][rec])
    x = number(body, "Position x")
    assert tel["x_m"][rec].min() - 0.05 <= x <= tel["x_m"][rec].max() + 0.05
    assert "FAILURE Right main" in body                 # the event list, the instructor's view
    assert view.drawn_t == pytest.approx(t_fail, abs=1e-3)

    # scrub to the end of the timeline
    slider = page.get_by_role("slider").first
    slider.focus()
    page.keyboard.press("End")
    page.wait_for_function(f"document.body.innerText.includes('x {tel['x_m'][-1]:.1f} m')", timeout=PAGE_TIMEOUT_MS)
    body = page.inner_text("body")
    page.screenshot(path=str(tmp_path / "debrief_end.png"))
    assert number(body, "Position x") == pytest.approx(tel["x_m"][-1], abs=0.051)
    assert number(body, r"runway left\),\s+y") == pytest.approx(tel["y_m"][-1], abs=0.006)
    assert view.frame.snap.pos_ned_m[0] == pytest.approx(tel["x_m"][-1], abs=1e-6)
    assert view.frame.snap.gs_mps == pytest.approx(tel["gs_mps"][-1], abs=1e-6)
    page.close()
