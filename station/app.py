"""The station: the trainee's viser server (and the instructor's and the designer's, on their own
ports), the trainee's panel, and the render loop that feeds the 3D scenes, the instruments and
the plots from the sim thread's frames (``sim_core.frames``) at 30 Hz, never from the 1 kHz loop.

The data flow reads one way (docs/architecture.md): a GUI callback builds a command
(``sim_core.commands``) and submits it; the sim thread applies it and publishes frames; the views
draw frames. No view holds the ``Simulation``. Every callback is wrapped so that an exception is
reported in the page and the log and never reaches viser's thread pool or the sim. The trainee's
page gets the trainee's frames (``Frame.for_trainee``): what a pilot would perceive, no failure
set-up, and has no way to shut the station down.
"""
from __future__ import annotations

import io
import json
import logging
import threading
import time
import tomllib
import traceback
import zipfile
from collections import deque
from pathlib import Path
from typing import Callable

import numpy as np
import tomli_w

from sim_core.commands import Freeze, Restart, Resume, SetAutopilot, SetControls, Stop
from sim_core.frames import TRAINEE_EVENTS, Frame
from sim_core.scenario import CONDITIONS
from . import views as V
from .simthread import SimThread

log = logging.getLogger("station")

RENDER_HZ = 35.0   # a little above 30 so that the scene stays at 30 Hz or more under load
INSTRUMENT_HZ = 10.0
PLOT_HZ = 2.0
IDLE_S = 0.25      # render-loop period with nobody connected
CONDITION_LABELS = {"runway": "On the runway", "short_approach": "Short approach (2 km)",
                    "long_approach": "Long approach (8 km)"}
SLIDERS = (("throttle", "Throttle", 0.0, 1.0), ("elevator", "Elevator (nose up +)", -1.0, 1.0),
           ("aileron", "Aileron (right +)", -1.0, 1.0), ("rudder", "Rudder (right +)", -1.0, 1.0),
           ("steering", "Nose steering", -1.0, 1.0), ("brake_left", "Brake left", 0.0, 1.0),
           ("brake_right", "Brake right", 0.0, 1.0))
USER_HOLD_S = 0.6   # a slider the pilot just moved is not overwritten from the frames for this long
RECENTRE_S = 0.6    # J / K steering springs back to centre this long after the last press
FLAPS = ("up", "takeoff", "landing")
RUMBLE_BLOWOUT = (1.0, 0.6)    # intensity, seconds: the blowout's kick in the stick (thesis [3.4])
RUMBLE_SHIMMY = (0.5, 0.3)     # repeated while a shimmying wheel is on the runway


def safe(fn: Callable, where: str, notify=None):
    """Wrap a GUI callback: exceptions are logged and shown, never raised into viser."""

    def wrapper(event=None, *a, **kw):
        try:
            return fn(event, *a, **kw)
        except Exception as exc:  # the station must never die from a GUI event
            log.error("%s failed: %s", where, traceback.format_exc(limit=3))
            client = getattr(event, "client", None)
            if client is not None:
                try:
                    client.add_notification(title=f"{where} failed", body=str(exc), auto_close_seconds=8.0)
                except Exception:
                    pass
            if notify is not None:
                notify(f"{where} failed: {exc}")
    return wrapper


