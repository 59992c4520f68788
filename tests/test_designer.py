"""The designer aide's pure parts: mirroring, aircraft and results files."""
from __future__ import annotations

import io

import numpy as np
import pytest
import tomli_w
from scipy.io import savemat

from sim_core.config import ConfigError, read_toml
from sim_core.params import AIRCRAFT_DIR, aircraft_from_dict, aircraft_to_dict
from station.designer import _mirror, load_results


def test_mirror_left_to_right_matches_the_shipped_right_main():
    raw = read_toml(AIRCRAFT_DIR / "bizjet.toml")
    left, right = raw["gear"]["left"], raw["gear"]["right"]
    for key, value in left.items():
        assert _mirror(key, value) == right[key], key
    assert _mirror("sdl_angles_deg", [5.0, 2.0, 3.0]) == [-5.0, 2.0, -3.0]   # splay and toe mirror


def test_aircraft_file_round_trip_through_the_designers_format():
    raw = read_toml(AIRCRAFT_DIR / "bizjet.toml")
    text = "# saved by the designer aide\n" + tomli_w.dumps(raw)
    import tomllib
    again = aircraft_from_dict(tomllib.loads(text), "x.toml")
    assert aircraft_to_dict(again) == aircraft_to_dict(aircraft_from_dict(raw, "x.toml"))


def test_results_load_from_csv_and_mat():
    t = np.linspace(0.0, 1.0, 11)
    cols = {"t_s": t, "theta_deg": 2.0 * t, "left_hub_dist_m": 0.9 + 0.0 * t}
    csv = ",".join(cols) + "\n" + "\n".join(",".join(f"{cols[c][i]:.10g}" for c in cols) for i in range(11)) + "\n"
    got = load_results("telemetry.csv", csv.encode())
    assert np.allclose(got["theta_deg"], 2.0 * t)
    buf = io.BytesIO()
    savemat(buf, cols)
    got = load_results("telemetry.mat", buf.getvalue())
    assert set(got) == set(cols) and np.allclose(got["t_s"], t)


@pytest.mark.parametrize("name, content", [
    ("a.csv", b"x,y\n1,2\n"),
    ("a.csv", b"t_s,y\n1,banana\n"),
    ("a.mat", b"definitely not a mat file"),
])
def test_bad_results_files_are_refused_by_name(name, content):
    with pytest.raises(ConfigError, match=name):
        load_results(name, content)


def test_designer_study_runs_and_shows_the_probabilities(tmp_path):
    """The designer's Monte Carlo tab: a small study of the drop with its sink rate dispersed
    finishes, records its inputs in its own folder, and shows the exceedance table and the
    histograms."""
    import time
    import viser
    from support import free_port
    from sim_core.scenario import load_scenario
    from station.designer import DesignerView
    from conftest import SCENARIOS
    srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        view = DesignerView(srv, load_scenario(SCENARIOS / "rest.toml"), tmp_path / "studies")
        view.gui_dur.value = 1.0
        view.gui_mc_n.value = 20
        view._start_study()
        t0 = time.time()
        while not view.study.done() and time.time() - t0 < 120:
            time.sleep(0.2)
        res = view.study.result()
        time.sleep(1.0)                                # the watcher draws the results
        assert res.complete and res.rows.num_rows == 20
        study = next((tmp_path / "studies").iterdir())
        assert (study / "scenario.toml").exists() and (study / "aircraft.toml").exists()
        assert "probability" in view.gui_mc_table.content and "%" in view.gui_mc_table.content
        assert len(view.mc_plots) == 2
        assert not view.gui_mc_run.disabled and view.gui_mc_cancel.disabled
    finally:
        srv.stop()


