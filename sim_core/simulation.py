"""``Simulation``: one aircraft's run, stepping the compiled kernel and handling everything that
happens between steps in ordinary Python: scheduled control changes, failure triggers,
pilot-caused thresholds, and the events of shared/DESIGN.md (touchdown, liftoff, structure
contact, failure, threshold, error).

The same class serves the headless runner, the station's sim thread and the tests: one
implementation of the physics. Parameters are frozen (``Scenario``); the mutable state is the
state vector, the step counter, the inputs, the failure manager and the event list.
"""
from __future__ import annotations

import gc
import math
import time
from collections import deque
from dataclasses import replace
from typing import Any, Callable

import numpy as np

from .conditions import RUNWAY_LENGTH_M, RUNWAY_WIDTH_M, initial_state
from .config import ConfigError
from .failures import FailureManager, FailureSpec, validate_failure
from .packing import flap_fraction, pack_body, pack_points, pack_struts, wind_vector_ned
from .runway import RunwayCondition, hydroplaning_speed_mps, pack_runway
from .wind import WindModel
from .physics import layout as ix
from .physics.kernel import diagnostics, record_width, run_aircraft
from .physics.rotations import dcm, euler_from_quat
from .scenario import CONTROL_NAMES, Controls, Scenario
from . import telemetry
from .autopilot import PERIOD_S as _AP_PERIOD_S

EXCURSION_CHECK_S = 0.1   # on the ground, the runway edges are checked at least this often
GROUND_START_M = 1e-3   # a wheel this close to the runway at the start is standing on it
AP_AXES = {"throttle", "elevator", "aileron", "rudder", "steering", "brake_left", "brake_right"}
_AXIS_INDEX = {"throttle": ix.IN_THROTTLE, "elevator": ix.IN_ELEVATOR, "aileron": ix.IN_AILERON,
               "rudder": ix.IN_RUDDER, "steering": ix.IN_STEERING, "brake_left": ix.IN_BRAKE_L,
               "brake_right": ix.IN_BRAKE_R}
_STOP_NAMES = {ix.STOP_DONE: "done", ix.STOP_WOW: "wow", ix.STOP_STRUCT: "structure",
               ix.STOP_THRESHOLD: "threshold", ix.STOP_NONFINITE: "nonfinite", ix.STOP_EDGE: "edge"}


class SimulationError(RuntimeError):
    """The physics produced a non-finite state; the last good state is kept."""


# a kernel load that took this long compiled (a load from numba's cache takes milliseconds) [s]
COMPILED_S = 1.0