def _trainee_scenario_text(text: str) -> str:
    """A resolved scenario.toml without the exercise's failure set-up."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return ""
    for key in ("failures", "thresholds"):
        raw.pop(key, None)
    return tomli_w.dumps(raw)


def _trainee_events_text(text: str) -> str:
    out = []
    for line in text.splitlines():
        try:
            ev = json.loads(line)
        except ValueError:
            continue
        if ev.get("type") in TRAINEE_EVENTS and not (ev.get("type") == "command" and ev.get("action") == "failure"):
            out.append(line)
    return "".join(l + "\n" for l in out)


def _trainee_inputs_text(text: str) -> str:
    out = []
    for line in text.splitlines():
        try:
            entry = json.loads(line)
        except ValueError:
            continue
        if entry.get("command", {}).get("type") != "failure":
            out.append(line)
    return "".join(l + "\n" for l in out)


def run_zip(run_dir: Path, for_trainee: bool = False) -> bytes:
    """The run's files, plus a MATLAB .mat of the telemetry, as one zip. ``for_trainee``: without
    the failure set-up (scenario failures and thresholds, failure events and injections, the
    per-strut "failed" columns)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for f in sorted(run_dir.glob("*")):
            if not f.is_file():
                continue
            if not for_trainee:
                zf.write(f, f.name)
                continue
            text = f.read_text(errors="replace")
            if f.name == "scenario.toml":
                zf.writestr(f.name, _trainee_scenario_text(text))
            elif f.name == "events.jsonl":
                zf.writestr(f.name, _trainee_events_text(text))
            elif f.name == "inputs.jsonl":
                zf.writestr(f.name, _trainee_inputs_text(text))
            elif f.name == "telemetry.csv":
                zf.writestr(f.name, _drop_failed_columns(text))
            elif f.name == "summary.json":
                try:
                    summ = json.loads(text)
                    summ.pop("failures", None)
                    zf.writestr(f.name, json.dumps(summ, indent=2) + "\n")
                except ValueError:
                    pass
            elif f.name in ("aircraft.toml", "record.json", "pacing.csv"):
                zf.writestr(f.name, text)
        mat = telemetry_mat_bytes(run_dir / "telemetry.csv", drop_failed=for_trainee)
        if mat is not None:
            zf.writestr("telemetry.mat", mat)
    return buf.getvalue()


def _drop_failed_columns(text: str) -> str:
    lines = text.splitlines()
    if not lines:
        return ""
    header = lines[0].split(",")
    keep = [i for i, c in enumerate(header) if not c.endswith("_failed")]
    out = []
    for line in lines:
        cells = line.split(",")
        if len(cells) == len(header):   # a partial last line (still being written) is left out
            out.append(",".join(cells[i] for i in keep))
    return "".join(l + "\n" for l in out)


def telemetry_mat_bytes(csv_path: Path, drop_failed: bool = False) -> bytes | None:
    """telemetry.csv as a MATLAB .mat (one variable per column, names as in the CSV)."""
    from scipy.io import savemat
    if not csv_path.exists():
        return None
    with csv_path.open() as fh:
        header = fh.readline().strip().split(",")
        rows = [line for line in fh if line.strip() and line.endswith("\n") and line.count(",") == len(header) - 1]
    if not rows:
        return None
    data = np.loadtxt(rows, delimiter=",", ndmin=2)
    buf = io.BytesIO()
    savemat(buf, {name: data[:, i] for i, name in enumerate(header) if not (drop_failed and name.endswith("_failed"))},
            do_compression=True)
    return buf.getvalue()


def camera_choices(aircraft) -> dict[str, str]:
    """Camera modes of ``aircraft`` (its own strut names) and their labels, in menu order."""
    from .cameras import camera_labels
    return dict(camera_labels(aircraft))


class CameraMenu:
    """One screen's camera dropdown: labels shown, modes meant."""

    def __init__(self, gui, aircraft, initial: str = "chase"):
        self.labels = camera_choices(aircraft)
        self.modes = {label: mode for mode, label in self.labels.items()}
        self.handle = gui.add_dropdown("Camera", tuple(self.labels.values()), initial_value=self.labels[initial])

    @property
    def mode(self) -> str:
        return self.modes.get(str(self.handle.value), "chase")


