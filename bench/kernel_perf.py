"""Where the batch kernel's compiled code spends its time, by sampling it with ``perf`` (not a test):
prints its figures.

``block_profile.py`` times each loop over a block's lanes on its own, in Python's view of the
kernel; this looks at the machine code itself. It takes one launch of the 100-variant
metrics-only sweep (``bench_sweep.py``'s, on one thread), runs the first block of it
(``kernel._batch_block``, 32 lanes) again and again under ``perf record -e cpu-clock``, and
attributes the samples:

- to the compiled functions (``eval_block_stage``: RK4's stages 2-4; ``eval_block_step``: stage
  1 of the steps without a row; ``eval_block``: with a row; ``_run_block``: the step's
  bookkeeping, projections, events and peaks), by their addresses: numba loads each library's
  object code from its cache file, whose ELF symbol table gives every function's offset in the
  loaded code;
- to glibc's vector maths (``libmvec``), the C library, the operating system's kernel and the
  rest;
- and, within the hottest functions, to windows of 48 instructions, with the count of packed
  (8-lane ``zmm`` with AVX-512, 4-lane ``ymm``) and scalar (``sd``) floating-point instructions
  in each: a hot window of scalar instructions is a loop over lanes that did not vectorise
  (docs/speed.md, twenty-first round: the density and ``angles_finish`` loops, some 8 % of a
  stage, found so).

It needs ``perf`` (the kernel's software clock event is enough; a virtual machine without
hardware counters will do) and binutils' ``readelf`` and ``objdump``.

    .venv/bin/python bench/kernel_perf.py [--launch 0|1|2] [--steps 2000] [--seconds 3] [--windows 8]
    .venv/bin/python bench/kernel_perf.py --single [--steps 20000] [--seconds 3] [--windows 8]

``--launch``: the sweep's launch whose states are taken (0: the first 5 s, the drop and the
oleos ringing; 2: the last 5 s, at rest). ``--single``: the single aircraft's step instead
(``kernel.run_aircraft`` on ``bench_physics.py``'s half-thrust roll), sampled the same way.
"""
from __future__ import annotations

import argparse
import bisect
import collections
import ctypes
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

WINDOW = 48   # instructions per window


def elf_in(blob: bytes) -> bytes:
    """The first ELF object in ``blob`` (numba's cache file holds its library's object code in a
    pickle), cut at its section headers' end; ValueError if there is none."""
    i = blob.find(b"\x7fELF")
    if i < 0:
        raise ValueError("no ELF object in the cache file")
    e = blob[i:]
    shoff = struct.unpack_from("<Q", e, 0x28)[0]
    shentsize, shnum = struct.unpack_from("<HH", e, 0x3A)
    return e[:shoff + shentsize * shnum]


def code_section(obj: Path) -> tuple[str, int]:
    """(index, file offset) of the object's code section (``.ltext``: numba's large code
    model; else ``.text``) as ``readelf -SW`` prints them."""
    out = subprocess.run(["readelf", "-SW", str(obj)], capture_output=True, text=True, check=True).stdout
    found = {}
    for line in out.splitlines():
        m = re.match(r"\s*\[\s*(\d+)\]\s+(\S+)\s+\S+\s+[0-9a-f]+\s+([0-9a-f]+)\s+([0-9a-f]+)", line)
        if m:
            found[m.group(2)] = (m.group(1), int(m.group(3), 16), int(m.group(4), 16))
    for name in (".ltext", ".text"):
        if name in found and found[name][2] > 0:
            return found[name][0], found[name][1]
    raise ValueError(f"no code section in {obj}")


def short_name(symbol: str) -> str:
    """``_ZN8sim_core7physics6kernel16eval_block_stageB4v467B52...`` -> ``kernel.eval_block_stage``
    (the Itanium mangling's length-prefixed names; a numba name's ``B`` part and anything after
    are its version and signature); other symbols as they are, cut to 40 characters."""
    if not symbol.startswith("_ZN"):
        return symbol[:40]
    names, i = [], 3
    while i < len(symbol) and symbol[i].isdigit():
        j = i
        while j < len(symbol) and symbol[j].isdigit():
            j += 1
        n = int(symbol[i:j])
        names.append(symbol[j:j + n])
        i = j + n
    wrapper = names[:1] == ["cpython"]   # the Python wrapper numba adds to an entry point
    names = [p for p in names if p not in ("cpython", "sim_core", "physics")]
    return ("(wrapper) " if wrapper else "") + ".".join(names[-2:]) if names else symbol[:40]


