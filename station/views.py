"""What the pages show, as functions of frames (``sim_core.frames.Frame``): no viser, no thread,
no ``Simulation``. The panels in ``app.py`` and ``instructor.py`` put these texts and series into
their widgets; the tests call them directly with frames they build.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from sim_core.conditions import AIM_POINT_X_M, APPROACH_SPEED_MPS, GLIDE_SLOPE_DEG
from sim_core.failures import describe_failure
from sim_core.frames import Frame

KT_PER_MPS = 1.943844
FT_PER_M = 3.280840


def strut_label(name: str) -> str:
    return {"nose": "Nose", "left": "Left main", "right": "Right main"}.get(name, name.replace("_", " ").capitalize())


# --- instruments ----------------------------------------------------------------------------------
def gear_lights(frame: Frame) -> list[tuple[str, str]]:
    """Per strut (label, light): "green" down and locked, "red" unsafe (commanded down but not
    there: severed, not deployed), "amber" in transit, "off" up. What the aircraft has, never
    the set-up."""
    snap = frame.snap
    if snap is None:
        return []
    out = []
    for s in snap.struts:
        if s.severed or (snap.gear_down_cmd and snap.gear_pos >= 0.999 and not s.deployed):
            light = "red"
        elif snap.gear_pos >= 0.999 and s.deployed:
            light = "green"
        elif snap.gear_pos <= 0.001:
            light = "off"
        else:
            light = "amber"
        out.append((strut_label(s.name), light))
    return out


def gear_summary(frame: Frame) -> str:
    lights = gear_lights(frame)
    if not lights:
        return ""
    greens = sum(1 for _n, l in lights if l == "green")
    reds = [n for n, l in lights if l == "red"]
    if reds:
        return f"UNSAFE: {', '.join(reds)} ({greens} green)"
    if greens == len(lights):
        return f"DOWN ({greens} green)"
    if all(l == "off" for _n, l in lights):
        return "UP"
    return "in transit"


def status_word(frame: Frame) -> str:
    return {"running": "running", "frozen": "FROZEN", "stopped": "stopped", "idle": "idle",
            "starting": "starting", "error": "ERROR"}.get(frame.status, frame.status)


def autopilot_text(frame: Frame) -> str:
    return f"ON ({frame.autopilot_mode})" if frame.autopilot_mode else "off"


def instruments_md(frame: Frame) -> str:
    """The trainee's instrument block (markdown)."""
    snap = frame.snap
    if snap is None:
        return "waiting for the simulation..."
    phi, theta, psi = snap.euler_deg
    wow = " ".join(f"{strut_label(s.name)}: {'**ON**' if s.wow else 'off'}" for s in snap.struts)
    return (f"**t** {snap.t_s:7.1f} s  ({status_word(frame)})  \n"
            f"**TAS** {snap.tas_mps * KT_PER_MPS:5.0f} kt ({snap.tas_mps:5.1f} m/s)  **GS** {snap.gs_mps:5.1f} m/s  \n"
            f"**Height (wheels)** {snap.radio_height_m:7.1f} m ({snap.radio_height_m * FT_PER_M:5.0f} ft)  "
            f"**VS** {snap.vs_mps:+5.2f} m/s  \n"
            f"**Pitch** {theta:+5.1f}  **Roll** {phi:+5.1f}  **Heading** {psi % 360:05.1f} deg  \n"
            f"**Throttle** {snap.throttle:4.2f}  **Flaps** {snap.flap_pos:4.2f}  **AP** {autopilot_text(frame)}  \n"
            f"**Gear** {gear_summary(frame)}  \n**Weight on wheels** {wow}  \n"
            f"slips {frame.slips} ({frame.slipped_s:.2f} s)")


CALLOUTS_FT = (50, 30, 20, 10)
DOT_DEG = 0.35          # one glide-slope dot (ICAO Annex 10: full scale +-0.7 deg = 2 dots at 3 deg)
LOC_DOT_M = 20.0        # one localizer dot at the aiming point, about 0.5 deg at 2 km (display choice)
FLARE_HEIGHT_M = 10.0   # below this the cue is the touchdown sink, not the path's


