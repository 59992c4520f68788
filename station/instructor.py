"""The instructor's view (its own viser server): the failure flows of ``flow.py`` as panels, the
flight status, the event log, the landing report and lesson files. Built per client, after the
access token when the server is reachable from other machines (a modal asks for it; wrong tokens
are refused, logged and slowed down).

It reads the run only through frames (``consume`` each one, ``update`` the widgets) and acts on
it only through commands (``Station.submit``); callbacks change the flow under a lock and then
redraw, and drawing never changes the flow. The panel is ordered by the workflow: the current
step first, then the status, the event log and the landing report.
"""
from __future__ import annotations

import ipaddress
import logging
import re
import secrets
import threading
import time
import tomllib
import traceback
from typing import Any

import tomli_w

from sim_core.commands import InjectFailure, Restart, Stop
from sim_core.config import ConfigError
from sim_core.failures import KIND_LABELS, KINDS, SEVERITY_LABELS
from sim_core.frames import Frame
from sim_core.scenario import CONDITIONS, scenario_from_dict
from . import environment as ENV
from . import flow as F
from . import views as V
from .app import CONDITION_LABELS, CameraMenu

log = logging.getLogger("station.instructor")

MAX_LESSON_BYTES = 256 * 1024
TOKEN_DELAY_S = 1.0          # a wrong token costs this long (per client) before the next try
# a lesson runs long enough, headless, to reach the stop
LESSON_DURATION_S = {"runway": 60.0, "short_approach": 120.0, "long_approach": 240.0}
_NAME = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
TITLES = {"mode": "Choose the failure mode", "location": "Predetermined: failure location",
          "type": "Predetermined: failure type", "trigger": "Predetermined: trigger and pilot-caused thresholds",
          "condition": "Predetermined: flight condition", "control": "Control module",
          "rt_condition": "Real time: flight condition", "rt_control": "Real time: control module and failures",
          "exited": "Session ended"}


def is_loopback(host: str) -> bool:
    if host in ("localhost",):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def kind_label(kind: str) -> str:
    return KIND_LABELS.get(kind, kind)


def severity_title(kind: str) -> str:
    what, unit = SEVERITY_LABELS[kind]
    lo, hi = KINDS[kind].severity
    return f"{what.capitalize()} [{unit}] ({lo:g}-{hi:g})"


