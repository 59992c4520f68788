"""The Dask side of Monte Carlo studies (``sim_core.montecarlo``): the engine that runs a study's
tasks on a Dask ``LocalCluster`` or on the cluster at ``--scheduler``, and the worker plugin that
warms numba once per worker. Kept apart so that the other engines' worker processes never import
Dask."""
from __future__ import annotations

import asyncio
import logging
import time

import dask

from distributed.diagnostics.plugin import WorkerPlugin

from .config import ConfigError
from .montecarlo import _Engine, _ignore_sigint, run_chunk, sigint_ignored, warm


class WarmUp(WorkerPlugin):
    """Dask worker plugin: warm numba when a worker joins (once per worker process), and on a
    LocalCluster leave Ctrl-C to the parent process."""
    name = "sim_core-montecarlo-warmup"

    def __init__(self, ignore_sigint: bool = False):
        self.ignore_sigint = ignore_sigint

    async def setup(self, worker):
        if self.ignore_sigint:
            _ignore_sigint()
        # in a thread: a cold numba cache compiles for a while, and the worker's event loop
        # must keep answering the scheduler meanwhile
        await asyncio.get_running_loop().run_in_executor(None, warm)


# A LocalCluster shares the study's cores: no statistical profiler sampling the running task's
# Python stack every 10 ms (of no use to a study), and slower event-loop health checks and
# system monitoring (dashboard figures only); measured: idle worker CPU 2.5 % -> 1 % of a core.
LOCAL_CONFIG = {"distributed.worker.profile.enabled": False,
                "distributed.admin.tick.interval": "500ms",
                "distributed.admin.system-monitor.interval": "2s"}

CONNECT_TIMEOUT_S = 20

_SPECS: dict = {}   # token -> StudySpec, in this worker process
_KEEP_SPECS = 16


class StudyPlugin(WorkerPlugin):
    """Dask worker plugin that hands a study's spec to every worker, including one that joins
    (or is restarted) later: tasks then carry only the study's token and their landings. (A
    scattered spec would be a dependency of every task: cancelling a study would cascade.)"""

    def __init__(self, spec):
        self.spec = spec
        self.name = f"sim_core-montecarlo-{spec.token()}"

    def setup(self, worker):
        _SPECS[self.spec.token()] = self.spec
        while len(_SPECS) > _KEEP_SPECS:   # a long-lived worker serves many studies
            _SPECS.pop(next(iter(_SPECS)))
        # no teardown: tasks of an interrupted study may still be running when it unregisters


def run_study_chunk(token: str, indices):
    """A task: the landings ``indices`` of the study ``token`` (its spec from ``StudyPlugin``)."""
    return run_chunk(_SPECS[token], indices)


class DaskEngine(_Engine):
    name = "dask"

    def __init__(self, scheduler: str | None, workers: int | None):
        from distributed import Client, LocalCluster
        self.cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError) as exc:
                raise ConfigError("--scheduler", "scheduler", scheduler, f"cannot connect: {exc}") from None
        else:
            # one single-threaded worker process per core, on loopback only, no dashboard. The
            # workers' own logs are silenced up to CRITICAL: a task's error reaches this process
            # through its future (and is reported there), and after Ctrl-C a worker whose
            # scheduler has gone logs an ERROR with a traceback ("Failed to communicate with
            # scheduler during heartbeat") that says nothing to the user
            with sigint_ignored(), dask.config.set(LOCAL_CONFIG):
                self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                            host="127.0.0.1", dashboard_address=None,
                                            silence_logs=logging.CRITICAL)
            self.client = Client(self.cluster)
        # a LocalCluster's workers leave Ctrl-C to this process; a cluster's are their owners'
        self.client.register_plugin(WarmUp(ignore_sigint=self.cluster is not None))
        self.workers = sum(w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"].values()) or 1
        self.futs: dict = {}
        self.ac = None
        self.plugin = None

    def submit_all(self, spec, chunks):
        from distributed import as_completed
        tok = spec.token()
        self.plugin = StudyPlugin(spec)
        self.client.register_plugin(self.plugin)
        self.futs = {}
        for cid, idx in enumerate(chunks):
            idx = list(idx)
            # one key per task, named by the study and its landings: a re-run of the task after a
            # lost worker is the same key, the same landings, the same part file
            fut = self.client.submit(run_study_chunk, tok, idx, key=f"mc-{tok}-{idx[0]}-{idx[-1]}",
                                     retries=2, pure=False)
            self.futs[fut] = cid
        self.ac = as_completed(list(self.futs))

    def pending(self) -> int:
        return len(self.futs)

    def poll(self, timeout):
        if not self.futs:
            return []
        t_end = time.monotonic() + timeout
        while not self.ac.has_ready() and time.monotonic() < t_end and not self.ac.is_empty():
            time.sleep(0.02)
        out = []
        for f in self.ac.next_batch(block=False) if self.ac.has_ready() else []:
            cid = self.futs.pop(f)
            out.append((cid, f.result()))
            f.release()
        return out

    def cancel(self):
        futs = list(self.futs)
        self.futs = {}
        self.ac = None
        if futs:
            self.client.cancel(futs)   # a round trip: the scheduler has dropped them on return

    def close(self):
        # A LocalCluster's scheduler runs in this process: while it shuts down after an
        # interrupted study it may log (CRITICAL, with a traceback) that it could not tell the
        # departing client about tasks it dropped; that is expected here and not shown.
        quiet = [logging.getLogger(n) for n in ("distributed.scheduler", "distributed.core", "distributed.nanny",
                                                  "distributed.worker", "distributed.batched")]
        levels = [lg.level for lg in quiet]
        try:
            if self.plugin is not None:
                try:
                    self.client.unregister_worker_plugin(self.plugin.name)
                except Exception:  # noqa: BLE001 - a worker gone already; nothing to undo there
                    pass
            if self.cluster is not None:
                for lg in quiet:
                    lg.setLevel(logging.CRITICAL + 1)
            self.client.close(timeout=10)
        finally:
            try:
                if self.cluster is not None:
                    self.cluster.close(timeout=10)
            finally:
                for lg, lv in zip(quiet, levels):
                    lg.setLevel(lv)
