"""The debrief: replay any recorded run in the 3D view with a timeline, events, plots, instruments
and the graded report (docs/debrief.md).

``DebriefView(server, record_dir, aircraft)`` runs on its own viser server (or a port number: it
starts one). It lists the runs of the record folder (date, condition, failures, touchdown sink
rate, outcome; broken, old, truncated and live folders with a message), opens one and plays it
in its own ``StationScene`` with a camera menu per screen and force arrows: play / pause, speed
0.25x-4x, a timeline slider (with the events as marks) to scrub, a record back and forth, a jump
to each event; plots of the whole run with the current time as a red line; the instruments
(``views.instruments_md``) of the recorded state at that time; the graded report
(``sim_core.report``, also written as ``report.json``).

The logic is in ``DebriefRun`` (one opened run: frames at any time, event marks, plots, report)
and ``list_runs`` / ``scan_run`` (the run table): pure, no server, tested directly. The view's
playback thread (~30 Hz) is the only one that draws; GUI callbacks only change the playback state
under a lock and never raise into viser.

Releasing a run to the trainee: the instructor's view (``release(run_id)``, or its "Release to
the trainee" button) adds the run to a shared ``Releases``; a second ``DebriefView`` built with
``trainee=True`` and the same ``Releases`` (on the trainee's port or its own) lists only released
runs, and draws the scene without the failure tint. ``view.released`` is the released run ids, and
``Releases.on_change`` is called on every release (for the station to, e.g., notify the trainee).
"""
from __future__ import annotations

import json
import logging
import math
import threading
import time
import traceback
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from types import MappingProxyType
from typing import Callable, Mapping

import numpy as np

from sim_core.conditions import RUNWAY_LENGTH_M
from sim_core.frames import Frame, RunInfo, frames_from_recording, interpolate_row
from sim_core.params import AircraftParams, aircraft_from_dict
from sim_core.report import LIVE_S, RunData, grade_data, read_run, report_md
from station import views as V

log = logging.getLogger(__name__)

PLAYBACK_HZ = 30.0
REFRESH_S = 5.0                    # the run table is read again this often while a screen is open
SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x")
PLOT_POINTS = 1500                 # whole-run plots decimated to about this many points
JUMP_TYPES = ("failure", "touchdown", "threshold", "structure_contact", "excursion", "handover", "command", "error")
NO_RUN = "(no run)"
NO_EVENT = "(no events)"


# --- the run table ---------------------------------------------------------------------------------
@dataclass
class RunEntry:
    """One row of the run table."""
    run_id: str
    path: Path
    date: str = ""
    condition: str = "?"
    failures: str = "none"
    sink_rate: str = "-"
    outcome: str = ""
    state: str = "complete"        # complete | live | truncated | broken | old
    message: str = ""

    @property
    def openable(self) -> bool:
        return self.state != "broken"

    @property
    def option(self) -> str:
        tag = {"live": " (live)", "truncated": " (truncated)", "broken": " (cannot open)", "old": " (old format)"}
        return self.run_id + tag.get(self.state, "")


def _date_of(run_id: str, path: Path) -> str:
    try:
        return datetime.strptime("-".join(run_id.split("-")[:2]), "%Y%m%d-%H%M%S").strftime("%Y-%m-%d %H:%M:%S")
    except ValueError:
        try:
            return datetime.fromtimestamp(path.stat().st_mtime).strftime("%Y-%m-%d %H:%M:%S")
        except OSError:
            return ""


def _events_of(path: Path) -> tuple[list[dict], int]:
    out, bad = [], 0
    try:
        for line in path.read_text().splitlines():
            if not line.strip():
                continue
            try:
                ev = json.loads(line)
                if isinstance(ev, dict):
                    out.append(ev)
                    continue
            except ValueError:
                pass
            bad += 1
    except (OSError, UnicodeDecodeError):
        bad += 1
    return out, bad


def _outcome(events: list[dict], summary: dict | None, report: dict | None) -> str:
    words = []
    if report is not None and report.get("overall") in ("pass", "fail"):
        words.append(f"report {str(report['overall']).upper()}")
    exc = [e for e in events if e.get("type") == "excursion"]
    if exc:
        words.append(f"excursion ({exc[0].get('where')})")
    if any(e.get("type") == "threshold" and e.get("threshold") == "strut_sever_N" for e in events):
        words.append("strut severed")
    if any(e.get("type") == "structure_contact" for e in events):
        words.append("structure contact")
    if any(e.get("type") == "error" for e in events):
        words.append("error")
    final = (summary or {}).get("final") or {}
    if not exc and isinstance(final, dict) and final.get("gs_mps") is not None:
        try:
            gs = float(final["gs_mps"])
            words.append("stopped" if gs < 0.5 else f"rolling {gs:.0f} m/s at the end" if any(
                e.get("type") == "touchdown" for e in events) or float(final.get("h_cg_m", 9)) < 3 else "airborne at the end")
        except (TypeError, ValueError):
            pass
    return ", ".join(words) or "-"


