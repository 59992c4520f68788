"""The trainee's page in a real browser (Debian Chromium, software WebGL): the 3D view draws,
the throttle moves the aircraft, and the page offers no failure controls."""
from __future__ import annotations

import io
import json
import time

import numpy as np
import pytest

from sim_core.scenario import load_scenario
from sim_core.telemetry import read_csv
from support import PAGE_TIMEOUT_MS, ROOT, start_station


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    st = start_station(load_scenario(ROOT / "assets/scenarios/rest.toml"), tmp_path_factory.mktemp("runs"))
    yield st
    st.shutdown()


def canvas_is_drawn(png: bytes) -> bool:
    from PIL import Image
    img = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    # a drawn 3D view has sky, grass, runway: many colours, not one flat fill
    return img.std() > 15.0 and len(np.unique((img // 32).reshape(-1, 3), axis=0)) > 8


def test_trainee_page_draws_and_throttle_accelerates(station, browser, tmp_path):
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.goto(f"http://127.0.0.1:{station.ports[0]}/?fixedDpr=0.5")
    page.wait_for_selector("canvas", timeout=PAGE_TIMEOUT_MS)
    page.get_by_text("Throttle", exact=True).first.wait_for(timeout=PAGE_TIMEOUT_MS)
    page.wait_for_timeout(3000)
    canvas = page.locator("canvas").first
    shot = canvas.screenshot()
    (tmp_path / "trainee_start.png").write_bytes(shot)
    assert canvas_is_drawn(shot), "the 3D canvas is blank"

    run_dir = station.sim.run_dirs[-1]
    gs_before = station.sim.frame.snap.gs_mps
    thumb = page.get_by_role("slider").first      # the throttle is the first slider of the panel

    def full_throttle_recorded():
        inputs = [json.loads(l) for l in (run_dir / "inputs.jsonl").read_text().splitlines()]
        return any(e["command"].get("changes", {}).get("throttle") == 1.0 for e in inputs), inputs

    # full throttle: End on the focused slider; on a loaded machine the page may not have
    # taken the key yet (the slider still being set up), so it is pressed again, up to 4 times
    recorded, inputs = False, []
    for _ in range(4):
        thumb.focus()
        page.keyboard.press("End")
        deadline = time.monotonic() + 8.0
        while not recorded and time.monotonic() < deadline:
            page.wait_for_timeout(250)
            recorded, inputs = full_throttle_recorded()
        if recorded:
            break
    assert recorded, inputs
    page.wait_for_timeout(6000)                   # rolling at full throttle
    page.screenshot(path=str(tmp_path / "trainee_rolling.png"))
    page.wait_for_timeout(700)                  # the sim thread flushes the telemetry twice a second
    tel = read_csv(run_dir / "telemetry.csv")
    assert tel["throttle"].max() == 1.0
    assert tel["gs_mps"][-1] > gs_before + 2.0, "the aircraft did not accelerate"
    page.close()


def test_trainee_page_has_no_failure_controls(station, browser):
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.goto(f"http://127.0.0.1:{station.ports[0]}/?fixedDpr=0.5")
    page.get_by_text("Throttle", exact=True).first.wait_for(timeout=PAGE_TIMEOUT_MS)
    text = page.inner_text("body").lower()
    for word in ("failure", "severity", "blowout", "shimmy", "jam", "sever", "threshold", "instructor"):
        assert word not in text, word
    page.close()
