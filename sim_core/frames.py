"""Frames: what every view of a run draws, one immutable object per render tick
(docs/architecture.md, "Frames out").

A ``Frame`` holds the instant (``Snapshot``: state, struts, instruments), the run's constant facts
(``RunInfo``), the run's status, what happened since the previous frame (events and telemetry
rows), the active failures, the autopilot's mode, the peak loads so far and the pacing. The
station's sim thread publishes frames on a ``FrameBus``; the trainee panel, the instructor view,
the scene and the plots are functions of frames and never touch a ``Simulation``. A recorded run
produces frames too (``frames_from_recording``), so a debrief can replay a run through the same
views.

``Frame.for_trainee()`` is the frame with everything the trainee may not see removed (pending and
active failure set-up, the instructor's commands): what a pilot would perceive.
"""
from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass, field, replace
from types import MappingProxyType
from typing import Any, Iterable, Mapping

import numpy as np

from .failures import ActiveFailure
from .params import AircraftParams
from .physics.rotations import dcm, quat_from_euler
from .runway import HYDROPLANING_RATIO
from .snapshot import Snapshot, StrutView, hydroplaning, wheel_locked, wheel_x_m

# "starting": a run is built and the physics is being loaded (compiled, the first time after an
# install); the run starts by itself
STATUSES = ("idle", "starting", "running", "frozen", "stopped", "error")
# event types the trainee's view may see (a pilot perceives touchdowns, not the set-up)
TRAINEE_EVENTS = ("touchdown", "liftoff", "structure_contact", "command", "error", "excursion", "handover")


def _frozen_event(ev: Mapping) -> Mapping:
    return MappingProxyType(dict(ev))


@dataclass(frozen=True)
class RunInfo:
    """Facts that do not change during a run."""
    run_id: str
    condition: str
    aircraft: AircraftParams
    columns: tuple[str, ...]                 # telemetry columns of ``Frame.rows``
    dt_s: float
    record_every: int
    sever_limit_N: float | None = None
    thresholds: Mapping[str, float | None] = field(default_factory=dict)
    runway_elevation_m: float = 0.0
    record_dir: str = ""
    runway: Any = None                       # the run's initial runway condition (sim_core.runway), None: dry

    @property
    def strut_names(self) -> tuple[str, ...]:
        return self.aircraft.strut_names


@dataclass(frozen=True)
class Frame:
    seq: int                                   # 1, 2, ... per publisher; gaps mean frames were missed
    status: str                                # one of STATUSES
    run: RunInfo | None = None
    snap: Snapshot | None = None
    events: tuple[Mapping, ...] = ()           # since the previous frame
    event_count: int = 0                       # events of this run up to and including ``events``
    rows: np.ndarray | None = None             # telemetry rows since the previous frame (read-only)
    active_failures: tuple[ActiveFailure, ...] = ()
    autopilot_mode: str | None = None          # None: off
    peaks_N: tuple[tuple[float, float], ...] = ()   # per strut: (strut force, tire force) maxima
    touchdown: Mapping | None = None
    controls: Mapping[str, Any] = field(default_factory=dict)   # the pilot's set controls
    slips: int = 0
    slipped_s: float = 0.0
    lag_s: float = 0.0
    message: str = ""                          # the latest error or notice for every page
    new_run: bool = False                      # first frame of ``run``

    @property
    def runway(self):
        """The runway condition now (``sim_core.runway.RunwayCondition``: ``describe()``,
        ``to_view()``, ``thirds``), or None before the first instant (docs/runway.md)."""
        return self.snap.runway if self.snap is not None else None

    @property
    def running(self) -> bool:
        return self.status == "running"

    @property
    def frozen(self) -> bool:
        return self.status == "frozen"

    def for_trainee(self) -> "Frame":
        """This frame without what the trainee must not see: the failure set-up, the
        instructor's commands and thresholds. Physical consequences (a severed strut, a blown
        tire) stay: they are what the aircraft has."""
        snap = self.snap
        if snap is not None:
            snap = replace(snap, struts=tuple(replace(s, failed=False, failure_kinds=()) for s in snap.struts))
        events = tuple(e for e in self.events if e.get("type") in TRAINEE_EVENTS
                       and not (e.get("type") == "command" and e.get("action") == "failure"))
        run = self.run
        if run is not None:
            run = replace(run, thresholds=MappingProxyType({}), sever_limit_N=None)
        return replace(self, snap=snap, events=events, active_failures=(), run=run)


