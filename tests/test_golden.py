"""Golden outputs: the headless runner's files for a few scenarios, pinned by hash before the
station/simulation seam was refactored (tests/data/golden_hashes.json). Refactors of the run
driver, the recorder or the failure path must keep these bytes. A run may also give one of the
``alternates`` listed for it: the same code's bytes on another processor (the file's
``_alternates_note`` says which and why)."""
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


@pytest.mark.parametrize("name", sorted(GOLDEN))
def test_runner_output_bytes_unchanged(name, tmp_path):
    out = tmp_path / name
    p = subprocess.run([sys.executable, "-m", "sim_core", "run", str(SCENARIOS / f"{name}.toml"), "--out", str(out),
                        "--quiet"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 0, p.stderr
    got = {fname: hashlib.sha256((out / fname).read_bytes()).hexdigest() for fname in GOLDEN[name]}
    # the pins, or one machine's whole alternate set (never one machine's file with another's)
    known = [GOLDEN[name], *ALTERNATES.get(name, [])]
    assert got in known, f"{name}: " + ", ".join(f for f in got if got[f] != GOLDEN[name][f]) + " changed"
