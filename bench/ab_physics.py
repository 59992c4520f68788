"""Two or more versions of the physics, side by side in one process (not a test): prints their
figures.

The shared machine's speed moves by 2-4x from minute to minute (another tenant on the same
cores), so alternating processes of two trees resolves little better than 10 %. This script
copies each tree's ``sim_core/physics/`` (a package with relative imports only) under a name of
its own (``phys_<hash of its sources>``, in the temporary folder's ``ab_physics/``), imports
them all in this process and times them in turn, repeat after repeat, on the same states:
the single-aircraft step (``run_aircraft``, recording at 100 Hz, thread CPU time) and a batch
lane (``run_batch`` of 96 copies of the state on one thread, thread CPU time per
aircraft-step). Each figure's ratio to the first tree is the median of the
ratios repeat by repeat, so a slow spell hits both sides of a ratio. Finally it prints the
largest relative difference of each tree's state from the first's after the same steps.

The states come from this checkout's ``sim_core`` (a Simulation advanced 2 s), so the trees must
share its state and parameter layout (``layout.py``).

    python bench/ab_physics.py OLD_TREE NEW_TREE [...] [--repeats 11] [--scenario rest.toml] [--processes 5]

One process's ratios carry that process's luck: where its arrays and compiled code fell in
memory, and the machine's speed while it ran. On 25 Dec 2026 (an AMD EPYC with AVX-512) eleven
processes of the same two trees gave single-step ratios from x0.92 to x1.05 (median x0.998)
where the first had said x0.916 (docs/speed.md, twenty-second round). ``--processes N`` runs N
processes one after another and prints each one's ratios and their median: quote that.

e.g. ``git archive <commit> | tar -x -C /tmp/old`` and ``python bench/ab_physics.py /tmp/old .``.
"""
from __future__ import annotations

import argparse
import hashlib
import importlib
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sim_core.scenario import load_scenario  # noqa: E402
from sim_core.simulation import Simulation  # noqa: E402

N_SINGLE = 4000     # steps per single-aircraft timing
N_LANES = 96        # aircraft in the batch (three blocks of 32)
N_BATCH = 1000      # steps per batch timing


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="+", type=Path, help="project trees (each with sim_core/physics/)")
    ap.add_argument("--repeats", type=int, default=11)
    ap.add_argument("--scenario", default="half_thrust.toml", help="of assets/scenarios (default %(default)s)")
    ap.add_argument("--processes", type=int, default=1,
                    help="fresh processes, one after another, each timing every tree (default %(default)s)")
    args = ap.parse_args(argv)
    if len(args.trees) < 2:
        ap.error("give at least two trees")
    if args.processes < 1 or args.repeats < 1:
        ap.error(f"--processes and --repeats must be at least 1 (got {args.processes}, {args.repeats})")
    if args.processes > 1:
        return several(args)
    # each version under a name from its sources' hash, in a lasting folder: a second run of the
    # same sources finds its compiled code in numba's cache (one entry per version, not per run)
    base = Path(tempfile.gettempdir()) / "ab_physics"
    names = []
    for tree in args.trees:
        src = tree / "sim_core" / "physics"
        if not (src / "kernel.py").is_file():
            ap.error(f"{tree}: no sim_core/physics/kernel.py")
        digest = hashlib.sha1()
        for f in sorted(src.glob("*.py")):
            digest.update(f.name.encode() + b"\0" + f.read_bytes())
        name = f"phys_{digest.hexdigest()[:12]}"
        if not (base / name / "kernel.py").is_file():
            shutil.copytree(src, base / name, ignore=shutil.ignore_patterns("__pycache__"), dirs_exist_ok=True)
        names.append(name)
    sys.path.insert(0, str(base))
    kernels = [importlib.import_module(f"{name}.kernel") for name in names]
    return run(kernels, args)