def functions(obj: Path, section: str) -> list[tuple[int, int, str, str]]:
    """(offset, size, short name, symbol) of every function in the object's code section."""
    out = subprocess.run(["readelf", "-sW", str(obj)], capture_output=True, text=True, check=True).stdout
    rows = []
    for line in out.splitlines():
        f = line.split()
        if len(f) >= 8 and f[3] == "FUNC" and f[6] == section and int(f[2]) > 0:
            rows.append((int(f[1], 16), int(f[2]), short_name(f[7]), f[7]))
    return sorted(rows)


def owner(ip: int, spans: list[tuple]) -> tuple | None:
    """The span (start, end, name, ...) holding the address ``ip``, or None; ``spans`` sorted
    by start and not overlapping."""
    i = bisect.bisect_right(spans, (ip, float("inf"))) - 1
    if i >= 0 and spans[i][0] <= ip < spans[i][1]:
        return spans[i]
    return None


def windows(obj: Path, offset: int, size: int, hits: collections.Counter) -> list[tuple[int, int, int, int, int]]:
    """The function at ``offset`` (``size`` bytes) of ``obj``'s code section in windows of
    ``WINDOW`` instructions: (first offset, samples, then ``fp_widths``' counts: packed zmm,
    packed ymm and scalar sd instructions), the most sampled first; ``hits`` counts samples by
    offset from the function's start."""
    dis = subprocess.run(["objdump", "-d", "--no-show-raw-insn", "--start-address", hex(offset),
                          "--stop-address", hex(offset + size), str(obj)],
                         capture_output=True, text=True, check=True).stdout
    ins = []
    for line in dis.splitlines():
        m = re.match(r"\s*([0-9a-f]+):\s+(\S+)\s*(.*)", line)
        if m:
            ins.append((int(m.group(1), 16) - offset, m.group(2), m.group(3)))
    out = []
    for i in range(0, len(ins), WINDOW):
        seg = ins[i:i + WINDOW]
        n = sum(hits.get(o, 0) for o, _op, _args in seg)
        out.append((seg[0][0], n, *fp_widths(seg)))
    return sorted(out, key=lambda w: -w[1])


def fp_widths(seg: list[tuple[int, str, str]]) -> tuple[int, int, int]:
    """The double-precision floating-point instructions among ``seg`` (objdump's (offset,
    mnemonic, operands)): packed on 8 lanes (``zmm``, AVX-512), packed on 4 (``ymm``), scalar
    (``sd``). A processor with AVX-512 runs the same loops on ``zmm`` registers (docs/speed.md,
    twenty-second round)."""
    zmm = ymm = scalar = 0
    for _o, op, args in seg:
        if not op.startswith("v"):
            continue
        if op.endswith("pd"):
            zmm += "zmm" in args
            ymm += "zmm" not in args and "ymm" in args
        elif op.endswith("sd"):
            scalar += 1
    return zmm, ymm, scalar


def launch_args(which: int) -> list:
    """The arguments of the metrics-only sweep's launch ``which`` (one thread: ``run_batch``)."""
    import bench_sweep
    import sim_core.sweep as sweep
    real = sweep.run_batch_sliced
    calls = []

    def capture(*a, **kw):
        calls.append([x.copy() if isinstance(x, np.ndarray) else x for x in a])
        return real(*a, **kw)

    threads = numba.get_num_threads()
    numba.set_num_threads(1)   # (the launches as run_batch takes them; put back after)
    sweep.run_batch_sliced = capture
    try:
        bench_sweep.one_sweep(100, metrics_only=True)
    finally:
        sweep.run_batch_sliced = real
        numba.set_num_threads(threads)
    if not 0 <= which < len(calls):
        raise SystemExit(f"--launch must be 0..{len(calls) - 1}, not {which}")
    return calls[which]