def guidance(frame: Frame, touchdown_sink_mps: float = 0.6) -> dict | None:
    """The approach cues from the frame's state (None on the ground or past the aiming point):
    glide-slope deviation (deg and dots, + high), localizer deviation (m and dots, + right of the
    centerline), the vertical speed to fly (the path's, or the touchdown sink in the flare), the
    speed error against the approach speed, and the radio-altitude callouts passed."""
    snap = frame.snap
    if snap is None or any(s.wow for s in snap.struts):
        return None
    x, y = snap.pos_ned_m[0], snap.pos_ned_m[1]
    h = snap.radio_height_m
    d = AIM_POINT_X_M - x
    if d <= 0.0 and h > FLARE_HEIGHT_M:
        return None
    tan_g = math.tan(math.radians(GLIDE_SLOPE_DEG))
    if d > 1.0:
        angle = math.degrees(math.atan2(h, d))
        gs_dev = angle - GLIDE_SLOPE_DEG
    else:
        gs_dev = 0.0
    if h < FLARE_HEIGHT_M:
        vs_cmd = -touchdown_sink_mps
    else:
        vs_cmd = -snap.gs_mps * tan_g
    return {"gs_dev_deg": gs_dev, "gs_dots": gs_dev / DOT_DEG, "loc_dev_m": y, "loc_dots": y / LOC_DOT_M,
            "vs_cmd_mps": vs_cmd, "vs_err_mps": snap.vs_mps - vs_cmd,
            "speed_err_mps": snap.tas_mps - APPROACH_SPEED_MPS,
            "callouts_passed": tuple(c for c in CALLOUTS_FT if h * FT_PER_M <= c),
            "flare": h < FLARE_HEIGHT_M}


def _bar(dots: float, left: str, right: str) -> str:
    """A 5-dot deviation bar: the diamond where the needle is."""
    k = int(round(max(-2.0, min(2.0, dots)) * 2)) + 4     # 0..8
    cells = ["·"] * 9
    cells[4] = "|"
    cells[k] = "◆"
    return f"{left} {''.join(cells)} {right}"


def guidance_md(frame: Frame, touchdown_sink_mps: float = 0.6) -> str:
    """The trainee's flight-path cue (markdown)."""
    g = guidance(frame, touchdown_sink_mps)
    if g is None:
        return "(no approach guidance on the ground)"
    gs = g["gs_dev_deg"]
    fly_gs = "fly down" if gs > 0.1 else ("fly up" if gs < -0.1 else "on the glide slope")
    loc = g["loc_dev_m"]
    fly_loc = "steer left" if loc > 2.0 else ("steer right" if loc < -2.0 else "on the centerline")
    callouts = "  ".join((f"**{c}**" if c in g["callouts_passed"] else str(c)) for c in CALLOUTS_FT)
    gs_text = f"{abs(gs):.2f} deg {'high' if gs > 0 else 'low'}, {fly_gs}" if abs(gs) > 0.1 else fly_gs
    loc_text = f"{abs(loc):.1f} m {'right' if loc > 0 else 'left'}, {fly_loc}" if abs(loc) > 2.0 else fly_loc
    lines = [f"**Glide slope** {_bar(-g['gs_dots'], 'low', 'high')}  {gs_text}",
             f"**Localizer** {_bar(g['loc_dots'], 'L', 'R')}  {loc_text}",
             f"**Sink to fly** {-g['vs_cmd_mps']:.1f} m/s ({'flare' if g['flare'] else 'on the path'}); "
             f"now {-frame.snap.vs_mps:.1f} m/s",
             f"**Speed** {frame.snap.tas_mps * KT_PER_MPS:.0f} kt, target {APPROACH_SPEED_MPS * KT_PER_MPS:.0f} kt "
             f"({g['speed_err_mps'] * KT_PER_MPS:+.0f} kt)",
             f"**Radio altitude** {frame.snap.radio_height_m * FT_PER_M:.0f} ft: {callouts}"]
    return "  \n".join(lines)


