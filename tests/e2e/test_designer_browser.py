"""The designer aide in a real browser: a changed spring reaches the run and the plots; a bad
value is refused with the field's error."""
from __future__ import annotations

import pytest

from sim_core.scenario import load_scenario
from support import PAGE_TIMEOUT_MS, ROOT, start_station


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    st = start_station(load_scenario(ROOT / "assets/scenarios/rest.toml"), tmp_path_factory.mktemp("runs"))
    yield st
    st.shutdown()


def open_designer(browser, station, tab):
    page = browser.new_page(viewport={"width": 1280, "height": 1000})
    page.goto(f"http://127.0.0.1:{station.designer_port}/?fixedDpr=0.25")
    page.get_by_role("tab", name=tab).click(timeout=PAGE_TIMEOUT_MS)
    return page


def wait_for_run(page, view, done, timeout_s=60.0):
    """Poll (inside Playwright, so the page keeps working) until the designer's worker is idle and
    ``done()`` holds."""
    for _ in range(int(timeout_s / 0.5)):
        page.wait_for_timeout(500)
        if done() and view._worker is not None and not view._worker.is_alive():
            return
    raise AssertionError("the designer run did not finish")


def set_number(page, label, value, nth=0):
    box = page.get_by_label(label).nth(nth)
    box.fill(str(value))
    box.press("Enter")


def test_spring_change_runs_and_plots(station, browser, tmp_path):
    view = station.designer_view
    page = open_designer(browser, station, "Aircraft")
    page.get_by_text("Strut: left").click(timeout=PAGE_TIMEOUT_MS)
    set_number(page, "k_oleo_N_per_m [N/m]", 900000, nth=1)   # nose, left, right: the left one
    page.wait_for_timeout(1000)
    assert view.ac_raw["gear"]["left"]["k_oleo_N_per_m"] == 900000.0
    assert view.ac_raw["gear"]["right"]["k_oleo_N_per_m"] == 900000.0   # the right main mirrors the left
    page.get_by_role("tab", name="Run").click()
    page.get_by_role("button", name="Run", exact=True).click()
    wait_for_run(page, view, lambda: view.results is not None)
    page.get_by_role("tab", name="Results").click()
    page.wait_for_timeout(1500)
    assert len(view.plots) >= 2                                   # the default plot groups
    assert page.get_by_text("Strut (oleo) force [kN]").count() >= 2   # checkbox and plot title
    page.screenshot(path=str(tmp_path / "designer.png"))
    # a stiffer main oleo compresses less than the calibrated one at rest (0.909 m of 0.950 m)
    assert view.results["left_hub_dist_m"][-1] > 0.915
    page.close()


def test_negative_tire_radius_is_refused_with_the_fields_error(station, browser):
    view = station.designer_view
    page = open_designer(browser, station, "Aircraft")
    before = view.ac_raw["gear"]["nose"]["tire_radius_m"]
    set_number(page, "tire_radius_m [m]", -0.2, nth=0)
    page.get_by_text("gear.nose.tire_radius_m", exact=False).first.wait_for(timeout=PAGE_TIMEOUT_MS)
    assert view.ac_raw["gear"]["nose"]["tire_radius_m"] == before
    assert "tire_radius_m" in view.gui_status.content and "-0.2" in view.gui_status.content
    page.close()


def test_sweep_overlays_variants_with_metrics(station, browser):
    view = station.designer_view
    page = open_designer(browser, station, "Run")
    page.get_by_text("Sweep", exact=True).click()
    page.get_by_role("button", name="Run sweep").click()
    # the first sweep of a fresh install compiles the batch kernel (about 95 s here, once)
    wait_for_run(page, view, lambda: bool(view.sweep_results), timeout_s=400.0)
    assert [n for n, _t in view.sweep_results] == ["x0.75", "x1", "x1.25"]
    assert view.gui_metrics.content.count("| x") == 3
    # a stiffer main spring compresses less: the settled left |ZaZw| grows with the factor
    settled = [t["left_hub_dist_m"][-1] for _n, t in view.sweep_results]
    assert settled[0] < settled[1] < settled[2]
    page.close()