def scan_run(path: Path, live_s: float = LIVE_S) -> RunEntry:
    """A run table row from a folder, reading only the small files (the telemetry's header and
    its last byte); never raises."""
    e = RunEntry(run_id=path.name, path=path, date=_date_of(path.name, path))
    try:
        files = {f.name: f for f in path.iterdir() if f.is_file()}
    except OSError as exc:
        e.state, e.message = "broken", f"unreadable folder: {exc}"
        return e
    problems = []
    tel = files.get("telemetry.csv")
    if tel is None:
        e.state, e.message = "broken", "no telemetry.csv: not a run folder"
        return e
    try:
        with tel.open("rb") as fh:
            head = fh.readline().decode("utf-8", "replace")
            size = tel.stat().st_size
            if size > len(head):
                fh.seek(-1, 2)
                last = fh.read(1)
            else:
                last = b"\n"
    except OSError as exc:
        e.state, e.message = "broken", f"telemetry.csv unreadable: {exc}"
        return e
    cols = head.strip().split(",")
    if not head.strip():
        e.state, e.message = "broken", "telemetry.csv is empty"
        return e
    if "t_s" not in cols:
        e.state, e.message = "broken", "telemetry.csv has no t_s column"
        return e
    if size <= len(head.encode()):
        problems.append("telemetry.csv has no rows yet")
    if last != b"\n":
        problems.append("telemetry.csv: last row incomplete")
    events, bad = _events_of(files["events.jsonl"]) if "events.jsonl" in files else ([], 0)
    if "events.jsonl" not in files:
        problems.append("no events.jsonl")
    elif bad:
        problems.append(f"events.jsonl: {bad} unreadable lines")
    summary = None
    if "summary.json" in files:
        try:
            summary = json.loads(files["summary.json"].read_text())
            if not isinstance(summary, dict):
                summary, _ = None, problems.append("summary.json is not a table")
        except (ValueError, OSError):
            problems.append("summary.json unreadable")
    report = None
    if "report.json" in files:
        try:
            report = json.loads(files["report.json"].read_text())
        except (ValueError, OSError):
            report = None
    if summary is not None and summary.get("complete") is False:
        e.state = "truncated"
        problems.insert(0, "the recording stopped early: " + str(summary.get("recording_error") or "write error"))
    if "summary.json" not in files:
        newest = max((f.stat().st_mtime for f in files.values()), default=0.0)
        if time.time() - newest < live_s:
            e.state = "live"
            problems.insert(0, "still being recorded")
        else:
            e.state = "truncated"
            problems.insert(0, "no summary.json: the run did not end cleanly")
    missing = [c for c in ("x_m", "y_m", "h_cg_m", "gs_mps", "phi_deg", "theta_deg", "psi_deg") if c not in cols]
    if missing or "scenario.toml" not in files:
        if e.state == "complete":
            e.state = "old"
        problems.append("older recording format" + (f": no {', '.join(missing)}" if missing else ": no scenario.toml"))
    if size <= len(head.encode()) and e.state != "live":
        e.state = "broken"
    cond = (summary or {}).get("condition")
    if not cond:
        parts = path.name.split("-")
        cond = parts[2] if len(parts) >= 3 else "?"
    e.condition = str(cond)
    fails = [ev for ev in events if ev.get("type") == "failure"]
    e.failures = ", ".join(f"{V.strut_label(str(f.get('strut')))} {str(f.get('kind', '')).replace('_', ' ')}"
                           for f in fails) or "none"
    td = next((ev for ev in events if ev.get("type") == "touchdown"), None)
    if td is not None:
        try:
            e.sink_rate = f"{float(td['sink_rate_mps']):.2f} m/s"
        except (KeyError, TypeError, ValueError):
            pass
    e.outcome = "live" if e.state == "live" else _outcome(events, summary, report)
    e.message = "; ".join(problems)
    return e


def _signature(path: Path) -> tuple:
    try:
        return tuple(sorted((f.name, f.stat().st_mtime_ns, f.stat().st_size) for f in path.iterdir()))
    except OSError:
        return ()


