"""Whether the batch kernel's threads in one process use the two cores as well as two processes do
(not a test): prints its figures.

``bench_sweep.py`` prints the metrics-only sweep's kernel on one core over its time on both
(1.15-1.96 from one repeat to the next on this shared machine). That figure mixes two causes: the
host giving the second vCPU to another tenant, and anything in the process that two threads
share (the GIL between slices, cache lines written by both, the allocator). This separates them
on the sweep's own work: the first launch of the 100-variant metrics-only drop-test sweep
(``bench_sweep.py``'s), its blocks as ``kernel.plan_batch`` makes them for two cores (two
balanced halves, 52 and 48 lanes for 100 variants; the sweep itself slices the one-core plan's
wider blocks, ``sliced.slice_blocks``), the halves advanced ``--steps`` steps by
``kernel._batch_block``, each on its own copy of the arrays. Each repeat times, in turn:

- **alone**: one half in one thread, nothing else running;
- **two threads**: both halves at once, one thread each, in this process;
- **two processes**: both halves at once, one in each of two worker processes (started once,
  each with the same arrays).

The figure is each half's thread CPU time per lane-step (a core slowed by another tenant shows
as CPU time: this guest's kernel reports next to no steal time). Before timing, the workers'
states after their half are checked against this process's (the same work). If two threads
take longer than two processes, the process costs the threads something; if both take longer
than one alone, the host's second core is not free. Paired ratios are medians over the
repeats, taken in the same seconds.

    .venv/bin/python bench/bench_cores.py [--repeats 12] [--steps 2000] [--variants 100]
"""
from __future__ import annotations

import argparse
import hashlib
import multiprocessing as mp
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))


def launch_arrays(n_variants: int = 100) -> list:
    """The arguments of the first kernel launch of the metrics-only sweep of ``bench_sweep``."""
    import bench.bench_sweep as bs
    from sim_core import sliced, sweep
    captured: list = []
    real = sliced.run_batch_sliced

    def capture(*args, **kw):   # (the keywords, the metrics' pass over the rows, are not kept)
        if not captured:
            captured.extend(a.copy() if isinstance(a, np.ndarray) else a for a in args)
        return real(*args, **kw)

    sweep.run_batch_sliced = capture
    try:
        with tempfile.TemporaryDirectory() as d:
            sweep.run_sweep(bs.SCENARIO, bs.MAINS_K, bs.factors_of(n_variants), d, sets=bs.DROP,
                            metrics_only=True)
    finally:
        sweep.run_batch_sliced = real
    return captured


class Work:
    """The two halves of the launch's blocks, ``steps`` steps each, on private copies."""

    def __init__(self, steps: int, n_variants: int = 100):
        from sim_core.physics.kernel import BLOCK_LANE_COST, plan_batch
        self.args = launch_arrays(n_variants)
        n_steps = self.args[2]
        todo = np.flatnonzero(n_steps > 0)
        n_blocks, first, _order, _start = plan_batch(n_steps[todo], 2, BLOCK_LANE_COST)
        if n_blocks < 2 or first[n_blocks] != todo.size:
            raise SystemExit(f"{n_variants} variants do not make two or more blocks on two cores "
                             "(kernel.plan_batch runs some alone): give more")
        blocks = [todo[first[b]:first[b + 1]] for b in range(n_blocks)]
        self.halves = [blocks[0::2], blocks[1::2]]
        self.lanes = [sum(len(b) for b in h) for h in self.halves]
        self.steps = steps

    def copy(self) -> list:
        return [a.copy() if isinstance(a, np.ndarray) else a for a in self.args]

    def digest(self, i: int, args: list) -> str:
        """The states of half ``i``'s aircraft in ``args``, as a hash: the same work gives the same."""
        lanes = np.concatenate(self.halves[i])
        return hashlib.sha1(np.ascontiguousarray(args[0][lanes]).tobytes()).hexdigest()

    def half(self, i: int, args: list | None = None) -> float:
        """Thread CPU time of half ``i`` on ``args`` (a fresh copy if None) per lane-step [s]."""
        from sim_core.physics.kernel import _batch_block
        (X, step0, _n, dt, B, S, P, U, flags, every, rec, _nr0, peaks, out, ev_step, ev_flags, ev_x, n_ev,
         _cost, _threads) = args if args is not None else self.copy()
        n = X.shape[0]
        c0 = time.thread_time()
        for w in self.halves[i]:
            this = np.zeros(n, dtype=np.int64)
            this[w] = self.steps
            _batch_block(X, step0, this, dt, B, S, P, U, flags, every, rec, np.zeros(n, dtype=np.int64), peaks,
                         np.zeros_like(out), w, ev_step, ev_flags, ev_x, n_ev)
        return (time.thread_time() - c0) / (self.lanes[i] * self.steps)