class FrameBus:
    """The latest frames, for any number of readers on other threads. ``publish`` is the
    writer's (the sim thread); ``latest`` and ``since`` never block it for long."""

    def __init__(self, history: int = 512):
        self._lock = threading.Lock()
        self._frames: deque[Frame] = deque(maxlen=history)
        self._seq = 0

    def next_seq(self) -> int:
        return self._seq + 1

    def publish(self, frame: Frame) -> None:
        with self._lock:
            self._seq = frame.seq
            self._frames.append(frame)

    def latest(self) -> Frame | None:
        with self._lock:
            return self._frames[-1] if self._frames else None

    def since(self, seq: int) -> list[Frame]:
        """Frames newer than ``seq``, oldest first (the oldest kept, if ``seq`` is too old:
        its ``seq`` then shows the gap)."""
        with self._lock:
            if not self._frames or self._frames[-1].seq <= seq:
                return []
            return [f for f in self._frames if f.seq > seq]


# --- frames from a recording ------------------------------------------------------------------------
def snapshot_from_row(row: Mapping[str, float], aircraft: AircraftParams, active_kinds: Mapping[str, tuple] | None = None,
                      sever_limit_N: float | None = None, design_load_N: float = 60000.0, autopilot: bool = False,
                      gear_down_cmd: bool | None = None, runway: Any = None) -> Snapshot:
    """The ``Snapshot`` of one telemetry row (a dict of columns): what the live sim thread
    would have drawn at that instant, from what the recording holds. Quantities the telemetry
    does not record (the body rates' exact quaternion, tire deflection) are derived from those it
    does."""
    g = lambda k, d=0.0: float(row.get(k, d))  # noqa: E731
    active_kinds = active_kinds or {}
    struts = []
    gear_pos = g("gear_pos", 1.0)
    phi, th, psi = g("phi_deg"), g("theta_deg"), g("psi_deg")
    quat = quat_from_euler(math.radians(phi), math.radians(th), math.radians(psi))
    r_be = dcm(np.asarray(quat, dtype=float))
    for sp in aircraft.gear:
        n = sp.name
        xs, _ys, zs = sp.strut_axes_b()
        kinds = tuple(active_kinds.get(n, ()))
        severed = "severed" in kinds
        tire = not any(k in ("tire_loss", "tire_blowout") for k in kinds)
        deployed = gear_pos >= 0.999 and not severed and "not_deployed" not in kinds
        wow = g(f"{n}_wow") > 0.5
        r_now = sp.tire_radius_m if tire else sp.rim_radius_m
        defl = max(0.0, r_now - (g(f"{n}_ground_dist_m") - g(f"{n}_hub_dist_m"))) if wow else 0.0
        struts.append(StrutView(
            name=n, attach_b_m=tuple(sp.attach_b_m), sdl_b=tuple(float(v) for v in zs),
            x_s_b=tuple(float(v) for v in xs), hub_dist_m=g(f"{n}_hub_dist_m", sp.hub_unloaded_m),
            hub_unloaded_m=sp.hub_unloaded_m, hub_min_m=sp.hub_min_m, turn_angle_rad=g(f"{n}_turn_angle_rad"),
            tire_radius_m=sp.tire_radius_m, rim_radius_m=sp.rim_radius_m, tire_deflection_m=defl, wow=wow,
            deployed=deployed, tire_present=tire, severed=severed, failed=bool(kinds), failure_kinds=kinds,
            tire_force_N=g(f"{n}_tire_force_N"), oleo_force_N=g(f"{n}_oleo_force_N"),
            normal_force_N=g(f"{n}_normal_force_N"), roll_force_N=g(f"{n}_roll_force_N"),
            side_force_N=g(f"{n}_side_force_N"), limit_N=float(sever_limit_N) if sever_limit_N else design_load_N,
            # recordings made before the friction columns existed have none: such wheels roll
            grip_ratio=g(f"{n}_mu_y") / sp.mu_kinetic if wow and tire and f"{n}_mu_y" in row else 1.0,
            wheel_locked=wheel_locked(g(f"{n}_mu_x"), g(f"{n}_mu_y")),
            hydroplaning=wow and runway is not None and hydroplaning(
                g(f"{n}_mu_y"), sp.mu_kinetic,
                runway.flooded_at(wheel_x_m(g("x_m"), r_be, sp.attach_b_m, zs, g(f"{n}_hub_dist_m", sp.hub_unloaded_m))),
                HYDROPLANING_RATIO)))
    bottoms = [g(f"{sp.name}_wheel_bottom_height_m") for sp in aircraft.gear]
    return Snapshot(
        t_s=g("t_s"), step=0, pos_ned_m=(g("x_m"), g("y_m"), -g("h_cg_m")),
        quat_wxyz=tuple(float(q) for q in quat),
        euler_deg=(phi, th, psi), vel_body_mps=(g("u_mps"), g("v_mps"), g("w_mps")),
        rates_degps=(g("p_degps"), g("q_degps"), g("r_degps")), gs_mps=g("gs_mps"), tas_mps=g("tas_mps"),
        vs_mps=g("vs_mps"), h_cg_m=g("h_cg_m"), alt_m=g("alt_m"), alpha_deg=g("alpha_deg"), gear_pos=gear_pos,
        gear_down_cmd=bool(g("gear_cmd", 1.0) > 0.5) if gear_down_cmd is None else gear_down_cmd,
        flap_pos=g("flap_pos"), throttle=g("throttle"), thrust_N=g("thrust_N"), brake_left=g("brake_left"),
        brake_right=g("brake_right"), steering=g("steering"), elevator=g("elevator"), aileron=g("aileron"),
        rudder=g("rudder"), autopilot=autopilot, structure_contacts=int(g("structure_contacts")),
        struts=tuple(struts), radio_height_m=max(0.0, min(bottoms, default=g("h_cg_m"))), runway=runway)