def list_runs(record_dir: str | Path, cache: dict | None = None) -> list[RunEntry]:
    """The run table of a record folder, newest first; never raises. ``cache`` (a dict kept by
    the caller): folders whose files have not changed are not read again; live ones always are."""
    root = Path(record_dir)
    try:
        dirs = [p for p in root.iterdir() if p.is_dir()]
    except OSError:
        return []
    out = []
    for p in dirs:
        sig = _signature(p) if cache is not None else None
        hit = cache.get(p) if cache is not None else None
        if hit is not None and hit[0] == sig and hit[1].state != "live":
            out.append(hit[1])
            continue
        try:
            entry = scan_run(p)
        except Exception as exc:   # a folder we cannot even describe is still listed
            entry = RunEntry(run_id=p.name, path=p, state="broken", message=f"cannot read: {exc}")
        if cache is not None:
            cache[p] = (sig, entry)
        out.append(entry)
    return sorted(out, key=lambda r: (r.date, r.run_id), reverse=True)


def runs_md(entries: list[RunEntry], current: str | None = None) -> str:
    if not entries:
        return "(no recorded runs in this folder yet)"
    lines = ["| run | date | condition | failures | touchdown | outcome |", "|---|---|---|---|---|---|"]
    for r in entries:
        name = f"**{r.option}**" if r.run_id == current else r.option
        outcome = r.outcome if not r.message else f"{r.outcome} ({r.message})" if r.outcome else r.message
        lines.append(f"| {name} | {r.date} | {r.condition} | {r.failures} | {r.sink_rate} | {outcome} |")
    return "\n".join(lines)


# --- one opened run --------------------------------------------------------------------------------
def _aircraft_of(data: RunData, fallback: AircraftParams | None) -> tuple[AircraftParams, str]:
    if data.aircraft_raw:
        try:
            return aircraft_from_dict(dict(data.aircraft_raw), data.path / "aircraft.toml"), ""
        except Exception as exc:
            note = f"aircraft.toml refused ({exc}); drawn with the station's aircraft"
    else:
        note = "no aircraft.toml; drawn with the station's aircraft"
    if fallback is None:
        from sim_core.params import load_aircraft
        fallback = load_aircraft("bizjet")
    return fallback, note


def event_label(ev: Mapping) -> str | None:
    """The jump list's line for an event, or None for one not listed (liftoffs, slips, commands
    other than gear, brake and autopilot ones)."""
    if ev.get("type") not in JUMP_TYPES:
        return None
    line = V.describe_event(ev)
    return None if line is None else line.strip()


def _runway_of(scenario_raw: Mapping):
    """The recorded run's runway condition (docs/runway.md), dry if unreadable."""
    from sim_core.config import ConfigError
    from sim_core.runway import DRY, parse_runway
    try:
        return parse_runway((scenario_raw or {}).get("runway"), "scenario.toml")
    except ConfigError:
        return DRY