class Simulation:
    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.aircraft = scenario.aircraft
        self.strut_names = self.aircraft.strut_names
        self.point_names = tuple(n for n, _ in self.aircraft.structure.points)
        self.dt = scenario.dt_s
        env = scenario.environment
        self.B = pack_body(self.aircraft, env.runway_elevation_m,
                           wind_vector_ned(env.wind_speed_mps, env.wind_from_deg))
        self.runway: RunwayCondition = scenario.runway
        pack_runway(self.B, self.runway)
        self.environment = env
        self.wind: WindModel | None = WindModel(env, self.dt) if env.unsteady else None
        self._wind_step = -1
        self.P = pack_points(self.aircraft)
        self.failures = FailureManager(self.aircraft, pack_struts(self.aircraft),
                                       scenario.failures, scenario.thresholds)
        self.x, trimmed = initial_state(scenario)
        self.step = 0
        self.controls: Controls = replace(scenario.controls, **trimmed) if trimmed else scenario.controls
        self.U = self._inputs_from(self.controls)
        self.events: list[dict] = []
        # what forget_events took out of ``events`` (a station run writes its events to disk and
        # hands them on in frames; it need not keep hours of them in memory as well)
        self.events_forgotten = 0
        self.failure_events: list[dict] = []
        self.first_contact_t: float | None = None
        self.touchdown: dict | None = None
        self.stopped_reason: str | None = None
        self.physics_wall_s = 0.0
        self.on_event: Callable[[dict], None] | None = None
        ns = len(self.strut_names)
        self.peaks = np.zeros((ns, 2))   # largest strut and tire force at any step [N]
        self._schedule = [(int(round(e.t_s / self.dt)), e) for e in scenario.schedule]
        self.inputs: list[dict] = []          # every command applied, with its step (inputs.jsonl)
        self._queued: deque = deque()   # (step, command) to apply at given steps (replay)
        self.autopilot = None
        self._ap_step = -1
        self._pilot_axes: set[str] = set()
        if self.controls.autopilot:
            self._engage_autopilot()
        self._after_contact: list[FailureSpec] = []
        self._excursions: set[str] = set()
        self._threshold_row_step: int | None = None
        for spec in list(self.failures.pending):
            if spec.trigger == "init":
                self._activate(spec, "init")
            elif spec.trigger == "after_contact":
                self._after_contact.append(spec)
        _dx, dS0, _dG, self.flags = self.evaluate()
        self._step_kernel_loaded = False
        # struts whose wheel starts on the runway (the runway condition's "just touching"): their
        # first contact is the aircraft settling, not a landing, so it makes no touchdown event
        # and "after touchdown" triggers count from the start
        self._ground_start = [bool(dS0[i, ix.D_BOTTOM_H] < GROUND_START_M) and self.S[i, ix.SP_ACTIVE] > 0.5
                              and self.x[ix.GEAR] >= 0.999 for i in range(len(self.strut_names))]
        if any(self._ground_start):
            self.first_contact_t = 0.0

    # --- derived quantities --------------------------------------------------------------
    @property
    def t(self) -> float:
        return round(self.step * self.dt, 9)  # exact step times, free of float noise in reports

    @property
    def S(self) -> np.ndarray:
        return self.failures.rows

    def _inputs_from(self, c: Controls) -> np.ndarray:
        U = np.zeros(ix.N_INPUTS)
        U[ix.IN_THROTTLE] = c.throttle
        U[ix.IN_ELEVATOR] = c.elevator
        U[ix.IN_AILERON] = c.aileron
        U[ix.IN_RUDDER] = c.rudder
        U[ix.IN_BRAKE_L] = c.brake_left
        U[ix.IN_BRAKE_R] = c.brake_right
        U[ix.IN_STEERING] = c.steering
        U[ix.IN_FLAP] = flap_fraction(self.aircraft, c.flaps)
        U[ix.IN_GEAR] = 1.0 if c.gear_down else 0.0
        return U

    def evaluate(self):
        """Derivative and diagnostics at the current state: (dx, strut diag, global diag, flags)."""
        ns, npts = len(self.strut_names), self.P.shape[0]
        dx = np.zeros_like(self.x)
        dS = np.zeros((ns, ix.N_STRUT_DIAG))
        dG = np.zeros(ix.N_GLOBAL_DIAG)
        flags = np.zeros(ns + npts, dtype=np.int64)
        diagnostics(self.x, self.t, self.B, self.S, self.P, self.U, dx, dS, dG, flags)
        return dx, dS, dG, flags

    def load_kernel(self) -> float:
        """Load the stepping kernel now, if ``advance`` has not yet (the station calls this before
        its clock starts: on a fresh install the compilation takes minutes, 120 s on the
        2-core development machine, which must not fall in the paced run). Returns the seconds it took (0 if already loaded)."""
        if self._step_kernel_loaded:
            return 0.0
        t0 = time.perf_counter()
        self._load_step_kernel()
        return time.perf_counter() - t0

    def _load_step_kernel(self) -> None:
        """Compile the stepping kernel (or load it from numba's cache) before ``advance`` starts
        its clock, with the argument types it passes, so that ``physics_wall_s`` and the
        summary's ``rt_factor`` time the physics loop only (on a fresh install the first
        compilation takes minutes). A zero-step call: nothing changes. A compilation leaves
        millions of objects to Python's garbage collector, whose next full collections would fall
        in the clock (a cold run of rest.toml timed 52 ms of physics, 27 ms warm): after one,
        they are collected here."""
        self._step_kernel_loaded = True
        t0 = time.perf_counter()
        run_aircraft(self.x.copy(), self.step, 0, self.dt, self.B, self.S, self.P, self.U, self.flags, 0,
                     np.empty((0, record_width(len(self.strut_names)))), 0, self.peaks.copy(), 0,
                     RUNWAY_LENGTH_M, RUNWAY_WIDTH_M / 2)
        if time.perf_counter() - t0 > COMPILED_S:
            gc.collect()

    # --- inputs and failures ---------------------------------------------------------------
    def set_controls(self, **changes: Any) -> Controls:
        """Change pilot inputs (validated like a scenario's [controls]); effective next step.
        While the autopilot is engaged, an axis the pilot moves is the pilot's from then on."""
        for k in changes:
            if k not in CONTROL_NAMES:
                raise ConfigError("command", k, changes[k], "unknown control (known: " + ", ".join(CONTROL_NAMES) + ")")
        from .config import from_dict, to_dict
        merged = {**to_dict(self.controls), **changes}
        new = from_dict(Controls, merged, "command", "controls")
        was = self.controls.autopilot
        self.controls = new
        if new.autopilot and not was:
            self._engage_autopilot()
        elif was and not new.autopilot:
            self.autopilot = None
        elif new.autopilot:
            self._pilot_axes |= set(changes) & AP_AXES
        self._compose_inputs()
        return self.controls

    def _engage_autopilot(self) -> None:
        from .autopilot import Autopilot
        from .trim import trim
        ap_cfg = self.scenario.autopilot
        try:
            tr = trim(self.aircraft, 67.0, -3.0, runway_elevation_m=self.scenario.environment.runway_elevation_m,
                      flaps=self.controls.flaps, gear_down=self.controls.gear_down)
            th, thr, el = tr.theta_rad, tr.throttle, tr.elevator
        except ConfigError:
            th, thr, el = math.radians(3.0), 0.4, 0.0
        self.autopilot = Autopilot(th, thr, el, touchdown_sink_mps=ap_cfg.touchdown_sink_mps,
                                   autobrake=ap_cfg.autobrake)
        self._pilot_axes = set()
        self._ap_update()

    def _ap_update(self) -> None:
        from .autopilot import observe
        if self.autopilot is not None:
            obs = observe(self)
            hand = self.scenario.autopilot.handover_height_m
            if hand is not None and self.autopilot.mode == "approach" and obs["wheel_height_m"] < hand:
                self._hand_over(obs["wheel_height_m"])
                return
            self.autopilot.update(obs)
        self._compose_inputs()

    def _hand_over(self, height_m: float) -> None:
        """The lesson's hand-over: the autopilot lets go at the hand-over height and the trainee
        flies on from the controls it was holding (so nothing jumps)."""
        held = {axis: float(min(1.0, max(0.0 if axis in ("throttle", "brake_left", "brake_right") else -1.0, v)))
                for axis, v in self.autopilot.out.items() if axis not in self._pilot_axes}
        self.set_controls(autopilot=False, **held)
        self._emit({"t_s": self.t, "type": "handover", "height_m": float(height_m),
                    "controls": {k: round(v, 6) for k, v in held.items()}})

    def _compose_inputs(self) -> None:
        U = self._inputs_from(self.controls)
        if self.autopilot is not None:
            for axis, value in self.autopilot.out.items():
                if axis not in self._pilot_axes:
                    U[_AXIS_INDEX[axis]] = value
        self.U = U

    def apply(self, command) -> dict:
        """Apply one command now (before the next step) and log it with its step number. A
        ``sim_core.commands`` object (``SetControls``, ``SetAutopilot``, ``InjectFailure``), or its
        recorded table (``inputs.jsonl``), which is converted first. Raises ``ConfigError`` on a
        bad or impossible command, changing nothing."""
        from .commands import InjectFailure, SetAutopilot, SetControls, SetRunway, SetWind, as_command
        cmd = as_command(command)
        extra: dict = {}
        if isinstance(cmd, SetControls):
            self.set_controls(**cmd.as_dict())
        elif isinstance(cmd, SetAutopilot):
            self.set_controls(autopilot=cmd.engaged)
        elif isinstance(cmd, InjectFailure):
            self.inject_failure(cmd.spec)
        elif isinstance(cmd, SetRunway):
            self.set_runway(cmd.condition)
            extra = {"text": cmd.condition.describe()}
        elif isinstance(cmd, SetWind):
            self.set_wind(cmd.environment)
        table = cmd.to_dict()
        entry = {"step": self.step, "command": table}
        self.inputs.append(entry)
        self._emit({"t_s": self.t, "type": "command", "action": table["type"],
                    **{k: v for k, v in table.items() if k != "type"}, **extra})
        return entry

    # --- runway condition and wind (docs/runway.md) ------------------------------------------
    def set_runway(self, cond: RunwayCondition) -> None:
        """The runway condition from the next step on (the kernel's body row)."""
        self.runway = cond
        pack_runway(self.B, cond)
        # the coefficients in effect back to the dry ones (the kernel rescales them when needed)
        for j, jn in ((ix.SP_MU_KIN_EFF, ix.SP_MU_KIN), (ix.SP_MU_RIM_KIN_EFF, ix.SP_MU_RIM_KIN)):
            self.failures.rows[:, j] = self.failures.rows[:, jn]

    def set_wind(self, env) -> None:
        """The steady wind, turbulence and gust of ``env`` (an ``Environment``; its
        ``runway_elevation_m`` is not used: the runway stays where it is) from the next step on."""
        from dataclasses import replace as _replace
        env = _replace(env, runway_elevation_m=self.environment.runway_elevation_m) \
            if env.runway_elevation_m != self.environment.runway_elevation_m else env
        self.environment = env
        self.wind = WindModel(env, self.dt) if env.unsteady else None
        self._wind_step = -1
        if self.wind is not None:
            self._wind_step = self.step
            self._wind_update()
        else:
            self.B[ix.B_WIND_N:ix.B_WIND_D + 1] = wind_vector_ned(env.wind_speed_mps, env.wind_from_deg)

    def _wind_update(self) -> None:
        from .physics.rotations import dcm
        R = dcm(self.x[ix.Q0:ix.Q3 + 1])
        v_e = R @ self.x[ix.U:ix.W + 1]
        air = v_e - self.wind.last
        psi = math.atan2(R[1, 0], R[0, 0])
        w = self.wind.update(self.t, float(-self.x[ix.X_D]), float(np.linalg.norm(air)), psi)
        if np.all(np.isfinite(w)):
            self.B[ix.B_WIND_N:ix.B_WIND_D + 1] = w

    @property
    def wind_ned_mps(self) -> tuple[float, float, float]:
        """The wind the kernel uses now (the air's velocity, earth axes)."""
        return tuple(float(v) for v in self.B[ix.B_WIND_N:ix.B_WIND_D + 1])

    def _spin_up(self, i: int) -> None:
        """At a wheel's touchdown on standing water or slush: a tire that touches down faster
        than its spin-up hydroplaning speed (7.7 sqrt(p) kt) does not spin up and hydroplanes
        down to that speed; otherwise it rolls and the dynamic value (9 sqrt(p) kt) holds
        (docs/runway.md, "Hydroplaning")."""
        sp = self.aircraft.gear[i]
        v_dyn = hydroplaning_speed_mps(sp.tire_pressure_Pa)
        v_spin = hydroplaning_speed_mps(sp.tire_pressure_Pa, spin_up=True)
        v = self._velocity_earth()
        gs = float(math.hypot(v[0], v[1]))
        from .physics.rotations import dcm
        x_wheel = float(self.x[ix.X_N] + (dcm(self.x[ix.Q0:ix.Q3 + 1]) @ np.asarray(sp.attach_b_m))[0])
        value = v_spin if (self.runway.flooded_at(x_wheel) and gs > v_spin) else v_dyn
        self.failures.nominal[i, ix.SP_V_HYD] = value
        self.failures.rows[i, ix.SP_V_HYD] = value

    def queue(self, step: int, command) -> None:
        """Apply ``command`` when the run reaches ``step`` (replay of a recorded run). Commands
        for one step keep their order; a bad one is refused now (``ConfigError``)."""
        from .commands import as_command
        item = (int(step), as_command(command))
        if not self._queued or self._queued[-1][0] <= item[0]:
            self._queued.append(item)          # recorded inputs come in order: no re-sorting
        else:
            items = sorted([*self._queued, item], key=lambda sc: sc[0])   # stable: order kept
            self._queued.clear()
            self._queued.extend(items)

    def inject_failure(self, spec: FailureSpec) -> dict:
        """Real-time injection: the failure takes effect before the next step. Raises
        ``ConfigError`` for an impossible request (wrong strut, kind or setting, or a conflict with
        an active failure); changes nothing then."""
        spec = replace(spec, trigger="now", at_s=None)
        validate_failure(spec, self.aircraft, "command", "failure")
        reason = self.failures.can_add(spec)
        if reason is not None:
            raise ConfigError("command", "failure.kind", spec.kind, reason)
        return self._activate(spec, "now")

    def _activate(self, spec: FailureSpec, trigger: str, extra: dict | None = None) -> dict | None:
        i = self.strut_names.index(spec.strut)
        L = float(self.x[ix.strut_offset(i) + ix.S_L])
        act = self.failures.activate(spec, self.t, trigger, L)
        if act is None:
            return None
        ev = {"t_s": self.t, "type": "failure", "strut": spec.strut, "kind": spec.kind,
              "severity": spec.severity, "trigger": trigger}
        if spec.frequency_hz is not None:
            ev["frequency_hz"] = spec.frequency_hz
        if extra:
            ev.update(extra)
        self._emit(ev)
        return ev

    def _emit(self, ev: dict) -> None:
        self.events.append(ev)
        if ev.get("type") == "failure":
            self.failure_events.append(ev)
        if self.on_event is not None:
            self.on_event(ev)

    @property
    def event_count(self) -> int:
        """Every event of the run so far, forgotten ones included."""
        return self.events_forgotten + len(self.events)

    def forget_events(self, n: int) -> None:
        """Drop the first ``n`` events from ``events`` (they are recorded and published);
        ``event_count`` and ``failure_events`` keep counting them."""
        n = max(0, min(int(n), len(self.events)))
        if n:
            del self.events[:n]
            self.events_forgotten += n

    def log(self, ev: dict) -> None:
        """Record an outside event (a station command, an error) at the current time."""
        self._emit({"t_s": self.t, **ev})

    # --- stepping ----------------------------------------------------------------------------
    def _next_stop(self, limit: int) -> int:
        """Step number of the next scheduled change or timed failure, at most ``limit``."""
        nxt = limit
        for step, _e in self._schedule:
            if step > self.step:
                nxt = min(nxt, step)
                break
        for spec in self.failures.pending:
            when = self._trigger_step(spec)
            if when is not None and when > self.step:
                nxt = min(nxt, when)
        for step, _c in self._queued:
            if step > self.step:
                nxt = min(nxt, step)
                break
        if self.autopilot is not None:
            every = max(1, int(round(_AP_PERIOD_S / self.dt)))
            nxt = min(nxt, (self.step // every + 1) * every)
        if self.wind is not None:
            nxt = min(nxt, (self.step // self.wind.every + 1) * self.wind.every)
        return nxt

    def _trigger_step(self, spec: FailureSpec) -> int | None:
        if spec.trigger == "at_time":
            return int(round(spec.at_s / self.dt))
        if spec.trigger == "after_contact" and self.first_contact_t is not None:
            return int(round((self.first_contact_t + spec.at_s) / self.dt))
        return None

    def apply_queued(self) -> None:
        """Apply the queued commands due at the current step (a refused one becomes an error
        event). Also called by the run driver before the closing row, so that commands recorded
        at a run's last step are replayed too."""
        while self._queued and self._queued[0][0] <= self.step:
            _step, cmd = self._queued.popleft()
            try:
                self.apply(cmd)
            except ConfigError as exc:
                self._emit({"t_s": self.t, "type": "error", "message": str(exc)})

    def _due_now(self) -> None:
        """Apply schedule entries, queued commands, timed failures, the unsteady wind and the
        autopilot due now."""
        while self._schedule and self._schedule[0][0] <= self.step:
            _step, entry = self._schedule.pop(0)
            self.set_controls(**dict(entry.changes))
        self.apply_queued()
        if self.wind is not None and self.step % self.wind.every == 0 and self._wind_step != self.step:
            self._wind_step = self.step
            self._wind_update()
        for spec in list(self.failures.pending):
            when = self._trigger_step(spec)
            if when is not None and when <= self.step:
                self._activate(spec, spec.trigger)
        if self.autopilot is not None:
            every = max(1, int(round(_AP_PERIOD_S / self.dt)))
            if self.step % every == 0 and self._ap_step != self.step:
                self._ap_step = self.step
                self._ap_update()

    def advance(self, n_steps: int, recorder=None) -> int:
        """Run up to ``n_steps`` steps, handling events at their exact step. Returns the steps
        taken (fewer only if the run stopped on a non-finite state)."""
        if not self._step_kernel_loaded:
            self._load_step_kernel()
        target = self.step + n_steps
        rec_every = recorder.record_every if recorder is not None else 0
        ns = len(self.strut_names)
        while self.step < target and self.stopped_reason is None:
            self._due_now()
            stop_at = self._next_stop(target)
            # on the ground, a runway excursion is looked for at least every EXCURSION_CHECK_S:
            # the kernel stops at those steps when the centre is off the runway (STOP_EDGE)
            edge_every = max(1, int(round(EXCURSION_CHECK_S / self.dt))) if self._on_ground() else 0
            chunk = stop_at - self.step
            if chunk <= 0:
                continue
            rec = None
            if recorder is not None:
                rec = np.empty((chunk // rec_every + 2, record_width(ns)))
            else:
                rec = np.empty((0, record_width(ns)))
            t0 = time.perf_counter()
            start = self.step
            done, reason, nrec = run_aircraft(self.x, self.step, chunk, self.dt, self.B, self.S, self.P,
                                              self.U, self.flags, rec_every, rec, 0, self.peaks, edge_every,
                                              RUNWAY_LENGTH_M, RUNWAY_WIDTH_M / 2)
            self.physics_wall_s += time.perf_counter() - t0
            # the row of a step that crossed a threshold was written before the threshold's
            # failure (below): the kernel's second row for that step is left out
            first = 1 if (self._threshold_row_step == start and rec_every and start % rec_every == 0) else 0
            self._threshold_row_step = None
            if recorder is not None and nrec > first:
                recorder.add_rows(rec[first:nrec], self.failures.failed_mask())
            self.step += done
            if self._on_ground():
                self._check_excursion()
            if reason == ix.STOP_DONE or reason == ix.STOP_EDGE:
                continue
            crossing = None
            if reason == ix.STOP_THRESHOLD and recorder is not None and self.step % rec_every == 0:
                crossing = self.record_row()   # the loads of the step that crossed the threshold
            self.handle_stop(reason)
            if crossing is not None:
                # recorded with the load that broke the strut (so the telemetry's maximum is the
                # report's peak) and the failure it caused, active from this step on
                recorder.add_rows(crossing, self.failures.failed_mask())
                self._threshold_row_step = self.step
        return n_steps - (target - self.step)

    def handle_stop(self, reason: int) -> None:
        """Handle a kernel stop (threshold, contact change, non-finite state) at the current step:
        new contact flags, events, and a threshold's failure. Public for batch drivers (sweeps)."""
        dx, dS, dG, flags = self.evaluate()
        if reason == ix.STOP_NONFINITE:
            self.stopped_reason = "nonfinite"
            self._emit({"t_s": self.t, "type": "error",
                        "message": "the physics produced a non-finite state; run stopped at the last good state"})
            return
        if reason == ix.STOP_THRESHOLD:
            # the step that crossed a threshold is a state of the run: its loads count in the
            # peaks (the kernel stops before folding them in)
            np.maximum(self.peaks[:, 0], dS[:, ix.D_F_OLEO], out=self.peaks[:, 0])
            np.maximum(self.peaks[:, 1], dS[:, ix.D_F_TIRE], out=self.peaks[:, 1])
            self._fire_thresholds(dS)
        # contact changes (also after a threshold failure changed the gear)
        dx, dS, dG, flags = self.evaluate()
        self._contact_changes(flags)

    def replay_contact_event(self, step: int, x: np.ndarray, flags: np.ndarray) -> None:
        """A contact change that a batch kernel kept in its event buffer and stepped past
        (``kernel.run_batch``): handled as ``handle_stop`` would have handled the kernel's stop
        at ``step``, with the state ``x`` and the new contact ``flags`` of that step. Only for runs
        whose stops do nothing but emit events and take the new flags: no failures or thresholds
        and no runway that spins a wheel up at touchdown (``runway.flooded``)."""
        assert not self.runway.flooded, "a flooded runway's touchdown changes the state: stop there"
        x_now, step_now = self.x, self.step
        self.x, self.step = x, int(step)
        try:
            self._contact_changes(np.array(flags, dtype=self.flags.dtype))   # a copy: the buffer is reused
        finally:
            self.x, self.step = x_now, step_now

    def _contact_changes(self, flags: np.ndarray) -> None:
        """Events of the contact flags changing from ``self.flags`` to ``flags`` at the current
        step and state; then ``self.flags = flags``."""
        ns = len(self.strut_names)
        new, old = flags.tolist(), self.flags.tolist()   # (Python ints: cheaper to compare)
        t = self.t
        sink = None   # the earth-frame sink rate of the current state, once asked for
        for i in range(ns):
            if new[i] != old[i]:
                name = self.strut_names[i]
                if new[i] and self._ground_start[i]:
                    self._ground_start[i] = False   # settling onto the gear at the start
                    continue
                self._ground_start[i] = False
                if new[i]:
                    if self.runway.flooded:
                        self._spin_up(i)
                        sink = None   # the state changed
                    if sink is None:
                        sink = float(self._velocity_earth()[2])
                    ev = {"t_s": t, "type": "touchdown", "strut": name, "sink_rate_mps": sink,
                          "x_m": float(self.x[ix.X_N]), "y_m": float(self.x[ix.X_E])}
                    self._emit(ev)
                    if self.first_contact_t is None:
                        self.first_contact_t = t
                        self.touchdown = {"t_s": t, "sink_rate_mps": sink, "strut": name}
                else:
                    self._emit({"t_s": t, "type": "liftoff", "strut": name})
        for j in range(len(self.point_names)):
            if new[ns + j] and not old[ns + j]:
                if sink is None:
                    sink = float(self._velocity_earth()[2])
                self._emit({"t_s": t, "type": "structure_contact", "point": self.point_names[j],
                            "sink_rate_mps": sink})
        self.flags = flags

    def _on_ground(self) -> bool:
        ns = len(self.strut_names)
        return bool(np.any(self.flags[:ns])) and self.stopped_reason is None

    def _check_excursion(self) -> None:
        """A runway excursion event, once per kind: the aircraft's centre on the ground past an
        edge ("left edge" / "right edge", looking along the runway), past the far end
        ("overrun") or before the threshold ("undershoot")."""
        x, y = float(self.x[ix.X_N]), float(self.x[ix.X_E])
        where = None
        if x > RUNWAY_LENGTH_M:
            where = "overrun"
        elif x < 0.0:
            where = "undershoot"
        elif abs(y) > RUNWAY_WIDTH_M / 2:
            where = "right edge" if y > 0 else "left edge"
        if where is None or where in self._excursions:
            return
        self._excursions.add(where)
        v = self._velocity_earth()
        self._emit({"t_s": self.t, "type": "excursion", "where": where, "x_m": x, "y_m": y,
                    "speed_mps": float(math.hypot(v[0], v[1]))})

    def _fire_thresholds(self, dS: np.ndarray) -> None:
        S = self.S
        for i, name in enumerate(self.strut_names):
            checks = (("tire", dS[i, ix.D_F_TIRE], S[i, ix.SP_TH_TIRE], "tire_burst_N"),
                      ("sever", dS[i, ix.D_F_OLEO], S[i, ix.SP_TH_SEVER], "strut_sever_N"),
                      ("jam", dS[i, ix.D_F_OLEO], S[i, ix.SP_TH_JAM], "strut_jam_N"))
            for which, force, limit, label in checks:
                if force > limit and self.failures._armed[name][which]:
                    self._emit({"t_s": self.t, "type": "threshold", "strut": name, "threshold": label,
                                "force_N": float(force), "limit_N": float(limit)})
                    spec = self.failures.threshold_failure(name, which)
                    self._activate(spec, "threshold", {"threshold": label})

    def _velocity_earth(self) -> np.ndarray:
        return dcm(self.x[ix.Q0:ix.Q3 + 1]) @ self.x[ix.U:ix.W + 1]

    # --- outputs -----------------------------------------------------------------------------
    def snapshot(self, design_load_N: float = 60000.0):
        """A frozen ``Snapshot`` of the current instant (for the scene and instruments)."""
        from .physics.rotations import dcm
        from .snapshot import Snapshot, StrutView, hydroplaning, wheel_locked, wheel_x_m
        _dx, dS, dG, _flags = self.evaluate()
        x = self.x
        ac = self.aircraft
        r_be = dcm(x[ix.Q0:ix.Q3 + 1])
        vel_e = r_be @ x[ix.U:ix.W + 1]
        struts = []
        deployed_all = x[ix.GEAR] >= 0.999
        for i, sp in enumerate(ac.gear):
            row = self.S[i]
            xs, _ys, zs = sp.strut_axes_b()
            kinds = tuple(self.failures.kinds_on(sp.name))
            tire = row[ix.SP_TIRE] > 0.5
            r_now = sp.tire_radius_m if tire else sp.rim_radius_m
            sever = self.scenario.thresholds.strut_sever_N
            struts.append(StrutView(
                name=sp.name, attach_b_m=tuple(sp.attach_b_m), sdl_b=tuple(float(v) for v in zs),
                x_s_b=tuple(float(v) for v in xs), hub_dist_m=float(dS[i, ix.D_L]),
                hub_unloaded_m=sp.hub_unloaded_m, hub_min_m=sp.hub_min_m,
                turn_angle_rad=float(dS[i, ix.D_PSI_T]), tire_radius_m=sp.tire_radius_m,
                rim_radius_m=sp.rim_radius_m,
                tire_deflection_m=float(max(0.0, r_now - (dS[i, ix.D_ZG] - dS[i, ix.D_L]))) if dS[i, ix.D_WOW] else 0.0,
                wow=bool(dS[i, ix.D_WOW] > 0.5), deployed=bool(deployed_all and row[ix.SP_ACTIVE] > 0.5),
                tire_present=bool(tire), severed=bool(row[ix.SP_ATTACHED] < 0.5), failed=bool(kinds),
                failure_kinds=kinds, tire_force_N=float(dS[i, ix.D_F_TIRE]),
                oleo_force_N=float(dS[i, ix.D_F_OLEO]), normal_force_N=float(dS[i, ix.D_F_NORMAL]),
                roll_force_N=float(dS[i, ix.D_F_ROLL]), side_force_N=float(dS[i, ix.D_F_SIDE]),
                limit_N=float(sever) if sever else design_load_N,
                grip_ratio=(float(dS[i, ix.D_MU_Y]) / sp.mu_kinetic if dS[i, ix.D_WOW] > 0.5 and row[ix.SP_TIRE] > 0.5
                            else 1.0),
                hydroplaning=bool(dS[i, ix.D_WOW] > 0.5
                                  and hydroplaning(float(dS[i, ix.D_MU_Y]), sp.mu_kinetic,
                                                   self.runway.flooded_at(wheel_x_m(float(x[ix.X_N]), r_be, sp.attach_b_m,
                                                                                    zs, float(dS[i, ix.D_L]))),
                                                   float(self.B[ix.B_RWY_HYD_RATIO]))),
                wheel_locked=wheel_locked(float(dS[i, ix.D_MU_X]), float(dS[i, ix.D_MU_Y]))))
        c = self.controls
        return Snapshot(
            t_s=self.t, step=self.step, pos_ned_m=tuple(float(v) for v in x[ix.X_N:ix.X_D + 1]),
            quat_wxyz=tuple(float(v) for v in x[ix.Q0:ix.Q3 + 1]), euler_deg=self.euler_deg(),
            vel_body_mps=tuple(float(v) for v in x[ix.U:ix.W + 1]),
            rates_degps=tuple(math.degrees(float(v)) for v in x[ix.P:ix.R + 1]),
            gs_mps=float(math.hypot(vel_e[0], vel_e[1])), tas_mps=float(dG[ix.G_TAS]),
            vs_mps=float(-vel_e[2]), h_cg_m=float(-x[ix.X_D]),
            radio_height_m=float(max(0.0, min((dS[i, ix.D_BOTTOM_H] for i in range(len(ac.gear))),
                                              default=-x[ix.X_D]))),
            alt_m=float(self.scenario.environment.runway_elevation_m - x[ix.X_D]),
            alpha_deg=math.degrees(float(dG[ix.G_ALPHA])), gear_pos=float(x[ix.GEAR]),
            gear_down_cmd=c.gear_down, flap_pos=float(x[ix.FLAP]), throttle=float(self.U[ix.IN_THROTTLE]),
            thrust_N=float(dG[ix.G_THRUST]), brake_left=float(self.U[ix.IN_BRAKE_L]),
            brake_right=float(self.U[ix.IN_BRAKE_R]), steering=float(self.U[ix.IN_STEERING]),
            elevator=float(self.U[ix.IN_ELEVATOR]),
            aileron=float(self.U[ix.IN_AILERON]), rudder=float(self.U[ix.IN_RUDDER]),
            autopilot=c.autopilot, structure_contacts=int(dG[ix.G_STRUCT_N]), struts=tuple(struts),
            stopped=self.stopped_reason, runway=self.runway, wind_ned_mps=self.wind_ned_mps)

    def euler_deg(self) -> tuple[float, float, float]:
        phi, th, psi = euler_from_quat(*self.x[ix.Q0:ix.Q3 + 1])
        return math.degrees(phi), math.degrees(th), math.degrees(psi)

    def record_row(self) -> np.ndarray:
        """The current state as one kernel record row (1 x record_width)."""
        dx, dS, dG, _flags = self.evaluate()
        return np.concatenate([[self.t], self.x, dG, dS.ravel(), self.U])[None, :]

    def telemetry_now(self) -> dict[str, float]:
        """The current telemetry row as a dict (for snapshots and the final summary)."""
        tab = telemetry.table(self.record_row(), self.strut_names, self.failures.failed_mask(),
                              self.scenario.environment.runway_elevation_m)
        return dict(zip(telemetry.columns(self.strut_names), (float(v) for v in tab[0])))
