"""Golden outputs: the headless runner's files for a few scenarios, pinned by hash before the
station/simulation seam was refactored (tests/data/golden_hashes.json). Refactors of the run
driver, the recorder or the failure path must keep these bytes. A run may also give one of the
``alternates`` listed for it: the same code's bytes on another processor (the file's
``_alternates_note`` says which and why). A ``processor_dependent`` run that matches nothing
on a processor unlike the one the pins were made on (``pinned_on``: the kernels OpenBLAS chose
there, ``openblas_core``, which decide those runs' linear algebra; where that name cannot be
read, AVX-512 or not) is skipped here, saying so; tests/test_golden_tolerance.py checks it
there. The pins were made with glibc's vector maths in the kernels (``pinned_on``'s
``backend``, sim_core/physics/mvec.py); where the kernels fall back to libm, a run that
matches nothing is skipped the same way."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys

import pytest

from conftest import ROOT, SCENARIOS

_PINS = json.loads((ROOT / "tests" / "data" / "golden_hashes.json").read_text())
GOLDEN = _PINS["runs"]
ALTERNATES = _PINS.get("alternates", {})
PROCESSOR_DEPENDENT = set(_PINS.get("processor_dependent", []))
PINNED_ON = _PINS.get("pinned_on", {})


def has_avx512f() -> bool:
    """Whether this processor has AVX-512 (numpy's own detection of the CPU's features)."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:   # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as features
    return bool(features.get("AVX512F", False))


def openblas_core() -> str | None:
    """The kernels numpy's OpenBLAS chose for this processor (``openblas_get_corename``, e.g.
    "Haswell", "SkylakeX"), or None where it cannot be asked."""
    import ctypes
    import glob
    import os

    import numpy as np
    libs = glob.glob(os.path.join(os.path.dirname(np.__file__) + ".libs", "*openblas*"))
    for path in libs:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename", "openblas_get_corename64_",
                     "openblas_get_corename"):
            fn = getattr(lib, name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                core = fn()
                return core.decode() if core else None
    return None


def same_processor_kind() -> bool:
    """Whether OpenBLAS runs the kernels here that it ran where the pins were made: by their
    name where both are known (an AMD EPYC with AVX-512 still gets the Haswell kernels of one
    without), else by AVX-512 or not."""
    core = openblas_core()
    if core is not None and PINNED_ON.get("openblas_core"):
        return core == PINNED_ON["openblas_core"]
    return "avx512f" not in PINNED_ON or PINNED_ON["avx512f"] == has_avx512f()


def same_maths_backend() -> bool:
    from sim_core.physics import mvec
    return PINNED_ON.get("backend", "libmvec") == mvec.BACKEND


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_runner_output_bytes_unchanged(name, tmp_path):
    out = tmp_path / name
    p = subprocess.run([sys.executable, "-m", "sim_core", "run", str(SCENARIOS / f"{name}.toml"), "--out", str(out),
                        "--quiet"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    got = {fname: hashlib.sha256((out / fname).read_bytes()).hexdigest() for fname in GOLDEN[name]}
    # the pins, or one machine's whole alternate set (never one machine's file with another's)
    known = [GOLDEN[name], *ALTERNATES.get(name, [])]
    if got not in known and not same_maths_backend():
        pytest.skip(f"{name}: pinned with the kernels' maths from {PINNED_ON.get('backend')}, and they use "
                    f"another library here (sim_core/physics/mvec.py); test_golden_tolerance checks it here")
    if got not in known and name in PROCESSOR_DEPENDENT and not same_processor_kind():
        pytest.skip(f"{name}: its bytes depend on the processor (OpenBLAS's kernels) and were pinned on "
                    f"{PINNED_ON.get('processor')}, not this kind; test_golden_tolerance checks it here")
    assert got in known, f"{name}: " + ", ".join(f for f in got if got[f] != GOLDEN[name][f]) + " changed"


def test_only_the_runs_named_processor_dependent_may_be_skipped():
    """The skip above is for the runs whose bytes depend on OpenBLAS's kernels only; the pins
    say which machine they were made on, and every skipped run is one the tolerance test runs."""
    import test_golden_tolerance
    assert PROCESSOR_DEPENDENT <= set(GOLDEN)
    assert PROCESSOR_DEPENDENT <= set(test_golden_tolerance.NAMES)
    assert isinstance(PINNED_ON.get("avx512f"), bool) and PINNED_ON.get("processor")
    assert isinstance(has_avx512f(), bool)
    assert PINNED_ON.get("openblas_core"), "the pins name the OpenBLAS kernels they were made with"
    core = openblas_core()
    assert core is None or (isinstance(core, str) and core.strip()), core
    assert PINNED_ON.get("backend") in ("libmvec", "libm")