def load_bars(frame: Frame) -> list[tuple[str, float, str]]:
    """Per strut: (label, percent of its limit 0-100, caption "left main 28.5 / 39.5 kN")."""
    snap = frame.snap
    if snap is None:
        return []
    out = []
    for s in snap.struts:
        pct = float(min(100.0, max(0.0, 100.0 * s.oleo_force_N / max(s.limit_N, 1.0))))
        out.append((strut_label(s.name), pct,
                    f"{strut_label(s.name)}: {s.oleo_force_N / 1000:.1f} of {s.limit_N / 1000:.1f} kN"))
    return out


# --- events ---------------------------------------------------------------------------------------
def describe_event(ev: Mapping) -> str | None:
    """One event as a log line, or None for those not logged (slips are summarised)."""
    t = f"{float(ev.get('t_s', 0.0)):8.2f} s"
    kind = ev.get("type")
    if kind == "failure":
        what = describe_failure(str(ev.get("kind")), ev.get("severity"), ev.get("frequency_hz"))
        trig = {"init": "at start", "now": "injected", "after_contact": "after touchdown", "at_time": "timed",
                "threshold": "pilot-caused"}.get(str(ev.get("trigger")), str(ev.get("trigger")))
        return f"{t}  FAILURE {strut_label(str(ev['strut']))}: {what} ({trig})"
    if kind == "touchdown":
        return f"{t}  touchdown {strut_label(str(ev['strut']))} at {float(ev['sink_rate_mps']):.2f} m/s"
    if kind == "threshold":
        return (f"{t}  THRESHOLD {strut_label(str(ev['strut']))}: {ev['threshold']} "
                f"({float(ev['force_N']) / 1000:.1f} kN > {float(ev.get('limit_N', 0.0)) / 1000:.1f} kN)")
    if kind == "structure_contact":
        return f"{t}  STRUCTURE CONTACT {ev['point']}"
    if kind == "excursion":
        return f"{t}  RUNWAY EXCURSION {ev.get('where', '')} at {float(ev.get('speed_mps', 0.0)):.1f} m/s"
    if kind == "error":
        return f"{t}  error: {ev.get('message', '')}"
    if kind == "handover":
        return f"{t}  HAND-OVER: the trainee flies from {float(ev.get('height_m', 0.0)):.0f} m"
    if kind == "liftoff":
        return f"{t}  liftoff {strut_label(str(ev['strut']))}"
    if kind == "command":
        action = ev.get("action")
        if action in ("freeze", "resume", "stop"):
            return f"{t}  {action}"
        ch = ev.get("changes") or {}
        keys = [k for k in ch if k in ("gear_down", "brake_left", "brake_right", "flaps")]
        if keys:
            return f"{t}  trainee: " + ", ".join(f"{k} {ch[k]}" for k in keys)
        if action == "autopilot" and ev.get("engaged") is not None:
            return f"{t}  autopilot {'on' if ev['engaged'] else 'off'}"
        if action == "runway":
            return f"{t}  RUNWAY now {ev.get('text') or ev.get('runway') or 'dry'}"
        if action == "wind":
            from .environment import describe_wind
            return f"{t}  WIND now {describe_wind(ev.get('wind') or {})}"
    return None


REPORTED_EVENTS = ("threshold", "excursion")


@dataclass
class EventLog:
    """The instructor's event log, fed frame by frame: one block per run, slips summarised."""
    lines: list[str] = field(default_factory=list)
    run_id: str | None = None
    slips: int = 0
    slipped_s: float = 0.0
    touchdowns: list[Mapping] = field(default_factory=list)
    # the events the landing report lists (thresholds, excursions): not every event of the run,
    # which for hours of 30 Hz controls would only grow
    events: list[Mapping] = field(default_factory=list)

    def add(self, frame: Frame) -> None:
        if frame.run is not None and frame.run.run_id != self.run_id:
            self.run_id = frame.run.run_id
            self.lines = [f"--- run {frame.run.run_id} ({frame.run.condition}) ---"]
            self.slips, self.slipped_s = 0, 0.0
            self.touchdowns, self.events = [], []
        for ev in frame.events:
            if ev.get("type") in REPORTED_EVENTS:
                self.events.append(ev)
            if ev.get("type") == "slip":
                self.slips += 1
                self.slipped_s += float(ev.get("dropped_s", 0.0))
                continue
            if ev.get("type") == "touchdown":
                self.touchdowns.append(ev)
            line = describe_event(ev)
            if line:
                self.lines.append(line)
        del self.lines[1:-400]   # the run's header and the latest 400 lines

    def text(self, last: int = 25) -> str:
        body = self.lines[-last:] if len(self.lines) <= last else [self.lines[0], "..."] + self.lines[-(last - 1):]
        if self.slips:
            body = body + [f"(pacing: {self.slips} slips, {self.slipped_s * 1000:.0f} ms dropped in all)"]
        return "\n".join(body)


