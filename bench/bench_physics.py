"""Speed benchmark of the physics (not a test): prints its figures.

Targets (issues "sim_core", "failures" and 17, "kernel speed"):
- headless single aircraft, 1 kHz RK4: at least 300x real time (physics loop, ``rt_factor`` of
  summary.json), quoted as the median of several runs;
- JSBSim (``global5000`` on the ground, dt 1 ms) in the same process: the ratio of the two
  real-time factors, ours first, at least 10 (issue 17), measured pair by pair (ours, then
  JSBSim, interleaved) so that a busy spell of the shared machine hits both;
- three active failures cost no more than 20 % of the unfailed loop's speed;
- a batch of 1000 aircraft: no more than 2 us per aircraft-step (all cores), and per
  aircraft-step per core at most 0.5 of the single aircraft's step (issue 17), both measured
  in this run on the same state: the batch's process CPU time per aircraft-step over the single
  aircraft's thread CPU time per step (wall-time figures are printed beside them);
- the profile of the single-aircraft step, part by part (``step_profile.py``).

The machine is shared (2 cores): medians and ratios, not single timings.
Run: ``python bench/bench_physics.py [--repeats N] [--no-jsbsim] [--no-profile]``.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

from sim_core.physics.kernel import record_width, run_aircraft, run_batch  # noqa: E402
from sim_core.runner import run_scenario  # noqa: E402
from sim_core.scenario import load_scenario  # noqa: E402
from sim_core.simulation import Simulation  # noqa: E402

SCEN = ROOT / "assets" / "scenarios"


def single_rt(scenario: str, sim_s: float, repeats: int, sets=()) -> list[float]:
    out = []
    for _ in range(repeats):
        scen = load_scenario(SCEN / scenario, [("duration_s", sim_s), *sets])
        with tempfile.TemporaryDirectory() as d:
            out.append(run_scenario(scen, d)["rt_factor"])
    return out


def batch_vs_single(n_aircraft: int, n_steps: int, repeats: int) -> dict:
    """The batch of ``n_aircraft`` copies of one state and that aircraft alone, interleaved:
    medians of the batch's wall and CPU (all threads) per aircraft-step and of the single
    aircraft's wall and thread CPU per step [us], and of their ratios pair by pair."""
    scen = load_scenario(SCEN / "half_thrust.toml")
    sim = Simulation(scen)
    sim.advance(100)  # past the first touchdown event
    k = n_aircraft
    X0 = np.tile(sim.x, (k, 1))
    B = np.tile(sim.B, (k, 1))
    S = np.tile(sim.S, (k, 1, 1))
    P = np.tile(sim.P, (k, 1, 1))
    U = np.tile(sim.U, (k, 1))
    flags = np.tile(sim.flags, (k, 1))
    ns = len(sim.strut_names)
    rec = np.empty((k, 0, record_width(ns)))
    peaks = np.zeros((k, ns, 2))
    out = np.zeros((k, 3), dtype=np.int64)
    step0 = np.full(k, sim.step, dtype=np.int64)
    steps = np.full(k, n_steps, dtype=np.int64)
    nrec0 = np.zeros(k, dtype=np.int64)
    rec1 = np.empty((0, record_width(ns)))
    peaks1 = np.zeros((ns, 2))
    # no event buffer: an aircraft stops at a contact change, as the assertion below requires
    no_events = (np.zeros((k, 0), dtype=np.int64), np.zeros((k, 0, flags.shape[1]), dtype=np.int64),
                 np.zeros((k, 0, X0.shape[1])), np.zeros(k, dtype=np.int64))

    # a lane cost of 0: every aircraft in a block (the planner might run a few alone, and this
    # figure is the block kernel's); on all cores, or on one (the lanes' own cost, without what
    # two busy cores of a shared machine cost each other)
    def batch(n_threads=numba.get_num_threads()):
        X = X0.copy()
        w0, c0 = time.perf_counter(), time.process_time()
        run_batch(X, step0, steps, sim.dt, B, S, P, U, flags, 0, rec, nrec0, peaks, out, *no_events, 0.0,
                  n_threads)
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        assert np.all(out[:, 1] == 0) and np.all(out[:, 0] == n_steps), "batch stopped early"
        return wall / (k * n_steps) * 1e6, cpu / (k * n_steps) * 1e6

    def single():
        x = sim.x.copy()
        w0, c0 = time.perf_counter(), time.thread_time()
        done, _reason, _ = run_aircraft(x, sim.step, 10 * n_steps, sim.dt, sim.B, sim.S, sim.P, sim.U,
                                        sim.flags, 0, rec1, 0, peaks1, 0, 0.0, 0.0)
        wall, cpu = time.perf_counter() - w0, time.thread_time() - c0
        assert done == 10 * n_steps, "single aircraft stopped early"
        return wall / done * 1e6, cpu / done * 1e6

    # compile / warm up
    run_batch(X0.copy(), step0, np.full(k, 10, dtype=np.int64), sim.dt, B, S, P, U, flags, 0, rec, nrec0,
              peaks, out, *no_events, 0.0, numba.get_num_threads())
    single()
    rows = []
    for _ in range(repeats):
        # the single aircraft's 20,000 steps take some 30 ms against the batches' 2 s: it is run
        # three times before the batches and three after, and its median taken, so that one
        # slow moment of the shared machine does not make the pair's ratio (with one single run
        # a pair, two runs of 3 pairs gave single steps of 1.22 and 2.12 us in one hour)
        singles = [single() for _ in range(3)]
        bw, bc = batch()
        _w1, bc1 = batch(1)
        singles += [single() for _ in range(3)]
        sw = statistics.median(w for w, _c in singles)
        sc = statistics.median(c for _w, c in singles)
        rows.append({"batch_wall_us": bw, "batch_cpu_us": bc, "single_wall_us": sw, "single_cpu_us": sc,
                     "ratio_cpu": bc / sc, "ratio_wall_per_core": bw * (os.cpu_count() or 1) / sw,
                     "batch1_cpu_us": bc1, "ratio_cpu_1": bc1 / sc})
    return ({key: statistics.median(r[key] for r in rows) for key in rows[0]}
            | {"n": repeats, "ratio_cpu_min": min(r["ratio_cpu"] for r in rows),
               "ratio_cpu_max": max(r["ratio_cpu"] for r in rows)})