class TraineePanel:
    """Flight condition and control module, controls, instruments, plots, recording. Every
    widget shows the state of the latest frame: one source of truth per control."""

    def __init__(self, server, submit: Callable, aircraft, condition: str, input_html: str | None = None):
        self.server = server
        self._submit = submit
        self.aircraft = aircraft
        self.messages: deque[str] = deque(maxlen=6)
        self.frame: Frame | None = None
        self.history = V.PlotHistory()
        self.cameras: dict[int, object] = {}
        self._touched: dict[str, float] = {}
        self._steer_until = 0.0
        self._hold_until = 0.0
        self._brakes_before = (0.0, 0.0)
        gui = server.gui

        def s(fn, where):
            return safe(fn, where, self.messages.append)

        with gui.add_folder("Flight"):
            self.gui_condition = gui.add_dropdown("Condition", tuple(CONDITION_LABELS[c] for c in CONDITIONS),
                                                  initial_value=CONDITION_LABELS[condition])
            self.gui_start = gui.add_button("Start / Restart", color="green")
            self.gui_stop = gui.add_button("Stop")
            self.gui_freeze = gui.add_checkbox("Freeze", False)
            self.gui_state = gui.add_markdown("")
            # one 3D scene per server: the arrows show on every trainee screen (the camera is per screen)
            self.gui_forces = gui.add_checkbox("Force arrows (all trainee screens)", False)
        self.gui_start.on_click(s(lambda e: self.submit(Restart(self._condition())), "Start"))
        self.gui_stop.on_click(s(lambda e: self.submit(Stop()), "Stop"))
        self.gui_freeze.on_update(s(lambda e: e.client is not None and self.submit(
            Freeze() if self.gui_freeze.value else Resume()), "Freeze"))

        if input_html:
            with gui.add_folder("Flight controls (joystick, pedals, held keys)"):
                gui.add_html(input_html)
        with gui.add_folder("Controls"):
            self.sliders = {name: gui.add_slider(label, lo, hi, 0.01, 0.0) for name, label, lo, hi in SLIDERS}
            self.gui_brakes_hold = gui.add_button("Both brakes (hold)")
            self.gui_gear = gui.add_button_group("Gear", ("Down", "Up"))
            self.gui_flaps = gui.add_button_group("Flaps", ("up", "takeoff", "landing"))
            self.gui_autopilot = gui.add_checkbox("Autopilot", False)
        for name, handle in self.sliders.items():
            handle.on_update(s(self._slider_cb(handle, name), name))
        self.gui_brakes_hold.on_hold(s(lambda e: self._hold_brakes(), "brakes"), callback_hz=10.0)
        self.gui_gear.on_click(s(lambda e: self.submit(SetControls.of(gear_down=self.gui_gear.value == "Down")), "gear"))
        self.gui_flaps.on_click(s(lambda e: self.submit(SetControls.of(flaps=self.gui_flaps.value)), "flaps"))
        self.gui_autopilot.on_update(s(lambda e: e.client is not None and self.submit(
            SetAutopilot(bool(self.gui_autopilot.value))), "autopilot"))

        # keyboard: the frequent ones, away from the camera keys (W A S D Q E and the arrows)
        keys = (("Throttle up", "T", lambda: self._nudge("throttle", 0.05)),
                ("Throttle down", "G", lambda: self._nudge("throttle", -0.05)),
                ("Brakes", "B", lambda: self._hold_brakes()),
                ("Gear toggle", "L", lambda: self._toggle_gear()),
                ("Autopilot toggle", "P", lambda: self.submit(SetAutopilot(not self._ap()))),
                ("Freeze toggle", "F", lambda: self.submit(Resume() if self._frozen() else Freeze())),
                ("Steer left", "J", lambda: self._steer(-0.1)),
                ("Steer right", "K", lambda: self._steer(0.1)))
        for label, key, fn in keys:
            try:
                cmd = gui.add_command(label, hotkey=key)
                cmd.on_trigger(s(lambda e, fn=fn: fn(), label))
            except Exception:  # an older viser without commands: the sliders still work
                log.info("no hotkey for %s", label)

        with gui.add_folder("Approach guidance"):
            self.gui_guidance = gui.add_markdown("")
        with gui.add_folder("Instruments"):
            self.gui_instruments = gui.add_markdown("waiting for the simulation...")
            self.gui_gear_lights = gui.add_markdown("")
            self.gui_load_caption = gui.add_markdown("**Strut loads** (against their limits)")
            self.gui_loads = {}
            for sp in aircraft.gear:
                self.gui_loads[sp.name] = gui.add_progress_bar(0.0, animated=False)
        with gui.add_folder("Plots"):
            self.gui_plot_pick = gui.add_dropdown("Show", V.PLOT_KINDS, initial_value=V.PLOT_KINDS[0])
            self.gui_plot_note = gui.add_markdown("")
            self._plot_folder = gui.add_folder("Plot")
            self.gui_plot = None
            self._plot_key = None
        with gui.add_folder("Recording"):
            self.gui_run = gui.add_markdown("")
            self.gui_download = gui.add_button("Download this run (CSV, JSON, .mat)")
        self.gui_download.on_click(s(self._download, "Download"))
        self.gui_messages = gui.add_markdown("")
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(lambda c: self.cameras.pop(c.client_id, None))

    # --- per client ------------------------------------------------------------------------------
    def _on_connect(self, client) -> None:
        try:
            with client.gui.add_folder("View (this screen)"):
                cam = CameraMenu(client.gui, self.aircraft)
            self.cameras[client.client_id] = cam
        except Exception:
            log.error("trainee view: %s", traceback.format_exc(limit=2))

    def camera_mode(self, client) -> str:
        cam = self.cameras.get(client.client_id)
        return cam.mode if cam is not None else "chase"

    # --- commands --------------------------------------------------------------------------------
    def submit(self, command) -> None:
        self._submit(command, "trainee")

    def _condition(self) -> str:
        label = self.gui_condition.value
        return next(c for c, l in CONDITION_LABELS.items() if l == label)

    def _slider_cb(self, handle, name):
        def cb(event):
            if event.client is None:  # set from Python (syncing to the frame): not a pilot input
                return
            self._touched[name] = time.perf_counter()
            self.submit(SetControls.of(**{name: float(handle.value)}))
        return cb

    def _value(self, name: str) -> float:
        f = self.frame
        if f is not None and name in f.controls:
            return float(f.controls[name])
        return float(self.sliders[name].value)

    def _nudge(self, name, delta):
        h = self.sliders[name]
        value = min(h.max, max(h.min, round(self._value(name) + delta, 3)))
        self._touched[name] = time.perf_counter()
        h.value = value
        self.submit(SetControls.of(**{name: value}))

    def _steer(self, delta):
        self._steer_until = time.perf_counter() + RECENTRE_S
        self._nudge("steering", delta)

    def _hold_brakes(self):
        if not self._hold_until:   # the pedals as they were: what the brakes return to on release
            self._brakes_before = (self._value("brake_left"), self._value("brake_right"))
        self._hold_until = time.perf_counter() + 0.25
        self._touched["brake_left"] = self._touched["brake_right"] = time.perf_counter()
        self.submit(SetControls.of(brake_left=1.0, brake_right=1.0))

    def action(self, name: str) -> None:
        """A button of the trainee's input device (``station.input_server.ACTIONS``)."""
        if name == "gear_toggle":
            self._toggle_gear()
        elif name in ("flaps_up", "flaps_down"):
            cur = str(self.frame.controls.get("flaps", "landing")) if self.frame is not None else "landing"
            i = FLAPS.index(cur) + (1 if name == "flaps_down" else -1)
            self.submit(SetControls.of(flaps=FLAPS[max(0, min(len(FLAPS) - 1, i))]))
        elif name == "flaps_cycle":
            cur = str(self.frame.controls.get("flaps", "landing")) if self.frame is not None else "landing"
            self.submit(SetControls.of(flaps=FLAPS[(FLAPS.index(cur) + 1) % len(FLAPS)]))
        elif name == "autopilot_disconnect":
            self.submit(SetAutopilot(False))
        elif name == "freeze_toggle":
            self.submit(Resume() if self._frozen() else Freeze())

    def _toggle_gear(self):
        snap = self.frame.snap if self.frame is not None else None
        down = not (snap.gear_down_cmd if snap is not None else True)
        self.submit(SetControls.of(gear_down=down))

    def _ap(self) -> bool:
        return bool(self.frame is not None and self.frame.autopilot_mode)

    def _frozen(self) -> bool:
        return bool(self.frame is not None and self.frame.frozen)

    def _download(self, event):
        f = self.frame
        if event.client is None or f is None or f.run is None:
            return
        run_dir = Path(f.run.record_dir) / f.run.run_id
        event.client.send_file_download(f"{f.run.run_id}.zip", run_zip(run_dir, for_trainee=True))

    # --- frames (render thread) ------------------------------------------------------------------
    def consume(self, frame: Frame) -> None:
        """Every trainee frame, in order: the plots' history."""
        self.history.add(frame)
        self.frame = frame

    def update_instruments(self) -> None:
        f = self.frame
        if f is None:
            return
        now = time.perf_counter()
        if self._hold_until and now > self._hold_until:
            self._hold_until = 0.0
            left, right = self._brakes_before
            self.submit(SetControls.of(brake_left=left, brake_right=right))
        if self._steer_until and now > self._steer_until:
            self._steer_until = 0.0
            self.submit(SetControls.of(steering=0.0))
        self.gui_instruments.content = V.instruments_md(f)
        self.gui_guidance.content = V.guidance_md(f)
        words = {"green": "down", "red": "**UNSAFE**", "amber": "moving", "off": "up"}   # no emoji: not every font has them
        self.gui_gear_lights.content = "**Gear lights** " + ", ".join(f"{n} {words[l]}" for n, l in V.gear_lights(f))
        bars = V.load_bars(f)
        self.gui_load_caption.content = "**Strut loads** (against their limits)  \n" + "  \n".join(c for _n, _p, c in bars)
        for (_label, pct, _c), sp in zip(bars, self.aircraft.gear):
            bar = self.gui_loads.get(sp.name)
            if bar is not None:
                bar.value = pct
        if f.run is not None:
            self.gui_run.content = f"run `{f.run.run_id}` in `{f.run.record_dir}`"
        state = V.status_word(f)
        self.gui_state.content = f"**{state}**" + (f"  \n{f.message}" if f.message else "")
        self.gui_messages.content = "\n\n".join(f"- {m}" for m in list(self.messages)[-3:])
        self._sync_widgets(f, now)

    def _sync_widgets(self, f: Frame, now: float) -> None:
        """Every control shows the sim's value (what the aircraft gets while the autopilot flies)."""
        if bool(self.gui_freeze.value) != f.frozen:
            self.gui_freeze.value = f.frozen
        if bool(self.gui_autopilot.value) != bool(f.autopilot_mode):
            self.gui_autopilot.value = bool(f.autopilot_mode)
        snap = f.snap
        for name, handle in self.sliders.items():
            if now - self._touched.get(name, -1e9) < USER_HOLD_S:
                continue
            if f.autopilot_mode and snap is not None and name in ("throttle", "elevator", "aileron", "rudder", "steering"):
                value = float(getattr(snap, name))
            elif name in f.controls:
                value = float(f.controls[name])
            else:
                continue
            if abs(float(handle.value) - value) > 0.005:
                handle.value = round(value, 2)
        if snap is not None:
            want = "Down" if snap.gear_down_cmd else "Up"
            if self.gui_gear.value != want:
                self.gui_gear.value = want
        flaps = f.controls.get("flaps")
        if flaps is not None and self.gui_flaps.value != flaps:
            self.gui_flaps.value = flaps

    def update_plot(self) -> None:
        import viser
        f = self.frame
        if f is None or f.run is None:
            return
        kind = self.gui_plot_pick.value
        labels, arrays = self.history.series(kind, f.run.strut_names)
        if len(labels) < 2 or len(arrays[0]) < 2:
            return
        key = (kind, labels, self.history.run_id)
        if self._plot_key != key or self.gui_plot is None:
            self._plot_key = key
            if self.gui_plot is not None:
                self.gui_plot.remove()
            colors = ("#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd")
            with self._plot_folder:
                self.gui_plot = self.server.gui.add_uplot(
                    data=arrays, series=(viser.uplot.Series(label=labels[0]),
                                         *(viser.uplot.Series(label=lab, stroke=colors[i % len(colors)], width=2)
                                           for i, lab in enumerate(labels[1:]))),
                    aspect=1.6, scales={"x": viser.uplot.Scale(time=False)})
        else:
            self.gui_plot.data = arrays
        marks = ", ".join(f"{what} {t:.1f} s" for t, what in self.history.markers[:6])
        self.gui_plot_note.content = f"whole run, {len(arrays[0])} points" + (f"; {marks}" if marks else "")