# --- the landing report -----------------------------------------------------------------------------
def landing_report(frame: Frame, log: EventLog) -> str:
    """Touchdown, peak loads (the true per-step maxima, against the sever limit), centerline and
    aiming-point distances, stopping distance (markdown)."""
    if not log.touchdowns or frame.run is None:
        return "(no landing yet)"
    first = log.touchdowns[0]
    x, y = first.get("x_m"), first.get("y_m")
    lines = [f"**Touchdown** at {float(first['t_s']):.2f} s, sink rate **{float(first['sink_rate_mps']):.2f} m/s** "
             f"({strut_label(str(first['strut']))} first)"]
    if x is not None:
        lines.append(f"from the centerline {float(y):+.1f} m, from the aiming point {float(x) - AIM_POINT_X_M:+.0f} m")
    limit = frame.run.sever_limit_N
    for name, (peak, tire) in zip(frame.run.strut_names, frame.peaks_N):
        lines.append(f"peak {strut_label(name)} strut load {peak / 1000:.1f} kN, tire {tire / 1000:.1f} kN"
                     + (f" ({100 * peak / limit:.0f} % of the {limit / 1000:.1f} kN sever limit)" if limit else ""))
    for ev in log.events:
        if ev.get("type") == "threshold":
            lines.append(f"{ev['threshold']} crossed on {strut_label(str(ev['strut']))} at {float(ev['t_s']):.2f} s")
        elif ev.get("type") == "excursion":
            lines.append(f"**runway excursion** ({ev.get('where')}) at {float(ev.get('speed_mps', 0.0)):.1f} m/s")
    snap = frame.snap
    if snap is not None and x is not None:
        if snap.gs_mps < 0.3:
            lines.append(f"stopped {snap.pos_ned_m[0] - float(x):.0f} m after touchdown")
        else:
            lines.append(f"rolling: {snap.pos_ned_m[0] - float(x):.0f} m so far, {snap.gs_mps:.1f} m/s")
    return "  \n".join(lines)


def strut_flags(view) -> str:
    """What the instructor is told of a wheel besides its load: " WOW" on the runway, then
    " brake-locked skid" when its brake has locked it (``StrutView.wheel_locked``) and
    " HYDROPLANING" on standing water above its hydroplaning speed; "" in the air."""
    if not view.wow:
        return ""
    return " WOW" + (" brake-locked skid" if view.wheel_locked else "") + (" HYDROPLANING" if view.hydroplaning else "")


def status_md(frame: Frame) -> str:
    """The instructor's flight status (markdown), failures included."""
    snap = frame.snap
    if snap is None:
        return f"({status_word(frame)})"
    fails = [f"{strut_label(a.spec.strut)}: {describe_failure(a.spec.kind, a.spec.severity, a.spec.frequency_hz)} "
             f"(t={a.t_s:.2f} s)" for a in frame.active_failures]
    loads = ", ".join(f"{strut_label(s.name)} {s.oleo_force_N / 1000:5.1f} kN{strut_flags(s)}" for s in snap.struts)
    return (f"**{status_word(frame)}**, run `{frame.run.run_id if frame.run else '-'}`  \n"
            f"t {snap.t_s:.1f} s, x {snap.pos_ned_m[0]:.0f} m, y {snap.pos_ned_m[1]:.1f} m, "
            f"h {snap.h_cg_m:.1f} m, TAS {snap.tas_mps:.1f} m/s, GS {snap.gs_mps:.1f} m/s  \n"
            f"pitch {snap.euler_deg[1]:+.1f}, roll {snap.euler_deg[0]:+.1f}, heading {snap.euler_deg[2]:.1f} deg, "
            f"AP {autopilot_text(frame)}  \n"
            f"struts: {loads}  \nfailures: {'; '.join(fails) or 'none'}  \n"
            f"pacing: {frame.slips} slips")