def test_a_study_that_cannot_start_says_so_and_gives_the_button_back(tmp_path, monkeypatch):
    """The study's engine fails to start (a Dask cluster that cannot be had, say): the Run button
    comes back, the status line says why, and no study is left half-started. While the engine
    starts (seconds for Dask) the button is off and the status says what is going on."""
    import viser
    from support import free_port
    from sim_core import montecarlo
    from sim_core.scenario import load_scenario
    from station.designer import DesignerView
    from conftest import SCENARIOS
    srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        view = DesignerView(srv, load_scenario(SCENARIOS / "rest.toml"), tmp_path / "studies")
        view.gui_mc_n.value = 200
        seen = []

        def no_cluster(*a, **k):
            seen.append((view.gui_mc_run.disabled, view.gui_mc_status.content))
            raise OSError("no ports left for the scheduler")
        monkeypatch.setattr(montecarlo, "start_study", no_cluster)
        with pytest.raises(OSError):
            view._start_study()
        assert seen == [(True, "starting a study of 200 landings (its Dask workers take a few seconds)...")]
        assert not view.gui_mc_run.disabled
        assert "did not start" in view.gui_mc_status.content and "no ports left" in view.gui_mc_status.content
        assert view.study is None
    finally:
        srv.stop()


def test_designer_drop_test_shows_the_metrics_and_the_load_stroke_curve(tmp_path):
    """The designer's certification drop of the oleo-pneumatic bizjet: the table has the
    efficiency of this aircraft and of the linear model beside it, and the curve is drawn."""
    import time
    import viser
    from support import free_port
    from conftest import SCENARIOS
    from sim_core.droptest import run_droptest
    from sim_core.scenario import load_scenario
    from station.designer import DesignerView
    srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        scen = load_scenario(SCENARIOS / "rest.toml", [])
        view = DesignerView(srv, scen, tmp_path / "studies")
        import tomllib
        from sim_core.assets import aircraft_path
        view.ac_raw = tomllib.loads(aircraft_path("bizjet_oleo").read_text())
        view._drop_test()
        t0 = time.time()
        while view._worker.is_alive() and time.time() - t0 < 120:
            time.sleep(0.2)
        md = view.gui_cert_md.content
        want = run_droptest(view.ac_raw)            # the headless drop test's own figures
        assert "linear model" in md and f"{want['efficiency']:.3f}" in md and f"{want['linear']['efficiency']:.3f}" in md
        assert view.cert_plot is not None
    finally:
        srv.stop()


def test_two_clicks_at_once_start_one_drop_test(tmp_path, monkeypatch):
    """viser runs callbacks on several threads: two clicks on the drop test at once must start
    one drop test, and the other click is told that one is running (a ``ConfigError``, which the
    callback shows), not a second drop test whose curve is drawn into the same folder from
    another thread. 2 threads x 20 rounds started together; the stand-in drop test takes 50 ms."""
    import threading
    import time
    import viser
    import sim_core.droptest
    from support import free_port
    from conftest import SCENARIOS
    from sim_core.config import ConfigError
    from sim_core.scenario import load_scenario
    from station.designer import DesignerView
    calls: list[int] = []

    def slow_droptest(*a, **k):
        calls.append(1)
        time.sleep(0.05)
        raise RuntimeError("stand-in drop test")
    monkeypatch.setattr(sim_core.droptest, "run_droptest", slow_droptest)
    srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        view = DesignerView(srv, load_scenario(SCENARIOS / "rest.toml"), tmp_path / "studies")
        barrier = threading.Barrier(2)
        busy: list[int] = []
        problems: list[str] = []

        def click():
            try:
                barrier.wait(timeout=10)
                view._drop_test()
            except ConfigError:
                busy.append(1)
            except Exception as exc:
                problems.append(repr(exc))
        for _ in range(20):
            before = len(calls)
            threads = [threading.Thread(target=click) for _ in range(2)]
            for t in threads:
                t.start()
            for t in threads:
                t.join(timeout=10)
            view._worker.join(timeout=10)
            assert not problems
            assert len(calls) - before == 1, "two clicks at once started two drop tests"
        assert len(busy) == 20
        assert "Drop test failed" in view.gui_cert_md.content   # the failure is shown, not raised
    finally:
        srv.stop()


