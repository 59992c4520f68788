"""Speed benchmark of parameter sweeps (not a test): prints its figures.

Target (issue "Landing System Design aide", the sweep): a 100-variant sweep of a 15 s drop test
at 1 kHz -- ``assets/scenarios/rest.toml`` released with the wheels 0.3 m up and sinking at
1.5 m/s, the two mains' oleo spring scaled together by 100 factors from 0.5 to 1.5 -- completes
in under 5 s on this 2-core machine, and costs no more per variant than one headless run of the
same scenario (``run_scenario``, in process; the CLI's wall time, interpreter start included,
is printed too).

Issue 17: the same sweep with ``metrics_only`` (``--metrics-only``: metrics.csv and sweep.json,
no per-variant files) takes at most 0.3 of the wall time of the same 100 variants' physics run one
aircraft at a time (the sum of ``physics_wall_s`` of each variant run alone, in this process,
recording as the runner does); measured pair by pair, interleaved.

The metrics-only sweep is also run with its kernel on one core (``numba.set_num_threads(1)``)
in each repeat: the kernel's time on one core over its time on all cores is printed, as a reading
of how much of the second core the sweep had (the shared machine's second core is at times
slower than the first, and the ratio above carries that). ``bench_cores.py`` tells the two
causes of a low speed-up apart on the same work: the host's second core, or something the
kernel's two threads share in this process (docs/speed.md, twentieth round: two threads took
what two processes took, 0.99-1.02 of it).

Every item that writes files (the full sweep, the single run, the CLI run) is followed, outside
its timing, by ``os.sync()``: the file system's work on what it wrote and deleted otherwise goes on
in the background into the next item. Measured (docs/speed.md, seventeenth round): the
metrics-only sweep's kernel right after a full sweep took 1.05-1.12x its time after another
metrics-only sweep (medians of 8 pairs, in three runs); after a sync (some 5 ms) or a 2 s pause,
0.99-1.00x.

The machine is shared: every figure is the median over the repeats, printed with the load
average; the process CPU time (all threads) is less sensitive to other people's work than the
wall time and is printed next to it.
Run: ``python bench/bench_sweep.py [--repeats N] [--variants N] [--no-cli]``.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sim_core.recorder import MemoryRecorder  # noqa: E402
from sim_core.runner import run_scenario  # noqa: E402
from sim_core.scenario import load_scenario  # noqa: E402
from sim_core.simulation import Simulation  # noqa: E402
from sim_core.sweep import make_variants, run_sweep  # noqa: E402

SCENARIO = ROOT / "assets" / "scenarios" / "rest.toml"
DROP = [("initial.wheel_height_m", 0.3), ("initial.sink_rate_mps", 1.5)]
MAINS_K = ["aircraft.gear.left.k_oleo_N_per_m", "aircraft.gear.right.k_oleo_N_per_m"]
TARGET_TOTAL_S = 5.0
TARGET_METRICS_ONLY_RATIO = 0.3
# where a sweep's wall time goes (sweep.json): loading and validating the variants, building the
# Simulations and output folders, the kernel, turning kernel rows into telemetry tables (and
# handling the stops), formatting and appending telemetry.csv, closing rows and summaries
PARTS = ("load_s", "setup_s", "kernel_wall_s", "record_s", "telemetry_write_s", "finish_s")


def factors_of(n_variants: int) -> list[float]:
    return [float(f) for f in np.linspace(0.5, 1.5, n_variants)]


def one_sweep(n_variants: int, metrics_only: bool = False) -> dict:
    factors = factors_of(n_variants)
    with tempfile.TemporaryDirectory() as d:
        cpu0, t0 = time.process_time(), time.perf_counter()
        run_sweep(SCENARIO, MAINS_K, factors, d, sets=DROP, metrics_only=metrics_only)
        wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        info = json.loads((Path(d) / "sweep.json").read_text())
    parts = {k: info[k] for k in PARTS}
    return {"wall_s": wall, "cpu_s": cpu, "relaunches": info["relaunches"], **parts,
            "outputs_s": wall - sum(parts.values())}


def singles_physics(n_variants: int) -> float:
    """The physics (``physics_wall_s``) of the sweep's variants run one aircraft at a time, as
    the headless runner runs them (one-second chunks, rows recorded), summed [s]."""
    with tempfile.TemporaryDirectory() as d:
        variants = make_variants(SCENARIO, MAINS_K, factors_of(n_variants), d, DROP)
    total = 0.0
    for v in variants:
        scen = v.scenario
        sim = Simulation(scen)
        rec = MemoryRecorder(sim.strut_names, scen.environment.runway_elevation_m, scen.record_every)
        chunk = max(1, int(round(1.0 / scen.dt_s)))
        while sim.step < scen.steps and sim.stopped_reason is None:
            sim.advance(min(chunk, scen.steps - sim.step), rec)
        total += sim.physics_wall_s
    return total


def one_run() -> dict:
    scen = load_scenario(SCENARIO, DROP)
    with tempfile.TemporaryDirectory() as d:
        cpu0, t0 = time.process_time(), time.perf_counter()
        s = run_scenario(scen, d)
        return {"wall_s": time.perf_counter() - t0, "cpu_s": time.process_time() - cpu0,
                "physics_s": s["physics_wall_s"]}


def one_cli_run() -> float:
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "sim_core", "run", str(SCENARIO), "--out", d, "--quiet",
                        *[a for k, v in DROP for a in ("--set", f"{k}={v}")]], cwd=ROOT, check=True)
        return time.perf_counter() - t0


def settle() -> None:
    """The file system's pending work on what the last item wrote and deleted, done now, outside
    any timing (module docstring)."""
    os.sync()


def med(rows: list[dict], key: str) -> float:
    return statistics.median(r[key] for r in rows)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--variants", type=int, default=100)
    ap.add_argument("--no-cli", action="store_true", help="skip the CLI single-run timing")
    args = ap.parse_args()
    n = args.variants
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    one_sweep(2)   # warm up: numba caches, file system
    one_sweep(n, metrics_only=True)   # all n: a small batch does not load the sliced blocks' code
    one_run()
    singles_physics(2)
    settle()
    sweeps, runs, clis, monly, singles, one_core = [], [], [], [], [], []
    for _ in range(args.repeats):   # interleaved, so a busy spell hits all alike
        sweeps.append(one_sweep(n))
        settle()
        monly.append(one_sweep(n, metrics_only=True))
        singles.append(singles_physics(n))
        threads = numba.get_num_threads()
        numba.set_num_threads(1)
        try:
            one_core.append(one_sweep(n, metrics_only=True)["kernel_wall_s"])
        finally:
            numba.set_num_threads(threads)
        runs.append(one_run())
        settle()
        if not args.no_cli:
            clis.append(one_cli_run())
            settle()
    total = med(sweeps, "wall_s")
    per_variant = total / n
    single = med(runs, "wall_s")
    print(f"load average at end:   {os.getloadavg()[0]:.2f}")
    print(f"sweep of {n} variants x 15 s at 1 kHz, median of {args.repeats}:")
    each = ", ".join(f"{r['wall_s']:.2f}" for r in sweeps)
    print(f"  total        {total:6.2f} s wall (runs: {each}), "
          f"{med(sweeps, 'cpu_s'):.2f} s CPU")
    print(f"  of which     " + ", ".join(f"{k[:-2]} {med(sweeps, k):.2f}" for k in (*PARTS, "outputs_s"))
          + f" s ({sweeps[0]['relaunches']} kernel launches)")
    print(f"  per variant  {1000 * per_variant:6.1f} ms wall, {1000 * med(sweeps, 'cpu_s') / n:.1f} ms CPU")
    print(f"single run_scenario of the same scenario: {1000 * single:.1f} ms wall, "
          f"{1000 * med(runs, 'cpu_s'):.1f} ms CPU (physics {1000 * med(runs, 'physics_s'):.1f} ms)")
    if clis:
        print(f"single `python -m sim_core run` (interpreter start included): {statistics.median(clis):.2f} s wall")
    print(f"ratio per-variant / single run: {per_variant / single:.2f} (wall), "
          f"{med(sweeps, 'cpu_s') / n / med(runs, 'cpu_s'):.2f} (CPU)")
    mo_ratios = [m["wall_s"] / p for m, p in zip(monly, singles)]
    mo_ratio = statistics.median(mo_ratios)
    print(f"metrics-only sweep of the same {n} variants: {med(monly, 'wall_s'):.2f} s wall "
          f"({med(monly, 'cpu_s'):.2f} s CPU); of which "
          + ", ".join(f"{k[:-2]} {med(monly, k):.2f}" for k in (*PARTS, "outputs_s")) + " s")
    print(f"the same {n} variants' physics one aircraft at a time: {statistics.median(singles):.2f} s "
          f"(sum of physics_wall_s)")
    print(f"ratio metrics-only sweep wall / single-aircraft physics: {mo_ratio:.2f} "
          f"(median of {len(mo_ratios)} interleaved pairs; min {min(mo_ratios):.2f}, max {max(mo_ratios):.2f}; "
          f"target <= {TARGET_METRICS_ONLY_RATIO:g})")
    speedups = [c / m["kernel_wall_s"] for c, m in zip(one_core, monly)]
    print(f"its kernel on one core / on all {numba.get_num_threads()}: {statistics.median(speedups):.2f} "
          f"(median of {len(speedups)}; min {min(speedups):.2f}, max {max(speedups):.2f})")
    ok_total = total < TARGET_TOTAL_S
    ok_ratio = per_variant <= single
    ok_mo = mo_ratio <= TARGET_METRICS_ONLY_RATIO
    print(f"target total < {TARGET_TOTAL_S:g} s: {'met' if ok_total else 'MISSED'}; "
          f"per variant <= single run: {'met' if ok_ratio else 'MISSED'}; "
          f"metrics-only <= {TARGET_METRICS_ONLY_RATIO:g} of the physics: {'met' if ok_mo else 'MISSED'}")
    return 0 if ok_total and ok_ratio and ok_mo else 1


if __name__ == "__main__":
    sys.exit(main())
