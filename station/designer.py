"""The Landing System Design aide (thesis V.B, Figures 33-35; VI.B4) as its own viser view.

An engineer edits every gear and mass parameter of the aircraft file (units shown, validated as at
load: an invalid value is refused with the field's error and changes nothing), sets the initial
condition (the drop test: wheel height, Euler angles, forward speed, sink rate) and the run time,
runs it (a progress bar, cancellable; the run is the same headless physics, in memory, on its own
thread, not the trainer's sim thread), and looks at the results by checkbox; results and
aircraft files can be saved and loaded. Sweeps run many variants as one batch
(``sim_core.sweep``) and overlay them with a metrics table.
"""
from __future__ import annotations

import copy
import io
import logging
import math
import threading
import time
import tomllib
import traceback
import zipfile
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from sim_core.config import ConfigError
from sim_core.params import MassParams, StrutParams, aircraft_from_dict, aircraft_to_dict
from sim_core.runner import run_in_memory
from sim_core.scenario import scenario_from_dict
from sim_core import telemetry
from station import environment as ENV

log = logging.getLogger("station.designer")

RUNWAY_CODE = "runway: condition code (all thirds)"

# plot groups (thesis Figure 35): name -> columns (strut columns are expanded per strut)
PLOT_GROUPS = {
    "Euler angles [deg]": ("phi_deg", "theta_deg", "psi_deg"),
    "Velocities [m/s]": ("u_mps", "v_mps", "w_mps"),
    "|ZaZw| [m]": ("{s}_hub_dist_m",),
    "d|ZaZw|/dt [m/s]": ("{s}_hub_rate_mps",),
    "d2|ZaZw|/dt2 [m/s^2]": ("{s}_hub_accel_mps2",),
    "|ZaZg| [m]": ("{s}_ground_dist_m",),
    "Hub height [m]": ("{s}_hub_height_m",),
    "Wheel-bottom height [m]": ("{s}_wheel_bottom_height_m",),
    "Strut (oleo) force [kN]": ("{s}_oleo_force_N",),
    "Tire force [kN]": ("{s}_tire_force_N",),
}
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf")
STRUT_FIELDS = [f for f in fields(StrutParams) if f.name not in ("name",)]
MASS_FIELDS = list(fields(MassParams))
MAX_UPLOAD_BYTES = 2 * 1024 * 1024
DESIGNER_PANEL_PX = 720   # the designer's panel is its page: forms, plots and tables get the room


def _label(name: str, spec) -> str:
    unit = f" [{spec.unit}]" if spec is not None and spec.unit and spec.unit != "-" else ""
    return f"{name}{unit}"