# --- plots ----------------------------------------------------------------------------------------
PLOT_KINDS = ("pitch and roll", "strut forces", "strut |ZaZw|", "height and sink rate")


@dataclass
class PlotHistory:
    """The whole run's telemetry at the record rate, for the plots: rows from every frame,
    decimated (every other row dropped) when it passes ``max_rows``, so memory stays bounded and a
    long run still shows its touchdown. Markers: touchdown and failure times."""
    max_rows: int = 6000
    run_id: str | None = None
    columns: tuple[str, ...] = ()
    _parts: list = field(default_factory=list)
    _n: int = 0
    _stride: int = 1
    _skip: int = 0
    markers: list[tuple[float, str]] = field(default_factory=list)

    def add(self, frame: Frame) -> None:
        if frame.run is not None and frame.run.run_id != self.run_id:
            self.run_id = frame.run.run_id
            self.columns = frame.run.columns
            self._parts, self._n, self._stride, self._skip = [], 0, 1, 0
            self.markers = []
        for ev in frame.events:
            if ev.get("type") == "touchdown" and not any(m[1] == "touchdown" for m in self.markers):
                self.markers.append((float(ev["t_s"]), "touchdown"))
            elif ev.get("type") in ("failure", "threshold", "excursion"):
                self.markers.append((float(ev["t_s"]), str(ev.get("type"))))
        rows = frame.rows
        if rows is None or not len(rows):
            return
        rows = rows[self._skip::self._stride]
        self._skip = (self._skip - len(frame.rows)) % self._stride
        if len(rows):
            self._parts.append(np.array(rows))
            self._n += len(rows)
        if self._n > self.max_rows:
            arr = self.table()[::2]
            self._parts, self._n = [arr], len(arr)
            self._stride *= 2

    def table(self) -> np.ndarray:
        if not self._parts:
            return np.zeros((0, len(self.columns)))
        if len(self._parts) > 1:
            self._parts = [np.concatenate(self._parts)]
        return self._parts[0]

    def series(self, kind: str, strut_names) -> tuple[tuple[str, ...], tuple[np.ndarray, ...]]:
        """(labels, arrays): time first, then one array per labelled series."""
        tab = self.table()
        col = {c: i for i, c in enumerate(self.columns)}
        if not len(tab) or "t_s" not in col:
            return (), ()
        t = tab[:, col["t_s"]]
        if kind == "pitch and roll":
            pairs = [("pitch [deg]", "theta_deg"), ("roll [deg]", "phi_deg")]
            scale = 1.0
        elif kind == "strut forces":
            pairs = [(f"{strut_label(s)} [kN]", f"{s}_oleo_force_N") for s in strut_names]
            scale = 1e-3
        elif kind == "height and sink rate":
            pairs = [("wheel height [m]", None), ("vertical speed [m/s]", "vs_mps")]
            scale = 1.0
        else:
            pairs = [(f"{strut_label(s)} [m]", f"{s}_hub_dist_m") for s in strut_names]
            scale = 1.0
        labels, arrays = ["t [s]"], [t]
        for lab, c in pairs:
            if c is None:
                cols = [col[f"{s}_wheel_bottom_height_m"] for s in strut_names if f"{s}_wheel_bottom_height_m" in col]
                if not cols:
                    continue
                arrays.append(np.min(tab[:, cols], axis=1))
            elif c in col:
                arrays.append(tab[:, col[c]] * scale)
            else:
                continue
            labels.append(lab)
        ok = np.all(np.isfinite(np.column_stack(arrays)), axis=1)
        return tuple(labels), tuple(a[ok] for a in arrays)


def finite_or(value: float, default: float = 0.0) -> float:
    return value if math.isfinite(value) else default
