"""Speed of the oleo-pneumatic strut model against the linear one (issue 14; not a test).

Target: the oleo-pneumatic aircraft (``assets/aircraft/bizjet_oleo.toml``) runs within 20 % of
the linear one's speed (``bizjet``). Both run the same scenario (the half-thrust ground roll of
``bench_physics.py``: all three struts compressed, so the gas spring's ``pow`` is evaluated at
every derivative) in the same process, interleaved pair by pair so that a busy spell of the
shared machine hits both; medians of the physics ``rt_factor`` (summary.json) and of the pairwise
ratios, and the thread CPU time of each run beside them. Then the kernel alone: thread CPU time
per RK4 step of ``run_aircraft`` from the same rolling state (no recording, no Python between
steps), interleaved pair by pair, the least noisy figure on a busy machine.

Run: ``python bench/bench_oleo.py [--repeats N] [--sim-seconds S]``.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from sim_core.physics.kernel import record_width, run_aircraft  # noqa: E402
from sim_core.runner import run_scenario  # noqa: E402
from sim_core.scenario import load_scenario  # noqa: E402
from sim_core.simulation import Simulation  # noqa: E402

SCEN = ROOT / "assets" / "scenarios"


def one(aircraft: str, sim_s: float, scenario: str) -> tuple[float, float]:
    """(rt_factor, thread CPU seconds of the whole run) of one run."""
    scen = load_scenario(SCEN / scenario, [("duration_s", sim_s), ("aircraft", aircraft)])
    with tempfile.TemporaryDirectory() as d:
        c0 = time.thread_time()
        rt = run_scenario(scen, d)["rt_factor"]
        return rt, time.thread_time() - c0


def kernel_timer(aircraft: str, scenario: str, n_steps: int):
    """A function timing ``n_steps`` kernel steps of ``aircraft`` from a rolling state: thread CPU
    ns per step."""
    sim = Simulation(load_scenario(SCEN / scenario, [("aircraft", aircraft), ("duration_s", 60.0)]))
    sim.advance(3000)   # rolling, all struts compressed, past the settling events
    ns = len(sim.strut_names)
    rec = np.empty((0, record_width(ns)))
    peaks = np.zeros((ns, 2))

    def run() -> float:
        x = sim.x.copy()
        c0 = time.thread_time()
        done, _reason, _ = run_aircraft(x, sim.step, n_steps, sim.dt, sim.B, sim.S, sim.P, sim.U, sim.flags, 0,
                                        rec, 0, peaks, 0, 0.0, 0.0)
        cpu = time.thread_time() - c0
        assert done == n_steps, f"{aircraft} stopped early"
        return cpu / done * 1e9
    run()
    return run


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--sim-seconds", type=float, default=30.0)
    ap.add_argument("--scenario", default="half_thrust.toml")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    for ac in ("bizjet", "bizjet_oleo"):   # warm the numba cache and the imports
        one(ac, 1.0, args.scenario)
    lin, oleo, ratios, cpu_lin, cpu_oleo = [], [], [], [], []
    for _ in range(args.repeats):
        rl, cl = one("bizjet", args.sim_seconds, args.scenario)
        ro, co = one("bizjet_oleo", args.sim_seconds, args.scenario)
        lin.append(rl)
        oleo.append(ro)
        cpu_lin.append(cl)
        cpu_oleo.append(co)
        ratios.append(ro / rl)
    t_lin = kernel_timer("bizjet", args.scenario, 20000)
    t_oleo = kernel_timer("bizjet_oleo", args.scenario, 20000)
    k_lin, k_oleo, k_ratio = [], [], []
    for _ in range(3 * args.repeats):
        a, b = t_lin(), t_oleo()
        k_lin.append(a)
        k_oleo.append(b)
        k_ratio.append(a / b)
    ml, mo, mr = statistics.median(lin), statistics.median(oleo), statistics.median(ratios)
    print(f"oleo-pneumatic against linear struts, {args.scenario}, {args.sim_seconds:g} s at 1 kHz RK4, "
          f"{args.repeats} interleaved pairs (medians; 2 shared cores)")
    print(f"  load average {load0:.2f} at start, {os.getloadavg()[0]:.2f} at end")
    print(f"  linear bizjet        rt_factor median {ml:8.1f} x   (min {min(lin):.1f}, max {max(lin):.1f})"
          f"   thread CPU {statistics.median(cpu_lin):.3f} s per run")
    print(f"  oleo-pneumatic       rt_factor median {mo:8.1f} x   (min {min(oleo):.1f}, max {max(oleo):.1f})"
          f"   thread CPU {statistics.median(cpu_oleo):.3f} s per run")
    print(f"  speed oleo / linear: {mo / ml:.3f} (ratio of medians), {mr:.3f} (median of pairwise ratios); "
          f"CPU time ratio {statistics.median(cpu_oleo) / statistics.median(cpu_lin):.3f}   "
          f"(target >= 0.8)   {'OK' if mr >= 0.8 else 'BELOW TARGET'}")
    kr = statistics.median(k_ratio)
    print(f"  kernel alone, thread CPU per RK4 step ({3 * args.repeats} interleaved pairs of 20000 steps): "
          f"linear {statistics.median(k_lin):.0f} ns, oleo-pneumatic {statistics.median(k_oleo):.0f} ns; "
          f"speed oleo / linear {kr:.3f} (median of pairwise ratios)   {'OK' if kr >= 0.8 else 'BELOW TARGET'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