class DesignerView:
    def __init__(self, server, base_scenario, study_dir: str | Path = "runs/studies"):
        import viser
        self.viser = viser
        self.server = server
        self.base = base_scenario
        self.ac_raw = copy.deepcopy(base_scenario.aircraft_raw)
        self.lock = threading.RLock()
        self.results: dict[str, np.ndarray] | None = None
        self.sweep_results: list[tuple[str, dict[str, np.ndarray]]] = []
        self._cancel = threading.Event()
        self._worker: threading.Thread | None = None
        # a run, drop test or study is checked and started under this lock: viser runs callbacks
        # on several threads, and two clicks at once both found nothing running and both started
        self._start_lock = threading.Lock()
        self.handles: dict[tuple, Any] = {}
        gui = server.gui
        # the designer's page has no 3D scene to show: the panel (forms, plots, tables) gets the room
        try:
            gui.main_panel.dock_right()
            gui.main_panel.set_width(DESIGNER_PANEL_PX)
        except Exception:   # an older viser: the default layout
            pass
        tabs = gui.add_tab_group()
        with tabs.add_tab("Aircraft"):
            self.gui_status = gui.add_markdown("Edit a value: it is validated at once.")
            self.gui_mirror = gui.add_checkbox("Right main mirrors left", True)
            with gui.add_folder("Mass and inertia", expand_by_default=False):
                for f in MASS_FIELDS:
                    spec = f.metadata.get("spec")
                    h = gui.add_number(_label(f.name, spec), float(self.ac_raw["mass"].get(f.name, f.default or 0.0)))
                    self.handles[("mass", f.name)] = h
                    h.on_update(self._field_cb(("mass", f.name)))
            for strut in self.ac_raw.get("gear", {}):
                with gui.add_folder(f"Strut: {strut}", expand_by_default=(strut == "nose")):
                    for f in STRUT_FIELDS:
                        spec = f.metadata.get("spec")
                        value = self.ac_raw["gear"][strut].get(f.name, None if f.default is None else f.default)
                        key = ("gear", strut, f.name)
                        if isinstance(value, bool):
                            h = gui.add_checkbox(f.name, value)
                        elif isinstance(value, (list, tuple)):
                            h = gui.add_vector3(_label(f.name, spec), tuple(float(v) for v in value), step=0.001)
                        elif isinstance(value, str):
                            h = gui.add_dropdown(f.name, spec.choices or (value,), initial_value=value)
                        elif value is None:
                            continue
                        else:
                            h = gui.add_number(_label(f.name, spec), float(value), step=_step(float(value)))
                        self.handles[key] = h
                        h.on_update(self._field_cb(key))
            with gui.add_folder("Files"):
                self.gui_save_ac = gui.add_button("Download aircraft file")
                self.gui_load_ac = gui.add_upload_button("Load aircraft file")
                self.gui_new_ac = gui.add_button("New aircraft (back to the default)")
            self.gui_save_ac.on_click(self._safe(self._download_aircraft))
            self.gui_load_ac.on_upload(self._safe(self._upload_aircraft))
            self.gui_new_ac.on_click(self._safe(lambda e: self._set_aircraft(copy.deepcopy(self.base.aircraft_raw))))
        with tabs.add_tab("Run"):
            self.gui_height = gui.add_number("Wheel height [m]", 0.3, min=0.0, max=100.0, step=0.01)
            self.gui_euler = gui.add_vector3("Euler angles roll, pitch, heading [deg]", (0.0, 2.0, 0.0), step=0.1)
            self.gui_fwd = gui.add_number("Forward speed [m/s]", 0.0, min=-50.0, max=150.0, step=0.5)
            self.gui_sink = gui.add_number("Sink rate [m/s]", 1.5, min=-10.0, max=10.0, step=0.05)
            self.gui_dur = gui.add_number("Run time [s]", 15.0, min=0.1, max=600.0, step=0.5)
            with gui.add_folder("Runway and brakes", expand_by_default=False):
                self.gui_surface = gui.add_dropdown("Runway surface", ENV.SURFACES, initial_value="dry")
                self.gui_codes = gui.add_vector3("Codes: touchdown, mid, rollout", (6.0, 6.0, 6.0),
                                                 min=(0, 0, 0), max=(6, 6, 6), step=1.0, visible=False)
                self.gui_depth = gui.add_slider("Water / slush depth [mm]", 1.0, 30.0, 0.5, 6.0, visible=False)
                self.gui_brakes = gui.add_slider("Brakes, both mains [0-1]", 0.0, 1.0, 0.05, 0.0)
                self.gui_surface.on_update(self._safe(lambda e: self._surface_changed()))
            self.gui_run = gui.add_button("Run", color="green")
            self.gui_cancel = gui.add_button("Cancel", disabled=True)
            self.gui_progress = gui.add_progress_bar(0.0, animated=False)
            with gui.add_folder("Certification drop test (14 CFR 25.473 / 25.723)", expand_by_default=False):
                self.gui_cert_sink = gui.add_number("Limit descent velocity [m/s]", 3.05, min=0.1, max=10.0, step=0.05)
                self.gui_cert_what = gui.add_dropdown("Drop", ("whole aircraft", *self.ac_raw.get("gear", {})),
                                                      initial_value="whole aircraft")
                self.gui_cert_run = gui.add_button("Run drop test", color="orange")
                self.gui_cert_md = gui.add_markdown("")
                self.cert_folder = gui.add_folder("Load-stroke curve")
                self.cert_plot = None
            with gui.add_folder("Sweep", expand_by_default=False):
                keys = tuple(f"gear.{s}.{f.name}" for s in self.ac_raw.get("gear", {})
                             for f in STRUT_FIELDS if isinstance(self.ac_raw["gear"][s].get(f.name), (int, float))
                             and not isinstance(self.ac_raw["gear"][s].get(f.name), bool))
                keys = ("mains: k_oleo_N_per_m", "mains: c_oleo_N_s_per_m", "mains: k_tire_N_per_m", RUNWAY_CODE) + keys
                self.gui_sweep_param = gui.add_dropdown("Parameter", keys, initial_value=keys[0])
                self.gui_sweep_factors = gui.add_text("Factors", "0.75, 1, 1.25",
                                                      hint="For the runway code: the codes themselves, e.g. 6, 5, 3, 1")
                self.gui_sweep_run = gui.add_button("Run sweep", color="orange")
            self.gui_metrics = gui.add_markdown("")
        self.gui_cert_run.on_click(self._safe(lambda e: self._drop_test()))
        self.gui_run.on_click(self._safe(lambda e: self._start(sweep=False)))
        self.gui_sweep_run.on_click(self._safe(lambda e: self._start(sweep=True)))
        self.gui_cancel.on_click(self._safe(lambda e: self._cancel.set()))
        self.study_dir = Path(study_dir)
        self.study = None          # the running or last Monte Carlo study (a StudyHandle)
        with tabs.add_tab("Study"):
            gui.add_markdown("Monte Carlo landings of this aircraft from the Run tab's drop: the sink rate and "
                             "forward speed dispersed (normal, truncated to their valid ranges).")
            self.gui_mc_n = gui.add_number("Landings", 200, min=10, max=100000, step=10)
            self.gui_mc_sink = gui.add_vector2("Sink rate mean, sd [m/s]", (1.5, 0.4), step=0.05)
            self.gui_mc_fwd_sd = gui.add_number("Forward speed sd [m/s]", 3.0, min=0.0, max=30.0, step=0.5)
            self.gui_mc_seed = gui.add_number("Seed", 1, min=0, max=2**31 - 1, step=1)
            self.gui_mc_run = gui.add_button("Run study", color="green")
            self.gui_mc_cancel = gui.add_button("Cancel study", disabled=True)
            self.gui_mc_progress = gui.add_progress_bar(0.0, animated=False)
            self.gui_mc_status = gui.add_markdown("")
            self.mc_plot_folder = gui.add_folder("Histograms")
            self.mc_plots: list = []
            self.gui_mc_table = gui.add_markdown("")
        self.gui_mc_run.on_click(self._safe(lambda e: self._start_study()))
        self.gui_mc_cancel.on_click(self._safe(lambda e: self.study is not None and self.study.cancel()))
        with tabs.add_tab("Results"):
            self.plot_folder = gui.add_folder("Plots")
            self.plots: list = []
            with gui.add_folder("Plots to show", expand_by_default=False):
                self.gui_groups = {name: gui.add_checkbox(name, name in ("Strut (oleo) force [kN]", "|ZaZw| [m]"))
                                   for name in PLOT_GROUPS}
            for h in self.gui_groups.values():
                h.on_update(self._safe(lambda e: self._redraw()))
            self.gui_save_res = gui.add_button("Download results (CSV and .mat)")
            self.gui_load_res = gui.add_upload_button("Load results (telemetry CSV or .mat)")
            self.gui_save_res.on_click(self._safe(self._download_results))
            self.gui_load_res.on_upload(self._safe(self._upload_results))
            from .guard import guard_of   # results files may be larger than the guard's 2 MiB default
            if guard_of(server) is not None:
                guard_of(server).cap_upload(self.gui_load_res, 64 * MAX_UPLOAD_BYTES)

    # --- helpers ---------------------------------------------------------------------------
    def _safe(self, fn):
        def wrapper(event):
            try:
                fn(event)
            except ConfigError as exc:
                self._notify(event, "Not accepted", str(exc), "yellow")
            except Exception as exc:
                log.error("designer: %s", traceback.format_exc(limit=3))
                self._notify(event, "Error", str(exc), "red")
        return wrapper

    def _notify(self, event, title, body, color):
        self.gui_status.content = f"**{title}:** {body}"
        client = getattr(event, "client", None)
        if client is not None:
            client.add_notification(title=title, body=body, auto_close_seconds=8.0, color=color)

    def _field_cb(self, key):
        def cb(event):
            if event.client is None:   # set from Python
                return
            with self.lock:
                new = copy.deepcopy(self.ac_raw)
                node = new
                for k in key[:-1]:
                    node = node[k]
                value = self.handles[key].value
                node[key[-1]] = list(value) if isinstance(value, tuple) else value
                if self.gui_mirror.value and key[0] == "gear" and key[1] == "left" and "right" in new["gear"]:
                    mirrored = _mirror(key[-1], node[key[-1]])
                    new["gear"]["right"][key[-1]] = mirrored
                try:
                    aircraft_from_dict(new, "designer")
                except ConfigError as exc:
                    # refuse: show the field's error, put the last good value back
                    self.handles[key].value = _get(self.ac_raw, key)
                    raise
                self.ac_raw = new
                if self.gui_mirror.value and key[:2] == ("gear", "left") and ("gear", "right", key[-1]) in self.handles:
                    self.handles[("gear", "right", key[-1])].value = _get(new, ("gear", "right", key[-1]))
                self.gui_status.content = f"`{'.'.join(key)}` = {node[key[-1]]!r}: accepted"
        return self._safe(cb)

    def _set_aircraft(self, raw):
        aircraft_from_dict(raw, "upload")   # validate first
        if set(raw.get("gear", {})) != set(self.ac_raw.get("gear", {})):
            raise ConfigError("upload", "gear", sorted(raw.get("gear", {})),
                              "must have the same struts as the station's aircraft: " + ", ".join(self.ac_raw.get("gear", {})))
        with self.lock:
            self.ac_raw = raw
            for key, h in self.handles.items():
                try:
                    v = _get(raw, key)
                except KeyError:
                    continue
                h.value = tuple(v) if isinstance(v, list) else v
        self.gui_status.content = "aircraft loaded"

    def _download_aircraft(self, event):
        if event.client is not None:
            event.client.send_file_download("aircraft.toml", ("# saved by the designer aide\n" + tomli_w.dumps(self.ac_raw)).encode())

    def _upload_aircraft(self, event):
        up = self.gui_load_ac.value
        if up is None:
            return
        if len(up.content) > MAX_UPLOAD_BYTES:
            raise ConfigError(up.name, "", None, "is too large for an aircraft file")
        try:
            raw = tomllib.loads(up.content.decode("utf-8"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(up.name, "", None, f"is not a TOML aircraft file: {exc}") from None
        self._set_aircraft(raw)

    def _surface_changed(self) -> None:
        s = self.gui_surface.value
        self.gui_codes.visible = s == ENV.BY_CODE
        self.gui_depth.visible = s in ("water", "slush")

    def scenario(self, ac_raw=None):
        brakes = float(self.gui_brakes.value)
        raw = {"aircraft": "designer.toml", "condition": "runway", "duration_s": float(self.gui_dur.value),
               "dt_s": self.base.dt_s, "record_hz": 100.0,
               "environment": dict(self.base.raw.get("environment", {})),
               "initial": {"wheel_height_m": float(self.gui_height.value), "euler_deg": list(self.gui_euler.value),
                           "forward_speed_mps": float(self.gui_fwd.value), "sink_rate_mps": float(self.gui_sink.value)},
               "controls": {"throttle": 0.0, "flaps": "landing", "brake_left": brakes, "brake_right": brakes}}
        runway = ENV.runway_table(self.gui_surface.value, self.gui_codes.value, self.gui_depth.value)
        if runway:
            raw["runway"] = runway
        return raw, copy.deepcopy(ac_raw or self.ac_raw)

    # --- runs --------------------------------------------------------------------------------
    def _start(self, sweep: bool):
        with self._start_lock:
            self._check_idle()
            self._cancel.clear()
            self.gui_cancel.disabled = False
            self.gui_run.disabled = self.gui_sweep_run.disabled = True
            self._worker = threading.Thread(target=self._work, args=(sweep,), daemon=True, name="designer")
            self._worker.start()

    def _check_idle(self) -> None:
        if self._worker is not None and self._worker.is_alive():
            raise ConfigError("designer", "run", "busy", "a run is already in progress (Cancel it first)")

    def _work(self, sweep: bool):
        try:
            if sweep:
                self._run_sweep()
            else:
                tel = self._run_one(self.ac_raw, lambda f: setattr(self.gui_progress, "value", 100.0 * f))
                if tel is not None:
                    self.results = tel
                    self.sweep_results = []
                    self._redraw()
                    self.gui_metrics.content = _metrics_md([("run", tel)], self.ac_raw)
        except Exception as exc:
            _report_failure(self.gui_status, "Run", exc)
        finally:
            self.gui_cancel.disabled = True
            self.gui_run.disabled = self.gui_sweep_run.disabled = False

    def _run_one(self, ac_raw, progress) -> dict[str, np.ndarray] | None:
        raw, acr = self.scenario(ac_raw)
        scen = _scenario_with_aircraft(raw, acr)
        _run, tel = run_in_memory(scen, progress=progress, cancel=self._cancel)
        if tel is None:
            self.gui_status.content = "run cancelled"
            return None
        self.gui_status.content = f"run done: {scen.duration_s:g} s simulated"
        return tel

    def _run_sweep(self):
        param = self.gui_sweep_param.value
        try:
            factors = [float(v) for v in str(self.gui_sweep_factors.value).replace(";", ",").split(",") if v.strip()]
        except ValueError:
            raise ConfigError("designer", "factors", self.gui_sweep_factors.value, "must be numbers separated by commas") from None
        raw, acr = self.scenario()
        if param == RUNWAY_CODE:
            # the codes themselves: a sweep scales a value, so the base is code 6 and a code c is
            # the factor c / 6 (sim_core.runway: a code in [0, 6] for all three thirds)
            if not factors or any(not (0.0 <= c <= 6.0) for c in factors) or len(factors) > 200:
                raise ConfigError("designer", "runway codes", self.gui_sweep_factors.value,
                                  "must be 1-200 runway condition codes in 0..6")
            factors = [max(c, 1e-9) / 6.0 for c in factors]
            raw["runway"] = {"code": 6.0}
        elif not factors or any(f <= 0 for f in factors) or len(factors) > 200:
            raise ConfigError("designer", "factors", self.gui_sweep_factors.value, "must be 1-200 positive numbers")
        if param == RUNWAY_CODE:
            keys = ["runway.code"]
        elif param.startswith("mains: "):
            name = param.split(": ", 1)[1]
            keys = [f"aircraft.gear.{s}.{name}" for s, t in self.ac_raw["gear"].items() if t.get("brake", "none") != "none"]
        else:
            keys = [f"aircraft.{param}"]
        import tempfile
        from sim_core.sliced import batch_kernel_loaded
        from sim_core.sweep import run_sweep
        from sim_core.telemetry import read_csv
        scen = _scenario_with_aircraft(raw, acr)     # in memory: no scenario or aircraft file written
        self.gui_status.content = (f"sweep of {len(factors)} variants running" + (
            "; the first sweep after an install may first compile the batch kernel (a minute or two, once)"
            if not batch_kernel_loaded() else ""))
        with tempfile.TemporaryDirectory() as d:
            # all variants as one batch through the numba kernel, on all cores
            rows = run_sweep(scen, keys, factors, Path(d) / "out",
                             progress=lambda f: setattr(self.gui_progress, "value", 100.0 * f))
            out = [(f"code {6.0 * r['factor']:.3g}" if param == RUNWAY_CODE else f"x{r['factor']:g}",
                    read_csv(Path(d) / "out" / r["variant"] / "telemetry.csv"), r["factor"]) for r in rows]
        if out:
            self.results = min(out, key=lambda nt: abs(nt[2] - 1.0))[1]
            out = [(name, tel) for name, tel, _f in out]
            self.sweep_results = out
            self._redraw()
            self.gui_metrics.content = _metrics_md(out, self.ac_raw)
            self.gui_status.content = f"sweep done: {len(out)} variants of {', '.join(keys)}"

    # --- certification drop test ----------------------------------------------------------------
    def _drop_test(self):
        """The regulation's drop of this aircraft (sim_core.droptest), on its own thread: the
        designer's metrics (efficiency, load factor, stroke, rebound, with the linear model's
        beside an oleo-pneumatic set) and the load-stroke curve."""
        what = str(self.gui_cert_what.value)
        strut = None if what == "whole aircraft" else what
        sink = float(self.gui_cert_sink.value)

        def work(acr):
            from sim_core.droptest import run_droptest
            try:
                res = run_droptest(acr, strut=strut, sink_mps=sink)
                self._show_drop_test(res)
            except Exception as exc:
                _report_failure(self.gui_cert_md, "Drop test", exc)
        with self._start_lock:
            self._check_idle()
            self.gui_cert_md.content = "drop test running..."
            self._worker = threading.Thread(target=work, args=(copy.deepcopy(self.ac_raw),), daemon=True,
                                            name="designer-droptest")
            self._worker.start()

    def _show_drop_test(self, res: dict) -> None:
        viser = self.viser
        lin = res.get("linear")
        rows = ["| | this aircraft" + (" | linear model |" if lin else " |"), "|---|---|" + ("---|" if lin else "")]
        for key, label, fmt in (("efficiency", "shock-absorber efficiency", "{:.3f}"),
                                ("peak_load_factor", "peak vertical load factor", "{:.2f}"),
                                ("peak_strut_force_N", "peak strut force [kN]", "{:.1f}"),
                                ("stroke_used_m", "stroke used [m]", "{:.3f}"),
                                ("stroke_available_m", "stroke available [m]", "{:.3f}"),
                                ("rebound_m", "rebound [m]", "{:.3f}")):
            scale = 1e-3 if key.endswith("_N") else 1.0
            cells = [fmt.format(res[key] * scale)] + ([fmt.format(lin[key] * scale)] if lin else [])
            rows.append(f"| {label} | " + " | ".join(cells) + " |")
        head = (f"**{res['mode']} drop** at {res['sink_mps']:g} m/s, lift equal to weight; "
                f"strut `{res['strut']}` ({res['struts'][res['strut']]['model']})")
        self.gui_cert_md.content = head + "\n\n" + "\n".join(rows)
        h = res["history"]
        s = res["strut"]
        stroke = np.asarray(h[f"{s}_stroke_m"], dtype=float)
        force = np.asarray(h[f"{s}_strut_force_N"], dtype=float) * 1e-3
        x, comp, ext = load_stroke_curves(stroke, force)
        if self.cert_plot is not None:
            self.cert_plot.remove()
            self.cert_plot = None
        if x is None:
            return
        with self.cert_folder:
            self.cert_plot = self.server.gui.add_uplot(
                data=(x, comp, ext),
                series=(viser.uplot.Series(label="stroke [m]"),
                        viser.uplot.Series(label=f"{s} compression [kN]", stroke="#d62728", width=2),
                        viser.uplot.Series(label=f"{s} extension [kN]", stroke="#1f77b4", width=2)),
                title="Strut load against stroke (first stroke)", aspect=1.6,
                scales={"x": viser.uplot.Scale(time=False)}, legend=viser.uplot.Legend(live=False))

    # --- Monte Carlo study -----------------------------------------------------------------------
    def _start_study(self):
        """Start a study (sim_core.montecarlo) of the Run tab's drop on this aircraft. Its inputs
        are recorded in the study's own folder (scenario.toml, aircraft.toml), as a run folder's."""
        with self._start_lock:   # checked and started at once (``_start_lock``)
            self._start_study_locked()

    def _start_study_locked(self):
        from datetime import datetime
        from sim_core.montecarlo import start_study
        if self.study is not None and not self.study.done():
            raise ConfigError("designer", "study", "busy", "a study is already running (Cancel it first)")
        raw, acr = self.scenario()
        _scenario_with_aircraft(raw, acr)            # refuses a bad form now, with the field's error
        out = self.study_dir / datetime.now().strftime("%Y%m%d-%H%M%S-study")
        out.mkdir(parents=True, exist_ok=True)
        (out / "aircraft.toml").write_text("# the designer aide's aircraft\n" + tomli_w.dumps(acr))
        (out / "scenario.toml").write_text("# the designer aide's drop\n" + tomli_w.dumps({**raw, "aircraft": "aircraft.toml"}))
        mean, sd = (float(v) for v in self.gui_mc_sink.value)
        fwd = float(self.gui_fwd.value)
        vary = [f"initial.sink_rate_mps=normal({mean:g},{max(sd, 1e-6):g})",
                f"initial.forward_speed_mps=normal({fwd:g},{max(float(self.gui_mc_fwd_sd.value), 1e-6):g})"]
        n = int(self.gui_mc_n.value)
        self.gui_mc_run.disabled = True   # (the study's engine takes seconds to start: say so first)
        self.gui_mc_status.content = (f"starting a study of {n} landings"
                                      + (" (its Dask workers take a few seconds)..." if n > 50 else "..."))
        try:
            self.study = start_study(out / "scenario.toml", n, vary, int(self.gui_mc_seed.value), out / "results",
                                     engine="serial" if n <= 50 else "dask")
        except BaseException as exc:
            self.gui_mc_run.disabled = False
            self.gui_mc_status.content = f"**The study did not start:** {str(exc)[:300]}"
            raise
        self.gui_mc_cancel.disabled = False
        self.gui_mc_status.content = f"study of {n} landings started: `{out}`"
        threading.Thread(target=self._watch_study, args=(self.study,), daemon=True, name="designer-study").start()

    def _watch_study(self, handle):
        try:
            while not handle.done():
                done, total, el, eta = handle.progress
                self.gui_mc_progress.value = 100.0 * done / max(total, 1)
                eta_txt = f", about {eta:.0f} s to go" if math.isfinite(eta) else ""
                self.gui_mc_status.content = f"{done} of {total} landings, {el:.0f} s{eta_txt}"
                time.sleep(0.5)
            res = handle.result()
            self.gui_mc_progress.value = 100.0
            self._show_study(res)
        except Exception as exc:
            _report_failure(self.gui_mc_status, "Study", exc)
        finally:
            self.gui_mc_run.disabled = False
            self.gui_mc_cancel.disabled = True

    def _show_study(self, res):
        viser = self.viser
        summ = res.summary
        done = "complete" if res.complete else f"cancelled: {summ.get('n_finished', '?')} landings kept"
        self.gui_mc_status.content = f"study {done} (`{res.out_dir}`)"
        rows = ["| exceedance | landings | probability | 95 % interval |", "|---|---|---|---|"]
        for name, e in summ.get("exceedances", {}).items():
            if e.get("p") is None:
                continue
            rows.append(f"| {e['what']} | {e['count']} / {e['n']} | {100 * e['p']:.2f} % | "
                        f"{100 * e['ci_low']:.2f}-{100 * e['ci_high']:.2f} % |")
        self.gui_mc_table.content = "Clopper-Pearson intervals\n\n" + "\n".join(rows)
        for h in self.mc_plots:
            h.remove()
        self.mc_plots = []
        cols = {name: res.rows.column(name).to_numpy(zero_copy_only=False) for name in res.rows.schema.names}
        mains = [s for s, t in self.ac_raw.get("gear", {}).items() if t.get("brake", "none") != "none"]
        wanted = [("touchdown_sink_mps", "Touchdown sink rate [m/s]", 1.0)] + [
            (f"{s}_peak_strut_force_N", f"Peak strut force, {s} [kN]", 1e-3) for s in mains[:1]]
        with self.mc_plot_folder:
            for col, title, scale in wanted:
                if col not in cols:
                    continue
                v = np.asarray(cols[col], dtype=float) * scale
                v = v[np.isfinite(v)]
                if v.size < 2:
                    continue
                counts, edges = np.histogram(v, bins=min(30, max(5, v.size // 10)))
                x = np.repeat(edges, 2)[1:-1]
                y = np.repeat(counts.astype(float), 2)
                self.mc_plots.append(self.server.gui.add_uplot(
                    data=(x, y), series=(viser.uplot.Series(label=title),
                                         viser.uplot.Series(label="landings", stroke="#1f77b4", width=2)),
                    title=title, aspect=2.4, scales={"x": viser.uplot.Scale(time=False)},
                    legend=viser.uplot.Legend(live=False)))

    # --- results -----------------------------------------------------------------------------
    def _redraw(self):
        viser = self.viser
        with self.lock:
            for p in self.plots:
                p.remove()
            self.plots = []
            runs = self.sweep_results or ([("run", self.results)] if self.results is not None else [])
            if not runs:
                return
            struts = self.ac_raw.get("gear", {}).keys()
            with self.plot_folder:
                for name, cols in PLOT_GROUPS.items():
                    if not self.gui_groups[name].value:
                        continue
                    expanded = [c.format(s=s) for c in cols for s in (struts if "{s}" in c else [None])]
                    series_data, series = [], [viser.uplot.Series(label="t [s]")]
                    t = runs[0][1]["t_s"]
                    k = 0
                    for rname, tel in runs:
                        for c in expanded:
                            if c not in tel or len(tel[c]) != len(t):
                                continue
                            scale = 1e-3 if name.endswith("[kN]") else 1.0   # forces in kN: short axis labels
                            series_data.append(np.nan_to_num(tel[c]) * scale)
                            short = _series_label(c, cols)
                            label = short if len(runs) == 1 else f"{rname} {short}"
                            series.append(viser.uplot.Series(label=label, stroke=COLORS[k % len(COLORS)], width=1.5))
                            k += 1
                    if series_data:
                        self.plots.append(self.server.gui.add_uplot(
                            data=(np.asarray(t, dtype=float), *series_data), series=tuple(series),
                            title=name, aspect=2.4, scales={"x": viser.uplot.Scale(time=False)},
                            legend=viser.uplot.Legend(live=False)))

    def _download_results(self, event):
        if self.results is None or event.client is None:
            raise ConfigError("designer", "results", None, "no results yet: run first")
        from scipy.io import savemat
        buf = io.BytesIO()
        runs = self.sweep_results or [("run", self.results)]
        with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
            for name, tel in runs:
                cols = list(tel)
                arr = np.stack([tel[c] for c in cols], axis=1)
                zf.writestr(f"{name}/telemetry.csv", ",".join(cols) + "\n" + telemetry.csv_text(arr))
                mat = io.BytesIO()
                savemat(mat, tel, do_compression=True)
                zf.writestr(f"{name}/telemetry.mat", mat.getvalue())
            zf.writestr("aircraft.toml", tomli_w.dumps(self.ac_raw))
        event.client.send_file_download("designer_results.zip", buf.getvalue())

    def _upload_results(self, event):
        up = self.gui_load_res.value
        if up is None:
            return
        if len(up.content) > 64 * MAX_UPLOAD_BYTES:
            raise ConfigError(up.name, "", None, "is too large")
        self.results = load_results(up.name, up.content)
        self.sweep_results = []
        self._redraw()
        self.gui_status.content = f"results loaded from {up.name}: {len(self.results['t_s'])} rows"


def load_results(name: str, content: bytes) -> dict[str, np.ndarray]:
    """Telemetry from an uploaded ``telemetry.csv`` or ``telemetry.mat`` (as saved here or by a
    run); ``ConfigError`` naming the file when it is neither."""
    if name.lower().endswith(".mat"):
        from scipy.io import loadmat
        try:
            mat = loadmat(io.BytesIO(content))
        except Exception as exc:  # scipy raises several kinds for a bad file
            raise ConfigError(name, "", None, f"is not a MATLAB .mat file: {exc}") from None
        cols = {k: np.asarray(v, dtype=float).ravel() for k, v in mat.items()
                if not k.startswith("__") and isinstance(v, np.ndarray) and v.dtype.kind in "fiu"}
        if "t_s" not in cols:
            raise ConfigError(name, "", None, "has no t_s variable: not a telemetry .mat")
        n = len(cols["t_s"])
        return {k: v for k, v in cols.items() if len(v) == n}
    lines = content.decode("utf-8", errors="replace").splitlines()
    header = lines[0].split(",") if lines else []
    if "t_s" not in header:
        raise ConfigError(name, "", None, "is not a telemetry CSV (no t_s column)")
    try:
        data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    except ValueError as exc:
        raise ConfigError(name, "", None, f"is not a telemetry CSV: {exc}") from None
    return {col: data[:, i] for i, col in enumerate(header)}


def _scenario_with_aircraft(raw, ac_raw):
    """A scenario whose aircraft is the designer's table, built in memory."""
    return scenario_from_dict(raw, "designer", aircraft_dict=ac_raw)


def _get(raw, key):
    node = raw
    for k in key:
        node = node[k]
    return node


def _mirror(name: str, value):
    """The right main's value for the left main's: y coordinates change sign, the brake side swaps."""
    if name == "attach_b_m":
        return [value[0], -value[1], value[2]]
    if name == "sdl_angles_deg":
        return [-value[0], value[1], -value[2]]
    if name == "brake":
        return {"left": "right", "right": "left"}.get(value, value)
    return value


def _step(v: float) -> float:
    v = abs(v)
    if v == 0.0:
        return 0.001
    return 10.0 ** (np.floor(np.log10(v)) - 2)


def _report_failure(status, what: str, exc: Exception) -> None:
    """A background job's failure on its status line: a refused input with its one line, else
    "see the station log" (where the traceback goes)."""
    if isinstance(exc, ConfigError):
        status.content = f"**{what} refused:** {exc}"
    else:
        log.error("designer %s: %s", what.lower(), "".join(traceback.format_exception(exc, limit=3)))
        status.content = f"**{what} failed:** see the station log"


def load_stroke_curves(stroke: np.ndarray, force: np.ndarray, n: int = 200):
    """The first stroke's load-stroke loop as two curves on one stroke grid (a chart's x must
    increase): the load while compressing, up to the largest stroke, and while extending back.
    (x, compression, extension), or (None, None, None) without a stroke."""
    ok = np.isfinite(stroke) & np.isfinite(force)
    stroke, force = stroke[ok], force[ok]
    if stroke.size < 3 or np.max(stroke) <= 0.0:
        return None, None, None
    k = int(np.argmax(stroke))
    x = np.linspace(0.0, float(stroke[k]), n)
    cs = np.maximum.accumulate(stroke[:k + 1])
    comp = np.interp(x, cs, force[:k + 1], left=np.nan)
    es = np.maximum.accumulate(stroke[k:][::-1])
    ext = np.interp(x, es, force[k:][::-1], left=np.nan)
    return x, np.nan_to_num(comp), np.nan_to_num(ext)


def _series_label(column: str, group_cols) -> str:
    """A plot series' short name: the strut for a per-strut group ("left"), else the column
    without its unit ("theta")."""
    for pattern in group_cols:
        if "{s}" in pattern:
            head, tail = pattern.split("{s}")
            if column.startswith(head) and column.endswith(tail):
                return column[len(head):len(column) - len(tail)]
    return column.rsplit("_", 1)[0] if "_" in column else column


def _metrics_md(runs, ac_raw) -> str:
    from sim_core.metrics import response_metrics
    mains = [s for s, t in ac_raw.get("gear", {}).items() if not t.get("steerable", False)]
    main = mains[0] if mains else next(iter(ac_raw.get("gear", {})), None)
    rows = [f"Response of the {main} strut (overshoot: peak above the settled force, in % of it)", "",
            "| run | pitch [deg] | strut peak [kN] | tire peak [kN] | overshoot [%] | settling [s] | f [Hz] "
            "| distance [m] | end speed [m/s] |",
            "|---|---|---|---|---|---|---|---|---|"]
    for name, tel in runs:
        if main is None:
            continue
        m = response_metrics(tel["t_s"], tel[f"{main}_oleo_force_N"], tel["theta_deg"], tel["h_cg_m"],
                             tel.get(f"{main}_tire_force_N"))
        rows.append(f"| {name} | {m['settled_pitch_deg']:.2f} | "
                    f"{m['peak_strut_force_N'] / 1000:.1f} | {m['peak_tire_force_N'] / 1000:.1f} | {100 * m['overshoot']:.0f} | "
                    f"{m['settling_time_s']:.2f} | {m['frequency_hz']:.2f} | "
                    f"{float(tel['x_m'][-1] - tel['x_m'][0]):.1f} | {float(tel['gs_mps'][-1]):.1f} |")
    return "\n".join(rows)