def loaded_spans(tmp: Path) -> list[tuple[int, int, str, tuple]]:
    """(start, end, short name, (object, offset, size, start)) of every function of every
    loaded library of the physics, sorted by address, its object files written into ``tmp``.

    Each compiled function of the physics that has been called has a library of its own, holding
    copies of what it calls, and a call runs whichever copy the process loaded first (a test
    that called eval_block_stage alone has one), so all of them are read: each dispatcher's
    cache file, whose object code must be what this process runs (the first bytes of its entry
    point)."""
    from numba.core.registry import CPUDispatcher
    from sim_core.physics import aero, atmosphere, gear, kernel, structure
    spans: list[tuple[int, int, str, tuple]] = []
    dispatchers = {id(d): d for mod in (kernel, gear, aero, atmosphere, structure) for d in vars(mod).values()
                   if isinstance(d, CPUDispatcher) and d.overloads}
    for disp in dispatchers.values():
        module = disp.py_func.__module__.rsplit(".", 1)[-1]
        cache_path = getattr(disp._cache, "_cache_path", None)   # (None: not cached)
        if cache_path is None:
            continue
        files = sorted(Path(cache_path).glob(f"{module}.{disp.py_func.__name__}-*.nbc"))
        for cres in disp.overloads.values():
            try:
                base = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
            except Exception:   # (a library without that symbol: nothing to read in it)
                continue
            for nbc in files:
                obj = tmp / f"{module}.{nbc.stem}.o"
                try:
                    obj.write_bytes(elf_in(nbc.read_bytes()))
                    sec, off = code_section(obj)
                except (ValueError, subprocess.CalledProcessError):
                    continue
                fns = functions(obj, sec)
                top = [f for f in fns if f[3] == cres.fndesc.llvm_func_name]
                if not top or ctypes.string_at(base, 32) != obj.read_bytes()[off + top[0][0]:off + top[0][0] + 32]:
                    continue
                start = base - top[0][0]
                for o, size, name, _sym in fns:
                    spans.append((start + o, start + o + size, name, (obj, o, size, start + o)))
                break
    return sorted(spans)


