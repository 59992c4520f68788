"""bench/bench_cores.py (threads against processes on the sweep's kernel work) still runs against
the kernel's internals it calls, and its three ways of running a half do the same work."""
from __future__ import annotations

import importlib
import sys
from pathlib import Path

import numpy as np
import pytest

_ROOT = Path(__file__).resolve().parents[1]


def _load():
    # as ``bench.bench_cores``: the spawned worker processes import it by that name (the
    # project's root is on the path they inherit)
    if str(_ROOT) not in sys.path:
        sys.path.insert(0, str(_ROOT))
    return importlib.import_module("bench.bench_cores")


def test_the_halves_cover_the_launch_once_and_advance_its_aircraft():
    bench = _load()
    work = bench.Work(steps=20, n_variants=8)
    lanes = np.sort(np.concatenate([np.concatenate(h) for h in work.halves]))
    assert lanes.tolist() == list(range(8))   # every variant in exactly one half
    for i in range(2):
        args = work.copy()
        before = args[0].copy()
        work.half(i, args)
        moved = np.flatnonzero(np.any(args[0] != before, axis=1))
        assert moved.tolist() == np.sort(np.concatenate(work.halves[i])).tolist()   # its aircraft, no other
        again = work.copy()
        work.half(i, again)
        assert work.digest(i, again) == work.digest(i, args)   # the same work, the same states
        assert work.digest(i, again) != work.digest(i, work.copy())


def test_too_few_variants_for_two_blocks_is_refused():
    bench = _load()
    with pytest.raises(SystemExit, match="4 variants do not make two or more blocks"):
        bench.Work(steps=20, n_variants=4)


def test_main_prints_the_three_ways_and_their_ratios(capsys):
    bench = _load()
    assert bench.main(["--repeats", "1", "--steps", "20", "--variants", "8"]) == 0
    out = capsys.readouterr().out
    for line in ("alone", "two threads", "two processes", "two threads / two processes:",
                 "two threads / alone:", "two processes / alone:"):
        assert line in out
