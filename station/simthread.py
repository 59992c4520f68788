"""The station's real-time sim thread (docs/architecture.md, "Data flow" and "Pacing").

One thread owns the run (a ``RecordedRun``: the ``Simulation`` and its recording). Everything
else - GUI callbacks on viser's thread pool, the render thread, the keyboard - only ``submit``
commands (``sim_core.commands``, in an ``Envelope`` naming their source); the sim thread applies
them between steps, stamped with the step number (``inputs.jsonl``), so every run can be replayed
exactly. What the views draw goes the other way, as immutable ``Frame``s on ``self.bus``: the
thread publishes one at ``frame_hz`` and one after every command, so a view never reads the
simulation itself.

On each wake-up (every few ms) it runs, in one nogil kernel call, as many steps as the wall clock
says are due; catch-up is capped, and time it had to drop is counted and logged as a ``slip``
instead of spiralling. ``fast`` runs as fast as possible.

A stopped run is a state like any other: sim commands are then refused with a message (press
Start for a new run). No command and no exception ends the thread: an error closes the run
cleanly, is published on every page (``Frame.message``, status "error") and Start recovers.
"""
from __future__ import annotations

import logging
import queue
import sys
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass, replace
from datetime import datetime
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable

import numpy as np

from sim_core.commands import (SIM_COMMAND_TYPES, Envelope, Freeze, Restart, Resume, Stop)
from sim_core.config import ConfigError, to_dict
from sim_core.frames import Frame, FrameBus, RunInfo
from sim_core.runner import RecordedRun
from sim_core.scenario import Scenario
from sim_core import telemetry

log = logging.getLogger("station")

MAX_QUEUED = 2000        # commands waiting for the sim thread
MAX_PER_TICK = 200       # commands applied per wake-up (the rest wait for the next one)
# Catch-up after a host stall: up to 1 s of due steps are run at the next wake-up (about 1000
# steps, a few tens of ms of one core), so the run keeps to the wall clock through the short
# stalls of a loaded machine; beyond that the time is dropped (a slip) rather than fast-forward
# the trainee through seconds they never saw.
MAX_CATCHUP_S = 1.0


@dataclass
class PacingStats:
    wakeups: int = 0
    slips: int = 0
    slipped_s: float = 0.0
    lag_s: float = 0.0          # wall-clock time the sim is behind right now


# measured on the 2-core development machine with an empty cache: 46 s to build the first run
# (its derivative and diagnostics), 120 s to load the stepping kernel
PREPARING_MESSAGE = ("Preparing the physics: the first start after an install or an update compiles it "
                     "(a few minutes, once). The run starts by itself when it is ready.")