def sample(run, seconds: float, tmp: Path) -> tuple[int, float, str] | None:
    """``run()`` called again and again for ``seconds`` under ``perf record`` (this process):
    (calls, their wall time [s], ``perf script``'s lines of address and object), or None with
    the reason printed if perf failed."""
    data = tmp / "perf.data"
    rec_p = subprocess.Popen(["perf", "record", "-q", "-e", "cpu-clock", "-F", "10000", "-p", str(os.getpid()),
                              "-o", str(data)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    time.sleep(0.5)
    t0 = time.perf_counter()
    n_runs = 0
    while time.perf_counter() - t0 < seconds:
        run()
        n_runs += 1
    wall = time.perf_counter() - t0
    rec_p.send_signal(2)
    _out, err = rec_p.communicate()
    if rec_p.returncode not in (0, -2) or not data.exists():
        print(f"kernel_perf: perf record failed: {err.decode(errors='replace').strip()}", file=sys.stderr)
        return None
    script = subprocess.run(["perf", "script", "-i", str(data), "-F", "ip,dso"], capture_output=True,
                            text=True).stdout
    return n_runs, wall, script


def attribute(script: str, spans: list[tuple]) -> tuple[collections.Counter, dict, dict]:
    """The samples of ``perf script``'s output by part (compiled function, libmvec, the C
    library, the operating system, the rest), and by copy of a compiled function and offset in
    it, with each copy's name."""
    by_part: collections.Counter = collections.Counter()
    by_fn: dict[tuple, collections.Counter] = collections.defaultdict(collections.Counter)   # by copy
    name_of: dict[tuple, str] = {}
    for line in script.splitlines():
        f = line.split()
        if not f:
            continue
        try:
            ip = int(f[0], 16)
        except ValueError:
            continue
        dso = f[1] if len(f) > 1 else ""
        span = owner(ip, spans)
        if span is not None:
            by_part[span[2]] += 1
            by_fn[span[3]][ip - span[3][3]] += 1
            name_of[span[3]] = span[2]
        elif "libmvec" in dso:
            by_part["glibc's vector maths (libmvec)"] += 1
        elif "kernel.kallsyms" in dso:
            by_part["the operating system's kernel"] += 1
        elif "libc." in dso:
            by_part["the C library"] += 1
        else:
            by_part["the rest (Python, numpy, other code)"] += 1
    return by_part, by_fn, name_of


def block_run(launch: int, steps: int):
    """The first block of the metrics-only sweep's launch ``launch`` (``kernel._batch_block``,
    up to ``steps`` steps), as a function to call again and again, and its lane-steps a call."""
    from sim_core.physics import kernel
    a = launch_args(launch)
    rec, evs = a[10].copy(), (a[14].copy(), a[15].copy(), a[16].copy())
    lanes = np.arange(min(kernel.BATCH_BLOCK, a[0].shape[0]))
    n_steps = np.minimum(a[2], steps)

    def run():
        kernel._batch_block(a[0].copy(), a[1], n_steps, a[3], a[4], a[5], a[6], a[7], a[8].copy(), a[9], rec,
                            a[11], a[12].copy(), a[13].copy(), lanes, evs[0], evs[1], evs[2], a[17].copy())

    n = int(n_steps[lanes].max())
    return run, lanes.size * n, (f"the sweep's launch {launch}, its first block ({lanes.size} lanes), "
                                 f"{n} steps a run"), "a lane-step"


def single_run(steps: int):
    """One aircraft (``bench_physics.py``'s half-thrust roll, past its first touchdown, rows at
    100 Hz) advanced by ``kernel.run_aircraft`` for ``steps`` steps, as a function to call again
    and again from the same state, and its steps a call."""
    from sim_core.physics import kernel
    from sim_core.scenario import load_scenario
    from sim_core.simulation import Simulation
    sim = Simulation(load_scenario(ROOT / "assets" / "scenarios" / "half_thrust.toml"))
    sim.advance(100)   # past the first touchdown event
    every = sim.scenario.record_every
    rec = np.empty((steps // every + 2, kernel.record_width(len(sim.strut_names))))
    peaks = np.zeros((len(sim.strut_names), 2))

    def run():
        done, reason, _n = kernel.run_aircraft(sim.x.copy(), sim.step, steps, sim.dt, sim.B, sim.S, sim.P, sim.U,
                                               sim.flags, every, rec, 0, peaks, 0, 0.0, 0.0)
        if done != steps:
            raise RuntimeError(f"the aircraft stopped after {done} of {steps} steps (reason {reason})")

    return run, steps, f"one aircraft (half_thrust.toml, rows every {every} steps), {steps} steps a run", "a step"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--launch", type=int, default=2)
    ap.add_argument("--steps", type=int, default=2000, help="steps of the block (or aircraft) per run")
    ap.add_argument("--seconds", type=float, default=3.0, help="how long to sample")
    ap.add_argument("--windows", type=int, default=8, help="hottest windows shown per function")
    ap.add_argument("--single", action="store_true",
                    help="sample the single aircraft's step (kernel.run_aircraft) instead of a batch block")
    args = ap.parse_args(argv)
    for tool in ("perf", "readelf", "objdump"):
        if shutil.which(tool) is None:
            print(f"kernel_perf: needs {tool} (not found)", file=sys.stderr)
            return 2
    run, per_run, what, unit = single_run(args.steps) if args.single else block_run(args.launch, args.steps)
    run()   # loads every library the code calls
    tmp = Path(tempfile.mkdtemp(prefix="kernel_perf_"))
    try:
        spans = loaded_spans(tmp)
        if not spans:
            print("kernel_perf: the kernel's cache files were not found or do not match the loaded code",
                  file=sys.stderr)
            return 2
        got = sample(run, args.seconds, tmp)
        if got is None:
            return 2
        n_runs, wall, script = got
        by_part, by_fn, name_of = attribute(script, spans)
        total = sum(by_part.values())
        if total == 0:
            print("kernel_perf: no samples", file=sys.stderr)
            return 2
        print(f"{what}, {n_runs} runs, {total} samples ({wall:.1f} s, "
              f"{wall / (n_runs * per_run) * 1e9:.0f} ns {unit} with perf running):")
        for name, n in by_part.most_common():
            print(f"  {name:40s} {100 * n / total:5.1f} %")
        for name, n in by_part.most_common(3):
            copies = [key for key in by_fn if name_of[key] == name]
            if not copies:
                continue
            key = max(copies, key=lambda c: sum(by_fn[c].values()))   # its copy that ran
            obj, o, size, _start = key
            print(f"  {name}: its hottest windows of {WINDOW} instructions (offset, share of all samples, "
                  f"packed 8-lane zmm / 4-lane ymm / scalar sd instructions)")
            for off, hits, zmm, ymm, scalar in windows(obj, o, size, by_fn[key])[:args.windows]:
                if hits:
                    print(f"    +{off:#07x} {100 * hits / total:5.1f} %   {zmm:3d} zmm {ymm:3d} ymm {scalar:3d} scalar")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