class Station:
    """The servers, the sim thread (replaced if it ever dies) and the render loop."""

    def __init__(self, scenario, host="127.0.0.1", port=8080, instructor_port=8081, record_dir="runs",
                 require_token: bool | None = None, designer_port: int | None = 8082,
                 input_port: int | None = 0, public_host: str | None = None,
                 debrief_port: int | None = None, trainee_debrief_port: int | None = None, seats: int = 1):
        """``seats``: N > 1 runs a classroom of N independent seats (``station.classroom``,
        docs/classroom.md; each seat's panels embed the input page with that seat's capability and
        link to the seat's own trainee debrief, on ``trainee_debrief_port`` + K - 1); 1 is the
        single station.
        ``input_port``: the trainee's joystick and held-key page (docs/input.md); 0 any free
        port, None none. ``debrief_port`` / ``trainee_debrief_port``: the debrief views
        (docs/debrief.md), None none; the instructor's debrief shows the failure set-up, so on a
        non-loopback host it listens on 127.0.0.1 only."""
        import viser
        from .instructor import InstructorView, is_loopback
        self.stop_event = threading.Event()
        self.scenario = scenario
        self.record_dir = record_dir
        self.classroom = None
        if seats > 1:   # N seats, each its own sim thread; self.sim is seat 1's (docs/classroom.md)
            from .classroom import Classroom
            self.classroom = Classroom(self, seats)
            self.sim = self.classroom.seats[0].sim
        else:
            self.sim = SimThread(scenario, record_dir, on_message=self._message)
        self.bus = self.sim.bus
        self.trainee = viser.ViserServer(host=host, port=port, label="Landing-gear trainer", verbose=False)
        self.instructor = viser.ViserServer(host=host, port=instructor_port, label="Instructor", verbose=False)
        self.designer = None
        if designer_port is not None:
            # the designer's studies take the machine's cores: from this machine only on a shared host
            self.designer = viser.ViserServer(host=host if is_loopback(host) else "127.0.0.1", port=designer_port,
                                              label="Landing System Design aide", verbose=False)
        from . import guard   # every browser message checked before viser applies it (docs/security.md)
        self.guards = {n: guard.install(s, n) for n, s in (("trainee", self.trainee), ("instructor", self.instructor),
                                                           ("designer", self.designer)) if s is not None}
        self.trainee_token = None   # on a non-loopback host: what unlocks the trainee's Stop (below)
        for name, g in self.guards.items():
            g.on_rate_limited = lambda n, by_client, server=name: self._rate_limited(n, by_client, server)
        self.ports = (self.trainee.get_port(), self.instructor.get_port())
        self.designer_port = self.designer.get_port() if self.designer is not None else None
        for srv in (self.trainee, self.instructor):
            srv.scene.set_up_direction("+z")
        self.debrief = self.trainee_debrief = None
        self.trainee_debriefs: list = []   # one per seat (the single station's is trainee_debrief)
        self.releases = None               # the single station's released runs (a seat has its own)
        if debrief_port is not None or trainee_debrief_port is not None:
            from .debrief import DebriefView, Releases
            seats_ = self.classroom.seats if self.classroom is not None else []
            for seat in seats_:   # each seat's released runs are its own (run ids may coincide)
                seat.releases = Releases()
            if not seats_:
                self.releases = Releases()
            # (folder, releases) per trainee debrief; the instructor's starts on the first
            # (in a classroom it follows the selected seat: Classroom._switch_instructor)
            places = [(s.record_dir, s.releases) for s in seats_] or [(Path(record_dir), self.releases)]
            if debrief_port is not None:
                self.debrief = DebriefView(debrief_port, places[0][0], scenario.aircraft, releases=places[0][1],
                                           host=host if is_loopback(host) else "127.0.0.1")
            if trainee_debrief_port is not None:
                for k, (folder, released) in enumerate(places):
                    port_k = trainee_debrief_port + k if trainee_debrief_port else 0
                    self.trainee_debriefs.append(DebriefView(port_k, folder, scenario.aircraft, releases=released,
                                                             trainee=True, host=host))
                for seat, view in zip(seats_, self.trainee_debriefs):
                    seat.debrief = view
                self.trainee_debrief = self.trainee_debriefs[0]
        self.inputs = None
        if input_port is not None:
            from .input_server import InputServer
            try:
                self.inputs = InputServer(host, input_port, self._pilot_controls, self._pilot_action,
                                          public_host=public_host).start()
            except OSError:
                log.warning("input page port %s taken; using a free one", input_port)
                self.inputs = InputServer(host, 0, self._pilot_controls, self._pilot_action,
                                          public_host=public_host).start()
        self.panel = None
        if self.classroom is not None:   # a panel per trainee client, on its seat
            self.classroom.attach_trainee(self.trainee)
        else:
            self.panel = TraineePanel(self.trainee, self.submit, scenario.aircraft, scenario.condition,
                                      self.inputs.embed_html(240) if self.inputs is not None else None)
        if not is_loopback(host):   # a shared host: the trainee's Stop (every seat's) needs the trainee token
            self.trainee_token = self.guards["trainee"].protect("Stop", "Stop")
        if self.trainee_debrief is not None and self.classroom is None:   # a seat's is on its panel
            self.trainee.gui.add_markdown(f"[Debrief: the runs your instructor released]({self.link(self.trainee_debrief)})")
        self._shimmy_next: dict[str | None, float] = {}   # per seat (None: the single station)
        if require_token is None:
            require_token = not is_loopback(host)
        self.instructor_view = InstructorView(self.instructor, self, require_token)
        if self.classroom is not None:   # the view starts on seat 1: its flow and event log
            self.classroom.seats[0].flow = self.instructor_view.flow
            self.instructor_view.log = self.classroom.seats[0].log
        self.designer_view = None
        if self.designer is not None:
            from .designer import DesignerView
            self.designer_view = DesignerView(self.designer, scenario, Path(record_dir) / "studies")
        self.scenes = []
        try:
            from .scene import StationScene
            # a classroom's trainee scenes are per client (station.classroom)
            self.scenes = [StationScene(self.trainee.scene, scenario.aircraft) if self.classroom is None else None]
            # behind a token the instructor's scene (failures tinted) is each admitted client's own
            # (``InstructorView`` builds it): nothing reaches a client before its token
            if self.instructor_view.token is None:
                self.scenes.append(StationScene(self.instructor.scene, scenario.aircraft, show_failures=True))
        except Exception:
            log.error("3D scene unavailable: %s", traceback.format_exc(limit=2))
        self.frames = 0        # render-loop iterations that drew the scene
        self.restarts = 0      # sim threads replaced after dying
        self._seq = 0
        self._render = threading.Thread(target=self._render_loop if self.classroom is None else
                                        self.classroom.render_loop, name="render", daemon=True)

    # --- commands and messages -----------------------------------------------------------------
    def submit(self, command, source: str = "trainee", seat: int | None = None) -> None:
        """The one way in for every view: a command to the current sim thread; in a classroom to
        seat ``seat`` (0-based, required; a trainee page's go through
        ``Classroom.submit_from_client``, which picks its own seat)."""
        if self.classroom is not None:
            self.classroom.submit(command, source, seat)
            return
        if seat not in (None, 0):
            raise ValueError(f"this station has one seat, not seat {seat!r}")
        self.sim.submit(command, source)

    def _pilot_controls(self, client_id: str, changes: dict) -> None:
        """From the input page (its own thread): the same command path as the sliders."""
        try:
            if self.classroom is not None:   # to the seat of the page's capability only
                self.classroom.submit_from_input_page(self.inputs.seat_of(client_id), SetControls(tuple(changes.items())))
                return
            self.submit(SetControls(tuple(changes.items())), "trainee")
        except Exception as exc:   # validated by the input server already; never raise into it
            log.warning("input page controls refused: %s", exc)

    def _pilot_action(self, client_id: str, action: str) -> None:
        try:
            if self.classroom is not None:
                self.classroom.input_action(self.inputs.seat_of(client_id), action)
                return
            self.panel.action(action)
        except Exception as exc:
            log.warning("input page action %s refused: %s", action, exc)

    def _feel(self, frame: Frame, seat: str | None = None) -> None:
        """What the pilot feels through the stick: a blowout's kick, a shimmying nose wheel. In a
        classroom ``seat`` is the seat's input capability: only that seat's pages shake."""
        if self.inputs is None:
            return
        for ev in frame.events:
            if ev.get("type") == "failure" and ev.get("kind") == "tire_blowout":
                self.inputs.rumble(*RUMBLE_BLOWOUT, seat=seat)
        now = time.perf_counter()
        if now >= self._shimmy_next.get(seat, 0.0) and frame.snap is not None:
            shimmy = {a.spec.strut for a in frame.active_failures if a.spec.kind == "shimmy"}
            if any(s.wow and s.name in shimmy for s in frame.snap.struts):
                self._shimmy_next[seat] = now + 0.25
                self.inputs.rumble(*RUMBLE_SHIMMY, seat=seat)

    def _message(self, level, text, source="trainee"):
        if source in ("instructor", "operator"):
            view = getattr(self, "instructor_view", None)
            if view is not None:
                view.notify("Not applied" if source == "instructor" else "Station", text)
        if source in ("trainee", "operator") and getattr(self, "panel", None) is not None:
            self.panel.messages.append(text)

    def _rate_limited(self, n: int, by_client: dict[int, int], server: str) -> None:
        """Browser messages the guard of ``server`` dropped for a rate limit (station/guard.py),
        ``by_client`` {client id: count}: counted with a sim thread's own drops, which it records
        as a ``commands_dropped`` event on its thread. In a classroom, a seated trainee page's
        drops go to its seat's sim thread, the instructor's page's to the selected seat's (where
        its commands go), and the rest (an unseated page, the designer) to seat 1's."""
        cr = self.classroom
        if cr is None:
            self.sim.count_dropped(n)
            return
        for client_id, count in by_client.items():
            if server == "trainee":
                k = cr.seat_of.get(client_id, 0)
            elif server == "instructor":
                k = cr.selected
            else:
                k = 0
            cr.seats[k].sim.count_dropped(count)

    def link(self, view) -> str | None:
        """The address of one of the station's other pages (for a link on a panel)."""
        if view is None:
            return None
        host = view.server.get_host()
        host = "127.0.0.1" if host in ("", "0.0.0.0", "::") else host
        return f"http://{host}:{view.server.get_port()}"

    def request_exit(self):
        self.stop_event.set()

    def start(self):
        if self.classroom is not None:
            self.classroom.start()
        else:
            self.sim.start()
        self._render.start()

    def _supervise(self) -> None:
        """A sim thread that died (it should not) is replaced by a new one on the same bus."""
        if self.sim.is_alive() or self.stop_event.is_set():
            return
        self.restarts += 1
        log.error("the sim thread died; starting a new one (restart %d)", self.restarts)
        old = self.sim
        self.sim = SimThread(old.scenario, self.record_dir, on_message=self._message, bus=self.bus)
        self.sim._message = "The simulation was restarted after an internal error."
        self.sim.start()

    def _render_loop(self):
        period = 1.0 / RENDER_HZ
        next_inst = next_plot = 0.0
        while not self.stop_event.is_set():
            t0 = time.perf_counter()
            try:
                self._supervise()
                frames = self.bus.since(self._seq)
                if frames:
                    self._seq = frames[-1].seq
                for f in frames:
                    self.panel.consume(f.for_trainee())
                    self.instructor_view.consume(f)
                    self._feel(f)
                latest = frames[-1] if frames else None
                if latest is not None and latest.snap is not None:
                    drawn = False
                    for sc, clients, fr, camera, forces in self._scene_targets(latest):
                        if not clients:
                            continue
                        sc.update(fr.snap, show_forces=forces)
                        drawn = True
                        for client in clients:
                            mode = camera(client)
                            if mode != "free":
                                sc.follow_camera(client, mode, fr.snap)
                    self.frames += drawn
                if t0 >= next_inst:
                    next_inst = t0 + 1.0 / INSTRUMENT_HZ
                    self.panel.update_instruments()
                    if self.inputs is not None:   # the page's throttle keys ramp from what the slider shows
                        self.inputs.publish_state({"throttle": float(self.panel.sliders["throttle"].value)})
                    self.instructor_view.update()
                if t0 >= next_plot:
                    next_plot = t0 + 1.0 / PLOT_HZ
                    self.panel.update_plot()
            except Exception:
                log.error("render failed: %s", traceback.format_exc(limit=3))
            idle = not any((self.trainee.get_clients(), self.instructor.get_clients()))
            # nobody watching: the sim keeps real time on fewer wake-ups and frames (CPU near idle)
            self.sim.wake_s, self.sim.frame_period = (0.01, 0.2) if idle else (0.002, 1.0 / 60.0)
            time.sleep(max(0.0, (IDLE_S if idle else period) - (time.perf_counter() - t0)))

    def _scene_targets(self, latest: Frame):
        """(scene, its clients, the frame it draws, camera of a client, force arrows) for each
        scene: the trainees' (the trainee's frame), the instructors' (the whole frame)."""
        iv = self.instructor_view
        out = []
        if self.scenes:
            out.append((self.scenes[0], list(self.trainee.get_clients().values()), latest.for_trainee(),
                        self.panel.camera_mode, bool(self.panel.gui_forces.value)))
        if len(self.scenes) > 1:
            out.append((self.scenes[1], list(self.instructor.get_clients().values()), latest, iv.camera_mode,
                        iv.show_forces))
        for entry in list(iv.clients.values()):
            if entry.get("scene") is not None:
                out.append((entry["scene"], [entry["client"]], latest, iv.camera_mode, bool(entry["forces"].value)))
        return out

    def shutdown(self):
        self.stop_event.set()
        if self.classroom is not None:
            self.classroom.stop()
        else:
            self.sim.stop_thread()
        if self._render.is_alive() and self._render is not threading.current_thread():
            self._render.join(5.0)
        for extra in (self.inputs, self.debrief, *self.trainee_debriefs):
            if extra is not None:
                try:
                    extra.stop()
                except Exception:
                    pass
        for srv in (self.trainee, self.instructor, self.designer):
            if srv is None:
                continue
            try:
                srv.stop()
            except Exception:
                pass
