from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sim_core.runner import run_in_memory
from sim_core.scenario import load_scenario, parse_set_args, scenario_from_dict
from sim_core.simulation import Simulation
from support import PAGE_TIMEOUT_MS

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "assets" / "scenarios"
DATA = ROOT / "tests" / "data"   # reference data shipped with the project (tests/data/*/README.md)


@pytest.fixture(autouse=True)
def _raise_on_fp_errors():
    """Floating-point errors in numpy code are failures, not warnings."""
    with np.errstate(all="raise", under="ignore"):  # underflow to 0 is harmless
        yield


def simulate(scenario, sets=(), record_every=1, duration_s=None):
    """Run a scenario (path or dict) in memory; returns (sim, telemetry columns)."""
    set_list = parse_set_args(list(sets))
    if duration_s is not None:
        set_list.append(("duration_s", float(duration_s)))
    if isinstance(scenario, dict):
        scen = scenario_from_dict(scenario, ROOT / "assets" / "scenarios" / "inline.toml", set_list)
    else:
        path = Path(scenario)
        if not path.is_absolute() and not path.exists():
            path = SCENARIOS / path
        scen = load_scenario(path, set_list)
    run, cols = run_in_memory(scen, record_every)
    return run.sim, cols


def at(tel, name, t):
    """Value of a telemetry column at time t (nearest row)."""
    i = int(np.argmin(np.abs(tel["t_s"] - t)))
    return float(tel[name][i])


CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--enable-unsafe-swiftshader"]


@pytest.fixture(scope="session")
def browser():
    """Debian's Chromium driven by Playwright (headless, software WebGL), for tests/e2e/."""
    import os
    if not os.path.exists(CHROMIUM):
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    # the stepping kernel compiled (or loaded from the cache) before any page opens: on a fresh
    # install its compilation takes minutes, which the pages' timeouts are not meant to wait for
    # (the first browser test runs first in a fresh CI run)
    Simulation(load_scenario(SCENARIOS / "rest.toml")).advance(1)
    from playwright.sync_api import sync_playwright
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield _PatientBrowser(b)
        b.close()


class _PatientBrowser:
    """The browser, whose pages and contexts wait ``support.PAGE_TIMEOUT_MS`` by default (a click
    or a wait without a timeout of its own; Playwright's default is 30 s)."""

    def __init__(self, browser):
        self._browser = browser

    def new_page(self, **kw):
        page = self._browser.new_page(**kw)
        page.set_default_timeout(PAGE_TIMEOUT_MS)
        return page

    def new_context(self, **kw):
        ctx = self._browser.new_context(**kw)
        ctx.set_default_timeout(PAGE_TIMEOUT_MS)
        return ctx

    def __getattr__(self, name):
        return getattr(self._browser, name)


def assert_thesis_rest_state(tel) -> None:
    """The thesis's static state at rest (aircraft-data.md): pitch 1.9 deg, nose 4.0 kN, mains
    28.5 kN each, nose hub 1.67 m, and settled (no pitch rate, no ground speed)."""
    import pytest
    t_end = tel["t_s"][-1]
    assert at(tel, "theta_deg", t_end) == pytest.approx(1.9, abs=0.2)
    assert at(tel, "nose_tire_force_N", t_end) == pytest.approx(4000.0, rel=0.05)
    assert at(tel, "left_tire_force_N", t_end) == pytest.approx(28500.0, rel=0.03)
    assert at(tel, "right_tire_force_N", t_end) == pytest.approx(28500.0, rel=0.03)
    assert at(tel, "nose_hub_dist_m", t_end) == pytest.approx(1.67, abs=0.01)
    assert abs(at(tel, "q_degps", t_end)) < 1e-3
    assert abs(at(tel, "gs_mps", t_end)) < 1e-3