class SimThread(threading.Thread):
    _kernel_ready = False    # the stepping kernel has been loaded in this process (_prepare)

    def __init__(self, scenario: Scenario, record_dir: str | Path = "runs", *, fast: bool = False,
                 wake_s: float = 0.002, max_catchup_s: float = MAX_CATCHUP_S, frame_hz: float = 60.0,
                 on_message: Callable[[str, str, str], None] | None = None, bus: FrameBus | None = None,
                 idle_wake_s: float = 0.05):
        super().__init__(name="sim", daemon=True)
        self.base_scenario = scenario
        self.scenario = scenario          # the current run's (frozen; replaced, never changed)
        self.record_dir = Path(record_dir)
        self.fast = fast
        self.wake_s = wake_s
        self.idle_wake_s = idle_wake_s
        self.max_catchup_s = max_catchup_s
        self.frame_period = 1.0 / frame_hz
        self.on_message = on_message or (lambda level, text, source: None)
        self.bus = bus or FrameBus()
        # bounded: a flooding client cannot grow it without end; what does not fit is dropped,
        # counted and logged as an event, and the sim keeps real time
        self.commands: queue.Queue = queue.Queue(maxsize=MAX_QUEUED)
        self.dropped = 0             # commands dropped (queue full, a guard's rate limit): count_dropped
        self._dropped_lock = threading.Lock()
        self._dropped_logged = 0
        self.run_dirs: list[Path] = []
        self.stats = PacingStats()
        self.errors: list[str] = []
        self.last_summary: dict | None = None
        self.until_s: float | None = None    # headless: end the thread this long into the run
        self.until_step: int | None = None
        # owned by the sim thread
        self._run: RecordedRun | None = None
        self._info: RunInfo | None = None
        self._status = "idle"
        self._message = ""
        self._exit = threading.Event()
        self._anchor_wall = 0.0
        self._anchor_step = 0
        self._last_frame = 0.0
        self._last_flush = 0.0
        self._events_sent = 0
        self._rows: list[np.ndarray] = []
        self._new_run = False
        self._pacing = None
        # wake-up lag (how much later than asked each sleep ended, s) and the thread's CPU time:
        # read by the benchmarks (bench/bench_seats.py), never by the pacing itself
        self.wake_lags: deque[float] = deque(maxlen=50000)
        self.cpu_s = 0.0

    # --- the public, thread-safe side --------------------------------------------------------
    def submit(self, command: Any, source: str = "trainee") -> None:
        """Queue a command (or an ``Envelope``); applied by the sim thread before its next step.
        A command that is not one is refused here, with the same message path."""
        try:
            env = command if isinstance(command, Envelope) else Envelope(command, source)
        except ConfigError as exc:
            self._report("error", str(exc), source)
            return
        try:
            self.commands.put_nowait(env)
        except queue.Full:
            self.count_dropped(1)

    def count_dropped(self, n: int) -> None:
        """Count ``n`` commands that never reached the queue (any thread may call this); the sim
        thread records them as one ``commands_dropped`` event at its next wake-up."""
        with self._dropped_lock:
            self.dropped += n

    def stop_thread(self, timeout: float = 10.0) -> None:
        self._exit.set()
        self.join(timeout)

    @property
    def frame(self) -> Frame | None:
        return self.bus.latest()

    # --- the thread ----------------------------------------------------------------------------
    def start_run(self, scenario: Scenario | None = None) -> None:
        """Close the current run and start a new one (sim thread, or before ``start()``)."""
        self._close_run()
        first = not SimThread._kernel_ready
        if first:   # building the run compiles its first kernels too: say so before
            self._announce_preparing()
        scen = scenario or self.scenario
        stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
        run_id = f"{stamp}-{scen.condition}"
        n = 1
        while (self.record_dir / run_id).exists():
            n += 1
            run_id = f"{stamp}-{scen.condition}-{n}"
        try:
            run = RecordedRun(scen, self.record_dir / run_id, on_rows=self._rows.append)
        except BaseException:
            if first:   # no run: not "starting" any more (the caller reports the error)
                self._status = "stopped"
                self._message = ""
            raise
        run.rec.on_error = self._recording_failed
        self.scenario = scen
        self._run = run
        self.run_dirs.append(self.record_dir / run_id)
        th = scen.thresholds
        self._info = RunInfo(run_id=run_id, condition=scen.condition, aircraft=scen.aircraft,
                             columns=tuple(telemetry.columns(scen.aircraft.strut_names)), dt_s=scen.dt_s,
                             record_every=run.every, sever_limit_N=th.strut_sever_N,
                             thresholds=MappingProxyType(to_dict(th)),
                             runway_elevation_m=scen.environment.runway_elevation_m,
                             record_dir=str(self.record_dir))
        self._events_sent = 0
        self._rows.clear()
        self._new_run = True
        if self.until_s is not None:   # before the load: a failed one then ends a headless thread
            self.until_step = run.sim.step + int(round(self.until_s / scen.dt_s))
        if not self._prepare(run):
            return
        self._status = "running"
        self._message = ""
        self._resync()
        self._pacing = (self.record_dir / run_id / "pacing.csv").open("w")
        self._pacing.write("t_s,wall_s,lag_s,slips\n")
        self._pacing_wall0 = time.perf_counter()
        self._pacing_next = 0.0
        log.info("run %s started (%s) in %s", run_id, scen.condition, self.record_dir)
        self._publish()

    def _prepare(self, run: RecordedRun) -> bool:
        """Load the stepping kernel before the run's clock starts. The first time in a process it
        may compile (minutes after an install or a change of the physics; every page has
        been told, ``_announce_preparing``): the time is not charged to the run as a slip.
        False if it failed (the run is closed and every page shows the error)."""
        try:
            took = run.sim.load_kernel()
        except Exception:
            self._fail("loading the physics failed: " + traceback.format_exc(limit=4))
            return False
        if not SimThread._kernel_ready:
            SimThread._kernel_ready = True
            log.info("physics ready (%.1f s to load the stepping kernel)", took)
        return True

    def _announce_preparing(self) -> None:
        """Status ``starting`` with ``PREPARING_MESSAGE`` on every page, before the first run of
        the process is built (its kernels may compile), and no run shown meanwhile."""
        self._run = None
        self._info = None
        self._status = "starting"
        self._message = PREPARING_MESSAGE
        self._publish()

    def _recording_failed(self, error: str) -> None:
        """The disk refused a write: the recording stops (its summary says complete: false), the
        run goes on, and every page says so."""
        self._message = f"Recording stopped ({error}); the simulation goes on, unrecorded."
        self._report("error", f"recording of run {self._info.run_id if self._info else '?'} stopped: {error}",
                     "operator")

    def _close_run(self, status: str = "stopped") -> None:
        if self._pacing is not None and not self._pacing.closed:
            self._pacing.close()
        if self._run is not None and not self._run.closed:
            try:
                self.last_summary = self._run.close()
            except Exception:  # never lose the thread over a summary
                self._report("error", "closing the run failed: " + traceback.format_exc(limit=2))
        if self._run is not None and self._status in ("running", "frozen"):
            self._status = status

    def _resync(self) -> None:
        self._anchor_wall = time.perf_counter()
        self._anchor_step = self._run.sim.step if self._run is not None else 0

    def _report(self, level: str, text: str, source: str = "trainee") -> None:
        """Log, keep, and tell the view that sent the command (the instructor's refusals must not
        show on the trainee's page)."""
        (log.error if level == "error" else log.info)(text)
        if level == "error":
            self.errors.append(text)
            del self.errors[:-200]
        try:
            self.on_message(level, text, source)
        except Exception:
            pass

    def _fail(self, text: str) -> None:
        """An unexpected error: close the run cleanly and tell every page."""
        self._report("error", text, "operator")
        self._message = "The simulation stopped on an error; press Start / Restart to fly again. (" + \
            text.strip().splitlines()[-1][:200] + ")"
        try:
            if self._run is not None and not self._run.closed:
                self._run.sim.log({"type": "error", "message": "station error; run stopped"})
        except Exception:
            pass
        self._close_run("error")
        self._status = "error"

    def run(self) -> None:
        # a short GIL switch interval so that the render and GUI threads cannot hold the sim
        # thread off for long (the kernel itself runs without the GIL)
        if sys.getswitchinterval() > 0.001:
            sys.setswitchinterval(0.001)
        try:
            if self._run is None:
                try:
                    self.start_run()
                except ConfigError as exc:
                    self._fail(str(exc))
            while not self._exit.is_set():
                try:
                    self._tick()
                except Exception:
                    self._fail("sim thread: " + traceback.format_exc(limit=4))
                if self.until_step is not None and (self._run is None or self._run.closed
                                                    or self._run.sim.step >= self.until_step):
                    break
                if self._status == "running" and self.fast:
                    continue
                # nobody waits on a stopped or frozen run: wake up rarely (idle CPU near zero)
                asked = self.wake_s if self._status == "running" else self.idle_wake_s
                t_sleep = time.perf_counter()
                time.sleep(asked)
                if self._status == "running":
                    self.wake_lags.append(time.perf_counter() - t_sleep - asked)
                self.cpu_s = time.thread_time()
        finally:
            try:
                self._close_run()
                self._publish()
            except Exception:
                log.error("closing: %s", traceback.format_exc(limit=2))

    def _tick(self) -> None:
        changed = self._drain()
        if self._status == "running":
            self._step_due()
        now = time.perf_counter()
        if changed or now - self._last_frame >= self.frame_period:
            self._publish()

    def _step_due(self) -> None:
        sim = self._run.sim
        if sim.stopped_reason is not None:
            self._report("error", f"run stopped: {sim.stopped_reason}", "operator")
            self._message = f"The run stopped: {sim.stopped_reason}. Press Start / Restart for a new run."
            self._close_run()
            return
        if self.fast:
            n = int(round(0.05 / sim.dt))
        else:
            due = int((time.perf_counter() - self._anchor_wall) / sim.dt) + self._anchor_step - sim.step
            cap = max(1, int(round(self.max_catchup_s / sim.dt)))
            self.stats.lag_s = max(0, due) * sim.dt
            if due > cap:
                dropped = (due - cap) * sim.dt
                self.stats.slips += 1
                self.stats.slipped_s += dropped
                sim.log({"type": "slip", "dropped_s": dropped})
                self._anchor_step -= due - cap
                due = cap
            n = due
        if self.until_step is not None:
            n = min(n, self.until_step - sim.step)
        if n > 0:
            self._run.advance(n)
            wall = time.perf_counter() - self._pacing_wall0
            if wall >= self._pacing_next and not self._pacing.closed:
                # sim time against wall time, 10 times a second: how well the pacing holds
                self._pacing_next = wall + 0.1
                try:
                    self._pacing.write(f"{sim.t:.6f},{wall:.6f},{self.stats.lag_s:.6f},{self.stats.slips}\n")
                    self._pacing.flush()
                except OSError:
                    self._pacing.close()
        self.stats.wakeups += 1

    def _drain(self) -> bool:
        changed = False
        if self.dropped > self._dropped_logged:
            n = self.dropped - self._dropped_logged
            self._dropped_logged = self.dropped
            self._report("error", f"{n} commands dropped: they came faster than the station applies them", "operator")
            if self._run is not None and not self._run.closed:
                self._run.sim.log({"type": "commands_dropped", "count": n, "total": self.dropped})
        for _ in range(MAX_PER_TICK):
            try:
                env = self.commands.get_nowait()
            except queue.Empty:
                return changed
            changed = True
            try:
                self._apply(env.command)
            except ConfigError as exc:
                self._report("error", str(exc), env.source)
                if self._run is not None and not self._run.closed:
                    self._run.sim.log({"type": "error", "message": str(exc)})
        return changed

    def _apply(self, cmd: Any) -> None:
        if isinstance(cmd, SIM_COMMAND_TYPES):
            if self._run is None or self._run.closed:
                raise ConfigError("command", "run", self._status,
                                  "no run in progress: press Start / Restart for a new run")
            self._run.apply(cmd)
        elif isinstance(cmd, Freeze):
            if self._status == "running":
                self._status = "frozen"
                self._run.sim.log({"type": "command", "action": "freeze"})
        elif isinstance(cmd, Resume):
            if self._status == "frozen":
                self._status = "running"
                self._resync()
                self._run.sim.log({"type": "command", "action": "resume"})
        elif isinstance(cmd, Restart):
            if cmd.scenario is not None:
                self.start_run(cmd.scenario)      # the instructor's exercise
            else:
                self.start_run(self._with_condition(cmd.condition))
        elif isinstance(cmd, Stop):
            if self._run is not None and not self._run.closed:
                self._run.sim.log({"type": "command", "action": "stop"})
                self._message = "Run stopped. Press Start / Restart for a new run."
            self._close_run()

    def _with_condition(self, cond: str | None) -> Scenario:
        scen = self.scenario
        if cond is None or cond == scen.condition:
            return scen
        # the chosen condition, without the file's [initial] adjustments; aircraft and other
        # settings (and their overrides) as they were
        raw = {k: v for k, v in scen.raw.items() if k != "initial"}
        raw["condition"] = cond
        return replace(scen, condition=cond, initial=None, raw=raw)

    # --- frames ----------------------------------------------------------------------------------
    def _publish(self) -> None:
        self._last_frame = time.perf_counter()
        run = self._run
        if run is None:
            self.bus.publish(Frame(seq=self.bus.next_seq(), status=self._status, message=self._message,
                                   slips=self.stats.slips, slipped_s=self.stats.slipped_s))
            return
        sim = run.sim
        events = sim.events
        n = len(events)
        new = tuple(MappingProxyType(dict(e)) for e in events[self._events_sent:n])
        # recorded in events.jsonl and now handed on: a long session does not keep them twice
        sim.forget_events(n)
        self._events_sent = 0
        n = sim.event_count
        rows = None
        if self._rows:
            rows = np.concatenate(self._rows) if len(self._rows) > 1 else self._rows[0]
            rows.setflags(write=False)
            self._rows.clear()
        ap = sim.autopilot
        frame = Frame(
            seq=self.bus.next_seq(), status=self._status, run=self._info, snap=sim.snapshot(), events=new,
            event_count=n, rows=rows, active_failures=tuple(sim.failures.active),
            autopilot_mode=ap.mode if ap is not None else None,
            peaks_N=tuple((float(a), float(b)) for a, b in sim.peaks),
            touchdown=None if sim.touchdown is None else MappingProxyType(dict(sim.touchdown)),
            controls=MappingProxyType(to_dict(sim.controls)), slips=self.stats.slips,
            slipped_s=self.stats.slipped_s, lag_s=self.stats.lag_s, message=self._message,
            new_run=self._new_run)
        self._new_run = False
        self.bus.publish(frame)
        if self._last_frame - self._last_flush > 0.5 and not run.closed:
            self._last_flush = self._last_frame
            run.flush()   # so that a download or a debrief sees the telemetry so far