def _worker(conn, i: int, steps: int, n_variants: int) -> None:
    work = Work(steps, n_variants)
    args = work.copy()
    work.half(i, args)   # loaded and warm
    conn.send(work.digest(i, args))
    while conn.recv() is not None:
        args = work.copy()
        conn.send(work.half(i, args))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=12)
    ap.add_argument("--steps", type=int, default=2000, help="steps of each block per half (default %(default)s)")
    ap.add_argument("--variants", type=int, default=100, help="variants of the sweep (default %(default)s)")
    args = ap.parse_args(argv)
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    work = Work(args.steps, args.variants)
    ctx = mp.get_context("spawn")
    pipes, procs = [], []
    for i in range(2):
        parent, child = ctx.Pipe()
        p = ctx.Process(target=_worker, args=(child, i, args.steps, args.variants), daemon=True)
        p.start()
        pipes.append(parent)
        procs.append(p)
    # the workers' states after one run of their half, against this process's: the same work
    digests = [c.recv() for c in pipes]
    for i in range(2):
        a = work.copy()
        work.half(i, a)
        if work.digest(i, a) != digests[i]:
            raise SystemExit(f"half {i}: a worker process's states differ from this process's")

    def alone() -> float:
        a = work.copy()
        out = [0.0]
        t = threading.Thread(target=lambda: out.__setitem__(0, work.half(0, a)))
        t.start()
        t.join()
        return out[0]

    def two_threads() -> float:
        copies = [work.copy(), work.copy()]
        out = [0.0, 0.0]
        ts = [threading.Thread(target=lambda i=i: out.__setitem__(i, work.half(i, copies[i]))) for i in range(2)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        return statistics.mean(out)

    def two_processes() -> float:
        for c in pipes:
            c.send(1)
        return statistics.mean(c.recv() for c in pipes)

    alone(), two_threads(), two_processes()   # warm
    res: dict[str, list[float]] = {"alone": [], "two threads": [], "two processes": []}
    for _ in range(args.repeats):   # interleaved, so a busy spell hits all three alike
        res["alone"].append(alone())
        res["two threads"].append(two_threads())
        res["two processes"].append(two_processes())
    for c in pipes:
        c.send(None)
    for p in procs:
        p.join(timeout=10)
    print(f"load average at end:   {os.getloadavg()[0]:.2f}")
    print(f"the sweep's first launch, its blocks in two halves of {work.lanes[0]} and {work.lanes[1]} lanes, "
          f"{args.steps} steps; thread CPU per lane-step, median of {args.repeats} (alone: the first half; "
          f"at once: the mean of both halves):")
    for k, v in res.items():
        print(f"  {k:14s} {1e9 * statistics.median(v):6.0f} ns (min {1e9 * min(v):.0f}, max {1e9 * max(v):.0f})")

    def paired(a: str, b: str) -> str:
        r = [x / y for x, y in zip(res[a], res[b])]
        return f"{statistics.median(r):.3f} (min {min(r):.3f}, max {max(r):.3f})"

    print(f"two threads / two processes: {paired('two threads', 'two processes')}")
    print(f"two threads / alone:         {paired('two threads', 'alone')}")
    print(f"two processes / alone:       {paired('two processes', 'alone')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