def several(args) -> int:
    """``args.processes`` processes of this script in turn (one process each): their lines, then
    each tree's median over the processes of the single-step and batch-lane ratios."""
    import subprocess
    cmd = [sys.executable, __file__, *map(str, args.trees), "--repeats", str(args.repeats), "--scenario",
           args.scenario]
    ratios: list[list[tuple[float, float]]] = [[] for _ in args.trees]
    for p in range(args.processes):
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            print(r.stdout + r.stderr, file=sys.stderr)
            return r.returncode
        for line in r.stdout.splitlines():
            if line.startswith("{"):
                for i, (rs, rb) in enumerate(json.loads(line)["ratios"]):
                    ratios[i].append((rs, rb))
            elif line.startswith("  "):
                print(f"process {p + 1}: {line.strip()}", flush=True)
    print(f"{args.scenario}, {args.processes} processes of {args.repeats} repeats; each tree's ratios to the "
          f"first, median over the processes (min-max):")
    for tree, rows in zip(args.trees, ratios):
        rs, rb = [r[0] for r in rows], [r[1] for r in rows]
        print(f"  {str(tree):30s} single step x{statistics.median(rs):.3f} ({min(rs):.3f}-{max(rs):.3f})   "
              f"batch lane x{statistics.median(rb):.3f} ({min(rb):.3f}-{max(rb):.3f})")
    return 0


def run(kernels, args) -> int:
    sim = Simulation(load_scenario(ROOT / "assets" / "scenarios" / args.scenario))
    sim.advance(2000)
    ns = len(sim.strut_names)
    k = N_LANES
    X0 = np.tile(sim.x, (k, 1))
    B, S, P = np.tile(sim.B, (k, 1)), np.tile(sim.S, (k, 1, 1)), np.tile(sim.P, (k, 1, 1))
    U, flags = np.tile(sim.U, (k, 1)), np.tile(sim.flags, (k, 1))
    out = np.zeros((k, 3), dtype=np.int64)
    step0 = np.full(k, sim.step, dtype=np.int64)
    steps = np.full(k, N_BATCH, dtype=np.int64)
    nrec0 = np.zeros(k, dtype=np.int64)
    no_events = (np.zeros((k, 0), dtype=np.int64), np.zeros((k, 0, flags.shape[1]), dtype=np.int64),
                 np.zeros((k, 0, X0.shape[1])), np.zeros(k, dtype=np.int64))

    def single(m):
        rec = np.empty((N_SINGLE // 10 + 2, m.record_width(ns)))
        x = sim.x.copy()
        t0 = time.thread_time()
        done, reason, _ = m.run_aircraft(x, sim.step, N_SINGLE, sim.dt, sim.B, sim.S, sim.P, sim.U, sim.flags,
                                         10, rec, 0, np.zeros((ns, 2)), 0, 0.0, 0.0)
        assert done == N_SINGLE, f"the single aircraft stopped ({reason})"
        return (time.thread_time() - t0) / N_SINGLE * 1e9, x

    def batch(m):
        rec = np.empty((k, 0, m.record_width(ns)))
        X = X0.copy()
        t0 = time.thread_time()
        m.run_batch(X, step0, steps, sim.dt, B, S, P, U, flags, 0, rec, nrec0, np.zeros((k, ns, 2)), out,
                    *no_events, 0.0, 1)
        assert np.all(out[:, 0] == N_BATCH), "the batch stopped early"
        return (time.thread_time() - t0) / (k * N_BATCH) * 1e9

    print(f"compiling {len(kernels)} versions of the physics (minutes on a cold cache) ...", flush=True)
    for m in kernels:
        single(m)
        batch(m)
    t_single = [[] for _ in kernels]
    t_batch = [[] for _ in kernels]
    for _ in range(args.repeats):
        for i, m in enumerate(kernels):
            t_single[i].append(single(m)[0])
            t_batch[i].append(batch(m))
    print(f"{args.scenario}, {args.repeats} repeats in turn, thread CPU time; ratios to the first tree "
          f"(median of the repeats' ratios)")
    x_ref = single(kernels[0])[1]
    ratios = []
    for i, tree in enumerate(args.trees):
        rs = statistics.median(a / b for a, b in zip(t_single[i], t_single[0]))
        rb = statistics.median(a / b for a, b in zip(t_batch[i], t_batch[0]))
        x = single(kernels[i])[1]
        diff = np.max(np.abs(x - x_ref) / np.maximum(np.abs(x_ref), 1e-300))
        print(f"  {str(tree):30s} single step {statistics.median(t_single[i]):6.0f} ns (min "
              f"{min(t_single[i]):.0f}) x{rs:.3f}   batch lane {statistics.median(t_batch[i]):5.0f} ns "
              f"(min {min(t_batch[i]):.0f}) x{rb:.3f}   state vs first: {diff:.1e} relative")
        ratios.append((rs, rb))
    print(json.dumps({"ratios": ratios}))   # (read by --processes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