class DebriefRun:
    """A recorded run opened for the debrief: the recorded state at any time as a ``Frame``, the
    events to jump to, the whole-run plots and the graded report."""

    def __init__(self, data: RunData, aircraft: AircraftParams | None = None):
        if not data.playable:
            raise ValueError(data.message or "nothing to play")
        self.data = data
        self.aircraft, note = _aircraft_of(data, aircraft)
        self.notes = list(data.problems) + ([note] if note else [])
        self.table = np.ascontiguousarray(data.table)
        self.columns = tuple(data.columns)
        self.times = self.table[:, 0]
        self.events = list(data.events)
        th = data.scenario_raw.get("thresholds") if isinstance(data.scenario_raw.get("thresholds"), dict) else {}
        every = data.record_every or (int(round((self.times[1] - self.times[0]) / data.dt_s)) if len(self.times) > 1 else 1)
        self.info = RunInfo(run_id=data.run_id, condition=data.condition, aircraft=self.aircraft, columns=self.columns,
                            dt_s=data.dt_s, record_every=max(1, every), sever_limit_N=th.get("strut_sever_N"),
                            thresholds=MappingProxyType(dict(th)), record_dir=str(data.path.parent),
                            runway=_runway_of(data.scenario_raw))
        self.jumps = self._jumps()
        self._report: dict | None = None
        self._report_error = ""
        self.history = V.PlotHistory(max_rows=2 * PLOT_POINTS)
        stride = max(1, int(math.ceil(len(self.table) / PLOT_POINTS)))
        rows = self.table[::stride]
        if stride > 1 and rows[-1, 0] != self.times[-1]:
            rows = np.vstack([rows, self.table[-1:]])
        self.history.add(Frame(seq=1, status="stopped", run=self.info, rows=rows, events=tuple(self.events)))

    @property
    def run_id(self) -> str:
        return self.data.run_id

    @property
    def start(self) -> float:
        return float(self.times[0])

    @property
    def end(self) -> float:
        return float(self.times[-1])

    @property
    def record_dt(self) -> float:
        return float(np.median(np.diff(self.times))) if len(self.times) > 1 else self.data.dt_s

    def clamp(self, t: float) -> float:
        t = float(t)
        if not math.isfinite(t):
            return self.start
        return min(self.end, max(self.start, t))

    def row_at(self, t: float) -> dict[str, float]:
        return interpolate_row(self.clamp(t), self.table, self.columns)

    def frame_at(self, t: float) -> Frame:
        """The recorded state at ``t`` (interpolated between records, clamped to the run)."""
        return frames_from_recording(self.table, self.columns, self.events, self.info, [self.clamp(t)])[0]

    def step(self, t: float, n: int) -> float:
        """The time of the record ``n`` records after (``n`` < 0: before) ``t``."""
        eps = 1e-9
        if n > 0:
            k = int(np.searchsorted(self.times, t + eps, side="right")) + n - 1
        else:
            k = int(np.searchsorted(self.times, t - eps, side="left")) + n
        return float(self.times[min(len(self.times) - 1, max(0, k))])

    def _jumps(self) -> list[tuple[float, str, str]]:
        """(time, label, type) of the events to jump to; a burst of one kind of command (a held
        pedal) is one entry; labels unique."""
        out: list[tuple[float, str, str]] = []
        seen: dict[str, int] = {}
        last_cmd: dict[tuple, float] = {}
        for ev in self.events:
            label = event_label(ev)
            if label is None:
                continue
            t = float(ev["t_s"])
            if ev.get("type") == "command":
                key = tuple(sorted((ev.get("changes") or {}).keys())) + (str(ev.get("action")),)
                prev = last_cmd.get(key)
                last_cmd[key] = t
                if prev is not None and t - prev < 1.0:
                    continue
            n = seen.get(label, 0)
            seen[label] = n + 1
            out.append((t, label if n == 0 else f"{label} ({n + 1})", str(ev.get("type"))))
        return out

    def marks(self, limit: int = 24) -> tuple:
        """Timeline marks: the events (labels on the first of each kind), at most ``limit``."""
        short = {"failure": "failure", "touchdown": "touchdown", "threshold": "threshold",
                 "structure_contact": "contact", "excursion": "excursion", "handover": "hand-over"}
        out, labelled = [], set()
        for t, _label, typ in self.jumps:
            if len(out) >= limit:
                break
            word = short.get(typ)
            if word and word not in labelled:
                labelled.add(word)
                out.append((round(t, 3), word))
            else:
                out.append(round(t, 3))
        return tuple(out)

    def jump_time(self, label: str) -> float | None:
        return next((t for t, lab, _ in self.jumps if lab == label), None)

    def report(self) -> dict | None:
        """The graded report (computed once; written to ``report.json`` unless the run is live)."""
        if self._report is None and not self._report_error:
            try:
                self._report = grade_data(self.data)
                if self.data.state != "live":
                    try:
                        (self.data.path / "report.json").write_text(json.dumps(self._report, indent=1) + "\n")
                    except OSError as exc:
                        self.notes.append(f"report.json not written: {exc}")
            except Exception as exc:
                self._report_error = str(exc)
        return self._report

    def report_md(self) -> str:
        rep = self.report()
        if rep is None:
            return f"(no report: {self._report_error})"
        return report_md(rep)

    def plot(self, kind: str, t: float) -> tuple[tuple[str, ...], tuple[np.ndarray, ...]]:
        """The whole run's series of ``kind`` (``views.PLOT_KINDS``) with the current time as a
        last series "now" on its own 0..1 scale: 0 everywhere but a vertical line at ``t``."""
        labels, arrays = self.history.series(kind, self.info.strut_names)
        if len(labels) < 2 or len(arrays[0]) < 2:
            return (), ()
        x = arrays[0]
        t = self.clamp(t)
        k = int(np.searchsorted(x, t, side="left"))
        xs = np.concatenate([x[:k], np.full(4, t), x[k:]])
        ys = [np.concatenate([a[:k], np.full(4, float(np.interp(t, x, a))), a[k:]]) for a in arrays[1:]]
        now = np.zeros(len(xs))
        now[k + 1:k + 3] = 1.0
        return labels + ("now",), (xs, *ys, now)

    def events_md(self, t: float, around: int = 14) -> str:
        if not self.jumps:
            return "(no events recorded)"
        lines = []
        k = sum(1 for tj, _l, _ty in self.jumps if tj <= t + 1e-9)
        lo = max(0, k - around // 2)
        for i, (tj, label, _ty) in enumerate(self.jumps[lo:lo + around], start=lo):
            lines.append(("▶ " if i == k - 1 else "  ") + label)
        return "```\n" + "\n".join(lines) + "\n```"


def where_md(frame: Frame) -> str:
    """Position and loads at the frame's time (markdown)."""
    s = frame.snap
    if s is None:
        return ""
    x, y = s.pos_ned_m[0], s.pos_ned_m[1]
    loads = ", ".join(f"{V.strut_label(st.name)} {st.oleo_force_N / 1000:.1f} kN" for st in s.struts)
    return (f"**Position** x {x:.1f} m from the threshold ({RUNWAY_LENGTH_M - x:.0f} m of runway left), "
            f"y {y:+.2f} m from the centerline  \n**Strut loads** {loads}  \n"
            f"**Brakes** L {s.brake_left:.2f} R {s.brake_right:.2f}  **Steering** {s.steering:+.2f}  "
            f"**Rudder** {s.rudder:+.2f}")


# --- releases --------------------------------------------------------------------------------------
class Releases:
    """The runs the instructor has released to the trainee (thread-safe)."""

    def __init__(self, on_change: Callable[[str], None] | None = None):
        self._lock = threading.Lock()
        self._ids: list[str] = []
        self.on_change = on_change

    def release(self, run_id: str) -> None:
        with self._lock:
            if run_id in self._ids:
                return
            self._ids.append(run_id)
        if self.on_change is not None:
            try:
                self.on_change(run_id)
            except Exception:
                log.error("release callback: %s", traceback.format_exc(limit=2))

    def withdraw(self, run_id: str) -> None:
        with self._lock:
            if run_id in self._ids:
                self._ids.remove(run_id)

    @property
    def ids(self) -> tuple[str, ...]:
        with self._lock:
            return tuple(self._ids)

    def __contains__(self, run_id: str) -> bool:
        return run_id in self.ids


# --- the view --------------------------------------------------------------------------------------
def _safe(fn: Callable, where: str, notify: Callable[[str], None] | None = None):
    def wrapper(event=None, *a, **kw):
        try:
            return fn(event, *a, **kw)
        except Exception as exc:   # nothing raises into viser
            log.error("debrief %s failed: %s", where, traceback.format_exc(limit=3))
            if notify is not None:
                notify(f"{where} failed: {exc}")
    return wrapper


class DebriefView:
    """The debrief page on its own viser server (see the module's docstring).

    ``server``: a ``viser.ViserServer`` or a port number (a server is started on ``host``);
    ``record_dir``: the station's record folder; ``aircraft``: the scene's aircraft (a run is
    drawn with its own ``aircraft.toml`` when its struts match; otherwise the scene is rebuilt);
    ``releases``: shared with the trainee's debrief; ``trainee``: list only released runs and
    hide the failure set-up."""

    def __init__(self, server, record_dir: str | Path, aircraft: AircraftParams | None = None, *,
                 releases: Releases | None = None, trainee: bool = False, host: str = "127.0.0.1",
                 start_thread: bool = True):
        import viser
        from station.app import CameraMenu
        from station.scene import StationScene
        self._owns_server = isinstance(server, int)
        if self._owns_server:
            self.server = viser.ViserServer(host=host, port=server, label="Debrief", verbose=False)
            self.server.scene.set_up_direction("+z")      # as the station's own servers
        else:
            self.server = server
        from station import guard   # browser messages checked before viser applies them (docs/security.md)
        self.guard = guard.install(self.server, "trainee_debrief" if trainee else "debrief")
        try:
            self.server.gui.configure_theme(control_width="large")
        except Exception:
            log.debug("theme not configured", exc_info=True)
        self.record_dir = Path(record_dir)
        self.trainee = bool(trainee)
        self.releases = releases if releases is not None else Releases()
        if aircraft is None:
            from sim_core.params import load_aircraft
            aircraft = load_aircraft("bizjet")
        self.aircraft = aircraft
        self._CameraMenu = CameraMenu
        self._Scene = StationScene
        self.scene = StationScene(self.server.scene, aircraft, show_failures=not self.trainee)
        self._lock = threading.RLock()
        self._slider_lock = threading.Lock()     # a leaf lock: the timeline's swap (``_make_slider``)
        self.run: DebriefRun | None = None
        self.entries: list[RunEntry] = []
        self.t = 0.0
        self.playing = False
        self.speed = 1.0
        self.frame: Frame | None = None
        self.drawn_t: float | None = None        # the time the scene shows
        self.draw_latency_s: list[float] = []    # scrub request -> scene drawn (benchmark)
        self._dirty = False
        self._request_wall: float | None = None
        self._cameras: dict[int, object] = {}
        self._messages: list[str] = []
        self._stop = threading.Event()
        self._wake = threading.Event()           # a seek draws at once, not at the next tick
        self._last_text = self._last_plot = self._last_slider = 0.0
        self._plot_handle = None
        self._plot_key = None
        self._scan_cache: dict = {}
        self._last_refresh = 0.0
        self._build_gui()
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self.refresh()
        self._thread = threading.Thread(target=self._loop, name="debrief-playback", daemon=True)
        if start_thread:
            self._thread.start()

    # ------------------------------------------------------------------ GUI
    def _build_gui(self) -> None:
        gui = self.server.gui
        s = lambda fn, where: _safe(fn, where, self._notify)  # noqa: E731
        gui.add_markdown("## Debrief" + (" (released runs)" if self.trainee else ""))
        with gui.add_folder("Runs"):
            self.gui_runs = gui.add_markdown("")
            self.gui_pick = gui.add_dropdown("Run", (NO_RUN,), initial_value=NO_RUN)
            self.gui_open = gui.add_button("Open the run", color="green")
            self.gui_refresh = gui.add_button("Refresh the list")
            if not self.trainee:
                self.gui_release = gui.add_button("Release to the trainee")
                self.gui_release.on_click(s(lambda e: self.run and self.release(self.run.run_id), "Release"))
            self.gui_message = gui.add_markdown("")
        self.gui_open.on_click(s(lambda e: self.open(self._picked_id()), "Open"))
        self.gui_refresh.on_click(s(lambda e: self.refresh(), "Refresh"))
        with gui.add_folder("Playback") as self.gui_playback_folder:
            self.gui_title = gui.add_markdown("(open a run)")
            self.gui_play = gui.add_button_group("Play", ("Play", "Pause"))
            self.gui_step = gui.add_button_group("Step a record", ("◀ back", "forward ▶"))
            self.gui_speed = gui.add_dropdown("Speed", SPEEDS, initial_value="1x")
            self.gui_time = gui.add_slider("Time [s]", 0.0, 1.0, 0.01, 0.0)
            self.gui_jump = gui.add_dropdown("Jump to event", (NO_EVENT,), initial_value=NO_EVENT)
            self.gui_jump_go = gui.add_button("Jump")
            self.gui_forces = gui.add_checkbox("Force arrows", False)
            self.gui_export = gui.add_button("Export the debrief page (HTML)")
        self.gui_play.on_click(s(lambda e: self.set_playing(self.gui_play.value == "Play"), "Play"))
        self.gui_step.on_click(s(lambda e: self.step(-1 if "back" in self.gui_step.value else 1), "Step"))
        self.gui_speed.on_update(s(lambda e: self.set_speed(float(str(self.gui_speed.value).rstrip("x"))), "Speed"))
        self.gui_time.on_update(s(self._slider_moved, "Timeline"))
        self._slider_order = self.gui_time.order
        self.gui_jump.on_update(s(lambda e: e.client is not None and self.jump(str(self.gui_jump.value)), "Jump"))
        self.gui_jump_go.on_click(s(lambda e: self.jump(str(self.gui_jump.value)), "Jump"))
        self.gui_forces.on_update(s(lambda e: self._touch(), "Force arrows"))
        self.gui_export.on_click(s(self._export_clicked, "Export"))
        with gui.add_folder("Instruments"):
            self.gui_instruments = gui.add_markdown("")
            self.gui_where = gui.add_markdown("")
        with gui.add_folder("Events"):
            self.gui_events = gui.add_markdown("")
        with gui.add_folder("Plots") as self.gui_plots_folder:
            self.gui_plot_pick = gui.add_dropdown("Plot", V.PLOT_KINDS, initial_value=V.PLOT_KINDS[1])
            self.gui_plot_note = gui.add_markdown("")
        self.gui_plot_pick.on_update(s(lambda e: self._touch(plot=True), "Plot"))
        with gui.add_folder("Graded report", expand_by_default=False):
            self.gui_report = gui.add_markdown("")

    def _on_connect(self, client) -> None:
        try:
            with client.gui.add_folder("View (this screen)"):
                cam = self._CameraMenu(client.gui, self.scene.aircraft)
            self._cameras[client.client_id] = cam
            self._touch()
        except Exception:
            log.error("debrief client: %s", traceback.format_exc(limit=2))

    def _on_disconnect(self, client) -> None:
        self._cameras.pop(client.client_id, None)
        try:
            self.scene.forget_client(client)
        except Exception:
            pass

    def camera_mode(self, client) -> str:
        cam = self._cameras.get(client.client_id)
        return cam.mode if cam is not None else "chase"

    def _notify(self, text: str) -> None:
        self._messages = (self._messages + [text])[-4:]
        try:
            self.gui_message.content = "  \n".join(self._messages)
        except Exception:
            pass

    def _picked_id(self) -> str:
        opt = str(self.gui_pick.value)
        return next((r.run_id for r in self.entries if r.option == opt), opt)

    # ------------------------------------------------------------------ actions (any thread)
    @property
    def released(self) -> tuple[str, ...]:
        """The run ids released to the trainee."""
        return self.releases.ids

    def release(self, run_id: str) -> None:
        """Release a run to the trainee's debrief (see the module's docstring)."""
        self.releases.release(run_id)
        self._notify(f"run {run_id} released to the trainee")

    def refresh(self) -> list[RunEntry]:
        """Read the record folder again (also every ``REFRESH_S`` while a screen is open)."""
        entries = list_runs(self.record_dir, self._scan_cache)
        if self.trainee:
            ids = set(self.releases.ids)
            entries = [r for r in entries if r.run_id in ids]
        picked = self._picked_id()
        self.entries = entries
        self._last_refresh = time.monotonic()
        cur = self.run.run_id if self.run else None
        self.gui_runs.content = runs_md(entries, cur)
        opts = tuple(r.option for r in entries) or (NO_RUN,)
        if opts != tuple(self.gui_pick.options):
            keep = next((r.option for r in entries if r.run_id == picked), None) or next(
                (r.option for r in entries if r.run_id == cur), None)
            self.gui_pick.options = opts
            self.gui_pick.value = keep if keep in opts else opts[0]
        return entries

    def open(self, run_id: str) -> DebriefRun | None:
        """Open a run of the record folder; a message (never an exception) if it cannot be."""
        if self.trainee and run_id not in self.releases:
            self._notify(f"run {run_id} has not been released")
            return None
        path = self.record_dir / run_id
        data = read_run(path)
        if not data.playable:
            why = next((m for m in data.problems if "telemetry" in m or "folder" in m), data.message)
            self._notify(f"cannot open {run_id}: {why or 'nothing recorded'}")
            return None
        run = DebriefRun(data, self.aircraft)
        if tuple(run.aircraft.strut_names) != tuple(self.scene.aircraft.strut_names):
            self._rebuild_scene(run.aircraft)
        with self._lock:
            self.run = run
            self.playing = False
            self.t = run.start
            self._dirty = True
            self._plot_key = None
        self._make_slider(run)
        self.gui_jump.options = tuple(lab for _t, lab, _ty in run.jumps) or (NO_EVENT,)
        self.gui_jump.value = self.gui_jump.options[0]
        state = "" if data.state == "complete" else f" **({data.state})**"
        self.gui_title.content = (f"**{run.run_id}**{state}: {run.info.condition}, {run.end - run.start:.1f} s, "
                                  f"{len(run.times)} records" + ("  \n" + "; ".join(run.notes) if run.notes else ""))
        self.gui_report.content = run.report_md()
        self.gui_runs.content = runs_md(self.entries, run.run_id)
        self._notify(f"opened {run_id}")
        return run

    def _make_slider(self, run: DebriefRun) -> None:
        """The timeline of ``run``: its range, one record per step, the events as marks. One
        swap at a time (``_slider_lock``): viser runs callbacks on several threads, and two opens
        at once (a double click) each took the same old slider, removed it twice and left a
        timeline of its own on the screen."""
        with self._slider_lock:
            old = self.gui_time
            with self.gui_playback_folder:
                slider = self.server.gui.add_slider(
                    "Time [s]", run.start, max(run.end, run.start + 1e-3), max(1e-3, round(run.record_dt, 6)),
                    run.start, marks=run.marks(), order=self._slider_order)
            slider.on_update(_safe(self._slider_moved, "Timeline", self._notify))
            self.gui_time = slider
            try:
                old.remove()
            except Exception:
                pass

    def export(self) -> Path | None:
        """Write the opened run's shareable page (``sim_core.report.report_html``) into its folder."""
        from sim_core.report import report_html
        run = self.run
        if run is None:
            self._notify("open a run first")
            return None
        page = report_html(run.data.path)
        self._notify(f"debrief page written: {page}")
        return page

    def _export_clicked(self, event) -> None:
        page = self.export()
        client = getattr(event, "client", None)
        if page is not None and client is not None:
            client.send_file_download(f"debrief-{self.run.run_id}.html", page.read_bytes())

    def _rebuild_scene(self, aircraft: AircraftParams) -> None:
        try:
            self.server.scene.reset()
        except Exception:
            log.debug("scene reset failed", exc_info=True)
        self.scene = self._Scene(self.server.scene, aircraft, show_failures=not self.trainee)

    def _touch(self, plot: bool = False) -> None:
        with self._lock:
            self._dirty = True
            if plot:
                self._plot_key = None

    def seek(self, t: float) -> None:
        """Show the recorded state at ``t`` (clamped to the run)."""
        with self._lock:
            if self.run is None:
                return
            self.t = self.run.clamp(t)
            self._dirty = True
            self._request_wall = time.perf_counter()
        self._wake.set()

    def _slider_moved(self, event) -> None:
        if getattr(event, "client", None) is None:    # our own update of the slider
            return
        with self._lock:
            self.playing = False
        self.seek(float(self.gui_time.value))

    def set_playing(self, on: bool) -> None:
        with self._lock:
            if self.run is None:
                return
            if on and self.t >= self.run.end - 1e-9:
                self.t = self.run.start
            self.playing = bool(on)
            self._dirty = True

    def set_speed(self, speed: float) -> None:
        with self._lock:
            self.speed = min(4.0, max(0.25, float(speed)))

    def step(self, n: int) -> None:
        with self._lock:
            if self.run is None:
                return
            self.playing = False
            t = self.run.step(self.t, n)
        self.seek(t)

    def jump(self, label: str) -> None:
        with self._lock:
            if self.run is None:
                return
            t = self.run.jump_time(label)
            if t is None:
                return
            self.playing = False
        self.seek(t)

    # ------------------------------------------------------------------ the playback thread
    def _loop(self) -> None:
        period = 1.0 / PLAYBACK_HZ
        last = time.perf_counter()
        while not self._stop.is_set():
            t0 = time.perf_counter()
            try:
                self.tick(t0 - last)
                if time.monotonic() - self._last_refresh > REFRESH_S and self.server.get_clients():
                    self.refresh()
            except Exception:
                log.error("debrief playback: %s", traceback.format_exc(limit=3))
            last = t0
            self._wake.wait(max(0.0, period - (time.perf_counter() - t0)))
            self._wake.clear()
            time.sleep(max(0.0, 1.0 / 60.0 - (time.perf_counter() - t0)))   # at most 60 draws a second

    def tick(self, wall_dt: float) -> bool:
        """Advance the playback by ``wall_dt`` wall seconds and draw what changed; True if drawn."""
        with self._lock:
            run = self.run
            if run is None:
                return False
            if self.playing:
                self.t = run.clamp(self.t + wall_dt * self.speed)
                if self.t >= run.end - 1e-9:
                    self.playing = False
                self._dirty = True
            if not self._dirty:
                return False
            self._dirty = False
            t, playing, req = self.t, self.playing, self._request_wall
            self._request_wall = None
        frame = run.frame_at(t)
        show = frame.for_trainee() if self.trainee else frame
        self.scene.update(show.snap, show_forces=bool(self.gui_forces.value))
        for client in self.server.get_clients().values():
            mode = self.camera_mode(client)
            if mode != "free":
                self.scene.follow_camera(client, mode, show.snap)
        self.frame, self.drawn_t = frame, t
        now = time.perf_counter()
        if req is not None:
            self.draw_latency_s.append(now - req)
            del self.draw_latency_s[:-200]
        if not playing or now - self._last_text >= 0.1:
            self._last_text = now
            self.gui_instruments.content = V.instruments_md(show)
            self.gui_where.content = where_md(show)
            self.gui_events.content = run.events_md(t)
        if playing and now - self._last_slider >= 0.2 or not playing and abs(float(self.gui_time.value) - t) > 1e-6:
            self._last_slider = now
            self.gui_time.value = round(t, 6)
        if not playing or now - self._last_plot >= 0.25:
            self._last_plot = now
            self._update_plot(run, t)
        return True

    def _update_plot(self, run: DebriefRun, t: float) -> None:
        import viser
        kind = str(self.gui_plot_pick.value)
        labels, arrays = run.plot(kind, t)
        if not labels:
            return
        key = (kind, labels, run.run_id)
        if self._plot_key != key or self._plot_handle is None:
            self._plot_key = key
            if self._plot_handle is not None:
                self._plot_handle.remove()
            colors = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b")
            series = [viser.uplot.Series(label=labels[0])]
            series += [viser.uplot.Series(label=lab, stroke=colors[i % len(colors)], width=2)
                       for i, lab in enumerate(labels[1:-1])]
            series.append(viser.uplot.Series(label="now", stroke="#d62728", width=2, scale="now",
                                             points={"show": False}))
            with self.gui_plots_folder:
                self._plot_handle = self.server.gui.add_uplot(
                    data=arrays, series=tuple(series), aspect=1.6,
                    scales={"x": viser.uplot.Scale(time=False),
                            "now": viser.uplot.Scale(auto=False, range=(0.02, 1.0))})
        else:
            self._plot_handle.data = arrays
        self.gui_plot_note.content = f"whole run, {len(arrays[0]) - 4} points; red line: t = {t:.2f} s"

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(2.0)
        if self._owns_server:
            try:
                self.server.stop()
            except Exception:
                pass