def test_load_stroke_curves_split_a_loop_into_its_two_branches():
    from station.designer import load_stroke_curves
    t = np.linspace(0.0, np.pi, 101)
    stroke = 0.1 * np.sin(t)                      # in and out again
    force = np.where(t < np.pi / 2, 2.0, 1.0) * stroke * 1e5
    x, comp, ext = load_stroke_curves(stroke, force)
    assert np.all(np.diff(x) > 0) and x[-1] == pytest.approx(0.1)
    i = np.searchsorted(x, 0.05)
    assert comp[i] == pytest.approx(2e5 * x[i], rel=0.02) and ext[i] == pytest.approx(1e5 * x[i], rel=0.02)


def test_designer_runs_take_the_runway_surface_and_the_brakes(tmp_path):
    """The Run tab's runway surface reaches the run: a braked roll from 30 m/s goes further on
    ice than on a dry runway (the friction ratio of ice is well under half of dry: docs/runway.md),
    and the metrics table shows the distance and the end speed."""
    import viser
    from support import free_port
    from conftest import SCENARIOS
    from sim_core.scenario import load_scenario
    from station.designer import DesignerView
    srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        view = DesignerView(srv, load_scenario(SCENARIOS / "rest.toml"), tmp_path / "studies")
        view.gui_height.value, view.gui_sink.value, view.gui_fwd.value = 0.0, 0.0, 30.0
        view.gui_euler.value = (0.0, 1.9, 0.0)
        view.gui_dur.value, view.gui_brakes.value = 12.0, 1.0
        dist = {}
        for surface in ("dry", "ice"):
            view.gui_surface.value = surface
            raw, _ac = view.scenario()
            assert raw.get("runway", {}) == ({} if surface == "dry" else {"contaminant": "ice"})
            view._work(sweep=False)
            dist[surface] = float(view.results["x_m"][-1] - view.results["x_m"][0])
            assert "distance [m]" in view.gui_metrics.content and f"{dist[surface]:.1f}" in view.gui_metrics.content
        assert dist["ice"] > 2.0 * dist["dry"]
        # the runway code as a sweep dimension, given as the codes themselves
        from station.designer import RUNWAY_CODE
        view.gui_surface.value = "dry"
        view.gui_sweep_param.value = RUNWAY_CODE
        view.gui_sweep_factors.value = "6, 1"
        view._work(sweep=True)
        names = [n for n, _t in view.sweep_results]
        assert names == ["code 6", "code 1"]
        d = {n: float(t["x_m"][-1] - t["x_m"][0]) for n, t in view.sweep_results}
        assert d["code 6"] == pytest.approx(dist["dry"], rel=1e-6)     # code 6 is the dry runway
        assert d["code 1"] > 2.0 * d["code 6"]
        view.gui_sweep_factors.value = "6, 7"
        view._work(sweep=True)
        assert "0..6" in view.gui_status.content
    finally:
        srv.stop()


def test_a_sweep_says_it_is_running_and_that_a_first_one_may_compile(tmp_path, monkeypatch):
    """While a sweep runs, the status says so; before the batch kernel exists in this process,
    it also warns that the first sweep may compile it (a minute or two on a fresh install)."""
    import viser
    import sim_core.sliced
    import sim_core.sweep
    from support import free_port
    from conftest import SCENARIOS
    from sim_core.scenario import load_scenario
    from station.designer import DesignerView
    seen = []

    def fake_sweep(*args, **kw):
        seen.append(view.gui_status.content)
        return []
    monkeypatch.setattr(sim_core.sweep, "run_sweep", fake_sweep)
    srv = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        view = DesignerView(srv, load_scenario(SCENARIOS / "rest.toml"), tmp_path / "studies")
        view.gui_sweep_factors.value = "0.75, 1, 1.25"
        for compiled in (False, True):
            monkeypatch.setattr(sim_core.sliced, "batch_kernel_loaded", lambda compiled=compiled: compiled)
            view._work(sweep=True)
        assert seen[0].startswith("sweep of 3 variants running") and "compile" in seen[0]
        assert seen[1] == "sweep of 3 variants running"
    finally:
        srv.stop()