THREE_FAILURES = [
    ("failures", [
        {"strut": "nose", "kind": "shimmy", "severity": 0.05, "frequency_hz": 8.0, "trigger": "init"},
        {"strut": "left", "kind": "oleo_damper", "severity": 0.5, "trigger": "init"},
        {"strut": "right", "kind": "brake_degradation", "severity": 0.5, "trigger": "init"},
    ]),
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--sim-seconds", type=float, default=30.0)
    ap.add_argument("--no-jsbsim", action="store_true")
    ap.add_argument("--no-profile", action="store_true")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]

    single_rt("half_thrust.toml", 2.0, 1)  # warm the numba cache
    js_fn = None
    if not args.no_jsbsim:
        try:
            from jsbsim_reference import jsbsim_rt_factor as js_fn
        except ImportError as exc:
            print(f"  JSBSim: not measured ({exc}); pip install -e '.[bench]'")
    profile = None
    if not args.no_profile:
        from step_profile import profile as step_profile
        sim = Simulation(load_scenario(SCEN / "half_thrust.toml"))
        sim.advance(2000)
        profile = step_profile(sim, repeats=args.repeats)
    ours, failed, js, js_info, pair = [], [], [], {}, []
    for _ in range(args.repeats):   # interleaved: ours, failures, JSBSim
        ours += single_rt("half_thrust.toml", args.sim_seconds, 1)
        failed += single_rt("half_thrust.toml", args.sim_seconds, 1, THREE_FAILURES)
        if js_fn is not None:
            try:
                js_info = js_fn(sim_seconds=20.0, repeats=1, settle_s=2.0)
            except Exception as exc:  # the reference must not hide our own figures
                print(f"  JSBSim: failed ({exc})")
                js_fn = None
            else:
                js.append(js_info["rt_factor_median"])
                pair.append(ours[-1] / js[-1])
    batch = batch_vs_single(1000, 2000, max(3, args.repeats))
    med = statistics.median(ours)
    medf = statistics.median(failed)
    print("landing-gear station physics benchmark (median of runs; 2 shared cores)")
    print(f"  load average {load0:.2f} at start, {os.getloadavg()[0]:.2f} at end, {os.cpu_count()} cores")
    if profile is not None:
        parts, step_ns = profile
        print(f"  profile of the single-aircraft step (thread CPU, median of {args.repeats}), "
              f"{step_ns:.0f} ns per RK4 step with recording:")
        for name, ns in parts.items():
            if not name.startswith("_"):
                print(f"    {name:50s} {ns:7.0f} ns  {100 * ns / step_ns:5.1f} %")
        print(f"    (structure points when the bound does not skip them: "
              f"{parts['_structure points when not skipped']:.0f} ns)")
    print(f"  single aircraft, half-thrust roll, {args.sim_seconds:g} s at 1 kHz RK4, recording 100 Hz:")
    print(f"    rt_factor median {med:8.1f} x   (min {min(ours):.1f}, max {max(ours):.1f}; target >= 300)"
          f"   {'OK' if med >= 300 else 'BELOW TARGET'}")
    print(f"  same with 3 active failures (nose shimmy, left damper, right brake):")
    print(f"    rt_factor median {medf:8.1f} x   cost {100 * (1 - medf / med):5.1f} % of the unfailed speed"
          f" (target <= 20 %)   {'OK' if medf >= 0.8 * med else 'ABOVE TARGET'}")
    print(f"  batch of 1000 aircraft x 2000 steps (all cores) against one aircraft, same state, "
          f"interleaved (median of {batch['n']}):")
    print(f"    batch {batch['batch_wall_us']:6.3f} us wall per aircraft-step (target <= 2)   "
          f"{'OK' if batch['batch_wall_us'] <= 2.0 else 'ABOVE TARGET'}; "
          f"{batch['batch_cpu_us']:.3f} us CPU per aircraft-step")
    print(f"    single aircraft {batch['single_wall_us']:.3f} us wall, {batch['single_cpu_us']:.3f} us CPU per step")
    print(f"    per aircraft-step per core / single step: {batch['ratio_cpu']:.2f} (CPU; pairs "
          f"{batch['ratio_cpu_min']:.2f}-{batch['ratio_cpu_max']:.2f}), "
          f"{batch['ratio_wall_per_core']:.2f} (wall x cores)   (target <= 0.5)   "
          f"{'OK' if batch['ratio_cpu'] <= 0.5 else 'ABOVE TARGET'}")
    print(f"    the same batch on one core: {batch['batch1_cpu_us']:.3f} us CPU per aircraft-step, "
          f"{batch['ratio_cpu_1']:.2f} of the single step (the lanes' own cost)")
    if js:
        jmed = statistics.median(js)
        ratio = statistics.median(pair)
        print(f"  JSBSim {js_info.get('jsbsim_version', '?')} {js_info['aircraft']} on the ground, dt 1 ms:")
        print(f"    rt_factor median {jmed:8.1f} x   ratio ours / JSBSim = {ratio:.2f} (median of "
              f"{len(pair)} interleaved pairs; min {min(pair):.2f}, max {max(pair):.2f}; target >= 10)   "
              f"{'OK' if ratio >= 10 else 'BELOW TARGET'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