def interpolate_row(t_s: float, table: np.ndarray, columns: tuple[str, ...]) -> dict[str, float]:
    """The telemetry at time ``t_s``, interpolated linearly between the two records around it
    (never extrapolated: clamped to the first and last record). Flags (wow, failed, gear_cmd,
    flaps_cmd) take the earlier record's value."""
    t = table[:, 0]
    if t_s <= t[0]:
        return dict(zip(columns, (float(v) for v in table[0])))
    if t_s >= t[-1]:
        return dict(zip(columns, (float(v) for v in table[-1])))
    k = int(np.searchsorted(t, t_s, side="right")) - 1
    a, b = table[k], table[k + 1]
    w = (t_s - t[k]) / (t[k + 1] - t[k]) if t[k + 1] > t[k] else 0.0
    out = {}
    for i, c in enumerate(columns):
        if c.endswith(("_wow", "_failed", "gear_cmd", "flaps_cmd", "structure_contacts")):
            out[c] = float(a[i])
        elif c == "psi_deg" and abs(b[i] - a[i]) > 180.0:   # heading wraps
            d = ((b[i] - a[i] + 180.0) % 360.0) - 180.0
            out[c] = float(a[i] + w * d)
        else:
            out[c] = float(a[i] + w * (b[i] - a[i]))
    return out


def active_at(events: Iterable[Mapping], t_s: float) -> dict[str, tuple[str, ...]]:
    """Failure kinds active on each strut at ``t_s``, from a run's events."""
    out: dict[str, list[str]] = {}
    for ev in events:
        if ev.get("type") == "failure" and float(ev.get("t_s", 0.0)) <= t_s + 1e-12:
            out.setdefault(str(ev.get("strut")), []).append(str(ev.get("kind")))
    return {k: tuple(v) for k, v in out.items()}


def runway_at(events: Iterable[Mapping], t_s: float, initial: Any = None) -> Any:
    """The runway condition at ``t_s``: the last live change (a ``runway`` command event) up to
    then, else ``initial`` (docs/runway.md)."""
    from .config import ConfigError
    from .runway import DRY, parse_runway
    cond = initial if initial is not None else DRY
    for ev in events:
        if (ev.get("type") == "command" and ev.get("action") == "runway"
                and float(ev.get("t_s", 0.0)) <= t_s + 1e-12):
            try:
                cond = parse_runway(ev.get("runway") or {}, "events.jsonl")
            except ConfigError:
                pass
    return cond


def frames_from_recording(table: np.ndarray, columns: tuple[str, ...], events: list[Mapping], run: RunInfo,
                          times: Iterable[float]) -> list[Frame]:
    """Frames of a recorded run at the given times (a debrief's playback): each frame's
    snapshot is the recorded state at that time, its events those since the previous time."""
    frames = []
    prev = -math.inf
    events = sorted(events, key=lambda e: float(e.get("t_s", 0.0)))
    count = 0
    for seq, t in enumerate(times, start=1):
        row = interpolate_row(float(t), table, columns)
        new = tuple(_frozen_event(e) for e in events if prev < float(e.get("t_s", 0.0)) <= t)
        count += len(new)
        snap = snapshot_from_row(row, run.aircraft, active_at(events, t), run.sever_limit_N,
                                 runway=runway_at(events, t, run.runway))
        td = next((e for e in events if e.get("type") == "touchdown" and float(e["t_s"]) <= t), None)
        frames.append(Frame(seq=seq, status="stopped", run=run, snap=snap, events=new, event_count=count,
                            touchdown=None if td is None else _frozen_event(td), new_run=seq == 1))
        prev = t
    return frames