class InstructorView:
    def __init__(self, server, station, require_token: bool):
        self.server = server
        self.station = station
        self.lock = threading.RLock()
        # one redraw at a time: callbacks (viser's threads) and the render thread all redraw, and
        # two at once would each remove the same old step and add a step of their own
        self._render_lock = threading.RLock()
        self.aircraft = station.scenario.aircraft
        self.flow = F.FailureFlow(self.aircraft)
        self.token = secrets.token_urlsafe(9) if require_token else None
        self.refused = 0
        self.clients: dict[int, dict] = {}
        self.log = V.EventLog()
        self.frame: Frame | None = None
        self.seat = 0     # the seat the flows, log and report act on (a classroom; 0 otherwise)
        # runway and wind for Start from a loaded lesson (a panel with "Use at Start" wins)
        self.env_lesson: tuple[dict, dict] | None = None
        self._strut_by_label = {V.strut_label(n): n for n in self.aircraft.strut_names}
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(lambda c: self.clients.pop(c.client_id, None))

    # --- access ----------------------------------------------------------------------------
    def _on_connect(self, client) -> None:
        try:
            if self.token is None:
                self._build(client)
            else:
                self._ask_token(client)
        except Exception:
            log.error("instructor view failed: %s", traceback.format_exc(limit=3))

    def _ask_token(self, client) -> None:
        with client.gui.add_modal("Instructor access") as modal:
            client.gui.add_markdown("Enter the access token printed by the station at start-up.")
            gui_token = client.gui.add_text("Token", "")
            gui_ok = client.gui.add_button("Enter")
        last = [0.0]

        def check(_event):
            now = time.monotonic()
            if now - last[0] < TOKEN_DELAY_S:   # too soon after a wrong one: not even tried
                client.add_notification(title="Wait", body="Wait a second after a wrong token.",
                                        auto_close_seconds=3.0, color="yellow")
                return
            if secrets.compare_digest(str(gui_token.value).strip(), self.token):
                modal.close()
                self._build(client)
            else:
                last[0] = now
                self.refused += 1
                if self.refused <= 20 or self.refused % 100 == 0:
                    log.warning("instructor view: wrong token refused (client %s, %d so far)", client.client_id,
                                self.refused)
                client.add_notification(title="Access refused", body="Wrong token.", auto_close_seconds=5.0,
                                        color="red")
                gui_token.value = ""
        gui_ok.on_click(check)

    def notify(self, title: str, body: str) -> None:
        """A notification on every instructor client (a refused command, for example)."""
        for entry in list(self.clients.values()):
            try:
                entry["client"].add_notification(title=title, body=body, auto_close_seconds=8.0, color="yellow")
            except Exception:
                pass

    @property
    def show_forces(self) -> bool:
        """Force arrows in the instructor's scene (one scene for all instructor screens)."""
        return any(bool(e["forces"].value) for e in list(self.clients.values()) if "forces" in e)

    def camera_mode(self, client) -> str:
        entry = self.clients.get(client.client_id)
        return entry["camera"].mode if entry is not None else "free"

    # --- building ----------------------------------------------------------------------------
    def _build(self, client) -> None:
        gui = client.gui
        entry: dict[str, Any] = {"client": client, "setup": None}
        classroom = getattr(self.station, "classroom", None)
        if classroom is not None:   # the class overview and seat selector (behind the token, like all of this)
            classroom.build_instructor(client, entry, self)
        with gui.add_folder("Exercise", expand_by_default=True) as holder:
            entry["holder"] = holder
            entry["setup_md"] = gui.add_markdown("")
        with gui.add_folder("Runway and wind", expand_by_default=False):
            base_raw = self.station.sim.base_scenario.raw
            env_raw = dict(base_raw.get("environment", {}))
            entry["env"] = ENV.EnvironmentPanel(
                gui, submit=self._env_submit, now_s=self._now_s,
                notify=lambda title, body: client.add_notification(title=title, body=body, auto_close_seconds=6.0,
                                                                   color="yellow"),
                initial_runway=base_raw.get("runway"),
                initial_wind={k: v for k, v in env_raw.items() if k in ENV.WIND_KEYS})
        with gui.add_folder("Flight status"):
            entry["status"] = gui.add_markdown("")
            entry["camera"] = CameraMenu(gui, self.aircraft)
            entry["forces"] = gui.add_checkbox("Force arrows", False)
        with gui.add_folder("Event log"):
            entry["log"] = gui.add_markdown("(no events yet)")
        with gui.add_folder("Landing report"):
            entry["report"] = gui.add_markdown("(no landing yet)")
        with gui.add_folder("Station", expand_by_default=False):
            deb = self.station.link(getattr(self.station, "debrief", None))
            if deb:
                gui.add_markdown(f"[Debrief of the recorded runs]({deb}) (release a run there to the trainee)")
            shut = gui.add_button("Shut down the station", color="red")
        shut.on_click(self._cb(lambda e: self._confirm_shutdown(client), entry))
        if self.token is not None:
            try:   # this client's own scene (module docstring of app.py)
                from .scene import StationScene
                entry["scene"] = StationScene(client.scene, self.aircraft, show_failures=True)
            except Exception:
                log.error("instructor scene unavailable: %s", traceback.format_exc(limit=2))
        self.clients[client.client_id] = entry
        self._render(entry)

    def _now_s(self) -> float:
        f = self.frame
        t = getattr(getattr(f, "snap", None), "t_s", 0.0) if f is not None else 0.0
        return float(t) if t is not None and t == t else 0.0

    def _env_submit(self, cmd) -> None:
        with self.lock:
            self.submit(cmd)

    def env_tables(self) -> tuple[dict, dict] | None:
        """Runway and wind for Start and Save lesson: a panel's with "Use at Start" ticked, or a
        loaded lesson's, or None (the scenario's own)."""
        for e in list(self.clients.values()):
            panel = e.get("env")
            if panel is not None:
                t = panel.lesson_tables()
                if t is not None:
                    return t
        return self.env_lesson

    def _with_env(self, raw: dict) -> dict:
        t = self.env_tables()
        return ENV.merge_into(raw, *t) if t is not None else raw

    def _confirm_shutdown(self, client) -> None:
        with client.gui.add_modal("Shut down the station?") as modal:
            client.gui.add_markdown("This ends the run and closes the trainee's, the instructor's and the designer's "
                                    "pages. The recordings stay in the record folder.")
            yes = client.gui.add_button("Shut down", color="red")
            no = client.gui.add_button("Cancel")
        yes.on_click(lambda e: (modal.close(), self.station.request_exit()))
        no.on_click(lambda e: modal.close())

    def _cb(self, fn, entry):
        """A callback that changes the flow, re-renders every client and reports bad input."""
        def wrapper(event):
            try:
                with self.lock:
                    fn(event)
            except (F.FlowError, ConfigError) as exc:
                c = getattr(event, "client", None) or entry["client"]
                c.add_notification(title="Not possible", body=str(exc), auto_close_seconds=6.0, color="yellow")
            except Exception as exc:
                log.error("instructor callback failed: %s", traceback.format_exc(limit=3))
                c = getattr(event, "client", None) or entry["client"]
                c.add_notification(title="Error", body=str(exc), auto_close_seconds=8.0, color="red")
            self.render_all()
        return wrapper

    def render_all(self) -> None:
        for entry in list(self.clients.values()):
            try:
                self._render(entry)
            except Exception:
                log.error("instructor render failed: %s", traceback.format_exc(limit=3))

    def _active(self) -> tuple:
        f = self.frame
        return tuple(a.spec for a in f.active_failures) if f is not None else ()

    def setup_md(self) -> str:
        fl = self.flow
        title = TITLES[fl.state]
        if fl.state == F.RT_CONTROL:
            items = self._active()
            head = "Active failures"
        else:
            items = tuple(fl.loaded)
            head = "Loaded failures"
        lines = "\n".join(f"- {V.strut_label(f.strut)}: "
                          f"{V.describe_failure(f.kind, f.severity, f.frequency_hz)}" for f in items) or "- none"
        who = F.PILOTS[fl.pilot] + (f" (hand-over at {fl.handover_height_m:g} m)" if fl.pilot == "handover" else "")
        env = ""
        try:
            t = self.env_tables()
        except ConfigError as exc:
            t, env = None, f"  \nRunway and wind at Start: **{exc}**"
        if t is not None:
            rw = ENV.SetRunway.of(**t[0]).condition.describe()
            env = f"  \nRunway and wind at Start: {rw}; {ENV.describe_wind(t[1])}"
        return f"**{title}**  \nWho flies: {who}{env}  \n{head}:\n{lines}"

    def _render(self, entry) -> None:
        """Draw the current step of the flow (reads the flow, never changes it); one redraw at a
        time (``_render_lock``)."""
        gui = entry["client"].gui
        with self._render_lock:
            if entry["setup"] is not None:
                entry["setup"].remove()
            fl = self.flow
            entry["setup_md"].content = self.setup_md()
            cb = lambda fn: self._cb(fn, entry)  # noqa: E731
            with entry["holder"]:
                with gui.add_folder("Step", expand_by_default=True) as folder:
                    entry["setup"] = folder
                    self._draw_step(gui, cb, fl)

    def _draw_step(self, gui, cb, fl) -> None:
        st = fl.state
        if st == F.MODE:
            gui.add_button("Predetermined failures").on_click(cb(lambda e: fl.choose_mode("predetermined")))
            gui.add_button("Real-time failures").on_click(cb(lambda e: fl.choose_mode("real_time")))
            up = gui.add_upload_button("Load lesson file")
            up.on_upload(cb(lambda e: self._load_lesson(e, up)))
        elif st == F.LOCATION:
            for s in fl.locations():
                gui.add_button(V.strut_label(s)).on_click(cb(lambda e, s=s: fl.choose_location(s)))
            gui.add_button("No predetermined failure").on_click(cb(lambda e: fl.choose_location(None)))
            if fl.loaded:
                gui.add_button("Continue to the trigger", color="green").on_click(cb(lambda e: fl.continue_()))
            gui.add_button("Back to the mode choice").on_click(cb(lambda e: fl.back_to_mode()))
        elif st in (F.TYPE, F.RT_CONTROL):
            if st == F.RT_CONTROL:
                self._control_buttons(gui, cb)
                labels = tuple(V.strut_label(s) for s in fl.locations())
                loc = gui.add_dropdown("Failure location", labels, initial_value=V.strut_label(fl.location))
                loc.on_update(cb(lambda e: e.client is not None and fl.choose_location(self._strut_by_label[loc.value])))
            self._failure_picker(gui, cb)
            if st == F.TYPE:
                gui.add_button("Return to location").on_click(cb(lambda e: fl.return_to_location()))
        elif st == F.TRIGGER:
            trig = gui.add_dropdown("Trigger", ("at initialisation", "seconds after touchdown"),
                                    initial_value="at initialisation" if fl.trigger == "init" else "seconds after touchdown")
            delay = gui.add_number("Delay after touchdown [s]", fl.delay_s, min=0.0, max=600.0, step=0.1)

            def set_trig(e):
                if trig.value == "at initialisation":
                    fl.set_trigger("init")
                else:
                    fl.set_trigger("after_contact", float(delay.value))
            trig.on_update(cb(lambda e: e.client is not None and set_trig(e)))
            delay.on_update(cb(lambda e: e.client is not None and set_trig(e)))
            for name, label in (("tire_burst_N", "Tire burst force [N]"), ("strut_jam_N", "Strut jam force [N]"),
                                ("strut_sever_N", "Strut sever force [N]")):
                value = fl.thresholds.get(name)
                on = gui.add_checkbox(f"{label}: on", value is not None)
                num = gui.add_number(label, value if value is not None else
                                     (F.DEFAULT_SEVER_N if name == "strut_sever_N" else 60000.0),
                                     min=1000.0, max=1.0e7, step=100.0)

                def set_th(e, name=name, on=on, num=num):
                    fl.set_threshold(name, float(num.value) if on.value else None)
                on.on_update(cb(lambda e, f=set_th: e.client is not None and f(e)))
                num.on_update(cb(lambda e, f=set_th: e.client is not None and f(e)))
            gui.add_button("Continue to the flight condition", color="green").on_click(cb(lambda e: fl.continue_()))
        elif st in (F.CONDITION, F.RT_CONDITION):
            self._condition_dropdown(gui, cb)
            gui.add_button("Continue to the control module", color="green").on_click(cb(lambda e: fl.continue_()))
            if st == F.RT_CONDITION:
                gui.add_button("Back to the mode choice").on_click(cb(lambda e: fl.back_to_mode()))
        elif st == F.CONTROL:
            self._control_buttons(gui, cb)
            gui.add_button("New failure").on_click(cb(lambda e: fl.new_failure()))
            gui.add_button("Save lesson file").on_click(cb(self._save_lesson))
            up = gui.add_upload_button("Load lesson file")
            up.on_upload(cb(lambda e: self._load_lesson(e, up)))
        elif st == F.EXITED:
            gui.add_markdown("The session has ended; the station keeps running for the trainee.")
            gui.add_button("Back to the mode choice").on_click(cb(lambda e: fl.back_to_mode()))

    def _condition_dropdown(self, gui, cb) -> None:
        fl = self.flow
        cond = gui.add_dropdown("Flight condition", tuple(CONDITION_LABELS[c] for c in CONDITIONS),
                                initial_value=CONDITION_LABELS[fl.condition])
        by_label = {v: k for k, v in CONDITION_LABELS.items()}
        cond.on_update(cb(lambda e: e.client is not None and fl.choose_condition(by_label[cond.value])))
        pilots = {v: k for k, v in F.PILOTS.items()}
        who = gui.add_dropdown("Who flies the approach", tuple(pilots), initial_value=F.PILOTS[fl.pilot])
        height = gui.add_number("Hand-over height (wheels) [m]", fl.handover_height_m, min=5.0, max=1000.0, step=5.0)

        def set_who(e):
            fl.set_pilot(pilots[who.value], float(height.value))
        who.on_update(cb(lambda e: e.client is not None and set_who(e)))
        height.on_update(cb(lambda e: e.client is not None and set_who(e)))

    def _control_buttons(self, gui, cb) -> None:
        self._condition_dropdown(gui, cb)
        gui.add_button("Start / Restart", color="green").on_click(cb(lambda e: self._start()))
        gui.add_button("Stop").on_click(cb(lambda e: self.submit(Stop())))
        gui.add_button("Back to the mode choice").on_click(cb(lambda e: self.flow.back_to_mode()))

    def _failure_picker(self, gui, cb) -> None:
        fl = self.flow
        active = self._active()
        kinds = fl.kinds(active=active)
        if not kinds:
            gui.add_markdown(f"No more failures possible on {V.strut_label(fl.location or '')}.")
            return
        labels = {kind_label(k): k for k in kinds}
        choose = "(choose a failure type)"
        current = kind_label(fl.kind) if fl.kind in kinds else choose
        options = tuple(labels) if current != choose else (choose, *labels)
        kind = gui.add_dropdown("Failure type", options, initial_value=current)
        kind.on_update(cb(lambda e: e.client is not None and kind.value in labels
                          and fl.choose_kind(labels[kind.value], active=self._active())))
        if fl.kind not in kinds:
            return
        rng = KINDS[fl.kind].severity
        if rng is not None:
            sev = gui.add_slider(severity_title(fl.kind), rng[0], rng[1], (rng[1] - rng[0]) / 100.0,
                                 fl.severity if fl.severity is not None else rng[0])
            sev.on_update(cb(lambda e: e.client is not None and fl.set_severity(float(sev.value))))
        if fl.kind == "shimmy":
            fq = gui.add_slider("Shimmy frequency [Hz]", 0.1, 30.0, 0.1, fl.frequency_hz or 10.0)
            fq.on_update(cb(lambda e: e.client is not None and fl.set_frequency(float(fq.value))))
        label = "Load failure (now)" if fl.state == F.RT_CONTROL else "Load failure"
        gui.add_button(label, color="orange").on_click(cb(lambda e: self._load_failure()))

    # --- actions ------------------------------------------------------------------------------
    def _load_failure(self) -> None:
        fl = self.flow
        spec = fl.load_failure(active=self._active())
        if fl.state == F.RT_CONTROL:
            # whether it fits what is active by the time it arrives is for the run to say
            self.submit(InjectFailure(spec))

    def _base_raw(self) -> dict:
        base = self.station.sim.base_scenario
        raw = dict(base.raw)
        raw["aircraft"] = base.aircraft_ref
        return raw

    def exercise(self):
        """The scenario the flow describes now (validated; nothing changes on an error)."""
        fl = self.flow
        base = self.station.sim.base_scenario
        if fl.mode == "predetermined":
            raw = fl.lesson(self._base_raw())
        else:
            raw = {k: v for k, v in self._base_raw().items() if k not in ("initial", "failures", "thresholds")}
            raw["condition"] = fl.condition
            raw = fl.with_pilot(raw)
        if raw.get("condition") != base.condition:
            raw.pop("initial", None)
        raw = self._with_env(raw)
        return scenario_from_dict(raw, base.source or None, aircraft_dict=base.aircraft_raw)

    def submit(self, command) -> None:
        """An instructor's command, to the selected seat's simulation."""
        self.station.submit(command, "instructor", seat=self.seat)

    def _start(self) -> None:
        self.submit(Restart(scenario=self.exercise()))

    def lesson_text(self) -> str:
        raw = self._with_env(self.flow.lesson(self._base_raw()))
        cond = raw.get("condition", "runway")
        raw["duration_s"] = max(float(raw.get("duration_s", 0.0)), LESSON_DURATION_S.get(cond, 60.0))
        return "# lesson saved by the instructor station\n" + tomli_w.dumps(raw)

    def _save_lesson(self, event) -> None:
        if event.client is not None:
            event.client.send_file_download("lesson.toml", self.lesson_text().encode())

    def _load_lesson(self, event, handle) -> None:
        up = handle.value
        if up is None:
            return
        if len(up.content) > MAX_LESSON_BYTES:
            raise ConfigError(up.name, "", None, f"is {len(up.content) // 1024} KiB: a lesson file is at most "
                                                 f"{MAX_LESSON_BYTES // 1024} KiB")
        try:
            raw = tomllib.loads(up.content.decode("utf-8"))
        except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(up.name, "", None, f"is not a TOML scenario: {exc}") from None
        base = self.station.sim.base_scenario
        ref = raw.setdefault("aircraft", base.aircraft_ref)
        # a lesson names an aircraft the station knows; it never opens a path on the station
        if not isinstance(ref, str) or not _NAME.match(ref):
            raise ConfigError(up.name, "aircraft", ref, "must be the name of one of the station's aircraft")
        scen = scenario_from_dict(raw, up.name, aircraft_dict=base.aircraft_raw if ref == base.aircraft_ref else None)
        self.flow.load_lesson(scen)
        env_raw = dict(raw.get("environment", {}))
        wind = {k: v for k, v in env_raw.items() if k in ENV.WIND_KEYS}
        self.env_lesson = (dict(raw.get("runway", {})), wind) if ("runway" in raw or wind) else None
        for e in list(self.clients.values()):   # the lesson's conditions, not a panel's, at Start
            if e.get("env") is not None:
                e["env"].gui_at_start.value = False
        if event.client is not None:
            event.client.add_notification(title="Lesson loaded", body=f"{up.name}: {len(scen.failures)} failure(s)",
                                          auto_close_seconds=4.0)

    # --- frames (render thread) --------------------------------------------------------------
    def consume(self, frame: Frame) -> None:
        """Every frame, in order: the event log."""
        self.log.add(frame)
        prev = self.frame
        self.frame = frame
        if self.flow.state == F.RT_CONTROL and prev is not None and prev.active_failures != frame.active_failures:
            with self.lock:
                before = self.flow.kind
                self.flow.refresh(self._active())
                changed = before != self.flow.kind
            if changed or frame.new_run:
                self.render_all()

    def update(self) -> None:
        f = self.frame
        if f is None or not self.clients:
            return
        log_md = "```\n" + self.log.text() + "\n```"
        report = V.landing_report(f, self.log)
        status = V.status_md(f) + (f"  \n**{f.message}**" if f.message else "")
        setup = self.setup_md()
        for entry in list(self.clients.values()):
            if entry.get("env") is not None:
                entry["env"].update(f)
            entry["log"].content = log_md
            entry["report"].content = report
            entry["status"].content = status
            entry["setup_md"].content = setup
