"""Cold compile time of the physics kernels (not a test): prints its figures.

On a fresh install numba's cache is empty, and the first run of anything compiles the kernels:
the station's first start, the first headless run, every CI run (the test suite compiles them
more than once: some tests use a cache of their own). This benchmark runs each stage in a fresh
process with an empty cache of its own and prints, per stage, the wall time, the process's peak
memory, and numba's own account of each compiled function (``compiler_lock``: the whole
compilation; ``llvm_lock``: the part spent in LLVM; the rest is numba's front end: typing and
inlining):

- ``single``: a Simulation of rest.toml and one step (``kernel.diagnostics`` and
  ``kernel.run_aircraft``, with the derivative ``eval_lane_at`` and its struts);
- ``batch``: the same plus ``kernel.run_batch`` on eight aircraft (the block kernel of sweeps and
  Monte Carlo studies).

Issue 17 (docs/speed.md): after its tenth round (the tricycle's three struts unrolled, inlined
into the derivative) ``single`` took 902 s and 3.8 GB here; after the eleventh (the struts and
the derivative compiled functions of their own) 93-124 s and 0.46 GB. The machine is shared and its speed varies: compare stages of one
run, or the two trees in turn (``--tree``), not figures from different days.

    python bench/compile_time.py [--stages single,batch] [--repeats 1] [--tree DIR ...]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# run in the child: argv[1] the tree, argv[2] the stage; prints one JSON line
_CHILD = r"""
import json, resource, sys, time
sys.path.insert(0, sys.argv[1])
stage = sys.argv[2]
t0 = time.perf_counter()
import numpy as np
from sim_core.physics import gear, kernel
from sim_core.scenario import load_scenario
from sim_core.simulation import Simulation
t_import = time.perf_counter() - t0
sim = Simulation(load_scenario(sys.argv[1] + "/assets/scenarios/rest.toml"))
sim.advance(1)
t_single = time.perf_counter() - t0 - t_import
t_batch = None
if stage == "batch":
    t1 = time.perf_counter()
    k = 8
    X = np.tile(sim.x, (k, 1))
    B, S, P, U = np.tile(sim.B, (k, 1)), np.tile(sim.S, (k, 1, 1)), np.tile(sim.P, (k, 1, 1)), np.tile(sim.U, (k, 1))
    flags = np.tile(sim.flags, (k, 1))
    ns = S.shape[1]
    i64 = lambda *shape: np.zeros(shape, dtype=np.int64)
    kernel.run_batch(X, np.full(k, sim.step, dtype=np.int64), np.full(k, 5, dtype=np.int64), sim.dt, B, S, P, U,
                     flags, 0, np.empty((k, 0, kernel.record_width(ns))), i64(k), np.zeros((k, ns, 2)), i64(k, 3),
                     i64(k, 0), i64(k, 0, flags.shape[1]), np.zeros((k, 0, X.shape[1])), i64(k), 0.0, 1)
    t_batch = time.perf_counter() - t1
funcs = {}
for mod in (kernel, gear):
    for name in dir(mod):
        d = getattr(mod, name)
        if hasattr(d, "signatures") and hasattr(d, "get_metadata"):
            for sig in d.signatures:
                tm = d.get_metadata(sig).get("timers", {})
                if tm.get("compiler_lock"):
                    label = name + ("" if len(d.signatures) == 1 else "[" + str(sig[-1]) + "]")
                    funcs[label] = [round(tm["compiler_lock"], 1), round(tm.get("llvm_lock", 0.0), 1)]
print(json.dumps({"import_s": t_import, "single_s": t_single, "batch_s": t_batch,
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "funcs": funcs}))
"""


def run_stage(tree: Path, stage: str) -> dict:
    """One stage in a fresh process with an empty numba cache of its own."""
    with tempfile.TemporaryDirectory(prefix="compile_time_") as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(d) / "numba"), XDG_CACHE_HOME=str(Path(d) / "xdg"))
        p = subprocess.run([sys.executable, "-c", _CHILD, str(tree), stage], capture_output=True, text=True,
                           env=env, cwd=d)
    if p.returncode != 0:
        raise SystemExit(f"stage {stage} of {tree} failed:\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stages", default="single,batch", help="comma-separated: single, batch (default %(default)s)")
    ap.add_argument("--repeats", type=int, default=1, help="processes per stage and tree (median; default 1)")
    ap.add_argument("--tree", type=Path, action="append", help="project trees to compare (default: this one)")
    args = ap.parse_args(argv)
    stages = [s.strip() for s in args.stages.split(",") if s.strip()]
    bad = [s for s in stages if s not in ("single", "batch")]
    if bad:
        ap.error(f"--stages: unknown stage {bad[0]!r} (single, batch)")
    if args.repeats < 1:
        ap.error(f"--repeats must be at least 1, not {args.repeats}")
    trees = args.tree or [ROOT]
    for tree in trees:
        if not (tree / "sim_core" / "physics" / "kernel.py").is_file():
            ap.error(f"--tree {tree}: no sim_core/physics/kernel.py there")
    print(f"cold compile, each stage in a fresh process with an empty cache ({os.cpu_count()} CPUs)")
    for stage in stages:
        for tree in trees:
            runs = []
            for r in range(args.repeats):
                print(f"  {stage} {tree} ({r + 1}/{args.repeats}) ...", flush=True)
                runs.append(run_stage(tree.resolve(), stage))
            med = {key: statistics.median(x[key] for x in runs) for key in ("import_s", "single_s", "peak_mb")}
            line = (f"{stage:6s} {str(tree):30s} import {med['import_s']:5.1f} s  single path "
                    f"{med['single_s']:6.1f} s")
            if stage == "batch":
                line += f"  batch kernel {statistics.median(x['batch_s'] for x in runs):6.1f} s"
            print(line + f"  peak {med['peak_mb']:6.0f} MB")
            funcs = runs[len(runs) // 2]["funcs"]
            for name, (total, llvm) in sorted(funcs.items(), key=lambda kv: -kv[1][0])[:12]:
                print(f"    {name:44s} {total:7.1f} s  (LLVM {llvm:5.1f} s)")
    print("(per function: numba's compile time, including the functions it calls that compiled with it)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
