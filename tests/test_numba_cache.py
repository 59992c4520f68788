"""Where numba caches the compiled physics (sim_core/numba_cache.py; docs/architecture.md, "The
compiled kernel and its cache"): under the user's cache folder, keyed on the physics sources, set
without touching os.environ or creating files at import, shared safely, and never fatal."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from sim_core import numba_cache

# compiles one small kernel (rotations.py) and reports where numba put it
PROBE = """
import json, os, sys
before = dict(os.environ)
import sim_core, numba
chosen = numba.config.CACHE_DIR
from sim_core.physics.rotations import dcm
ok = bool(abs(dcm([1.0, 0.0, 0.0, 0.0])[0, 0] - 1.0) < 1e-12)
print(json.dumps({"cache_dir": chosen, "environ_kept": dict(os.environ) == before, "ok": ok}))
"""


def _probe(tmp_path, **env_changes):
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env.update({k: str(v) for k, v in env_changes.items()})
    p = subprocess.run([sys.executable, "-c", PROBE], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_cache_under_xdg_cache_home_keyed_on_the_physics(tmp_path):
    cache = tmp_path / "xdg"
    out = _probe(tmp_path, XDG_CACHE_HOME=cache)
    assert out["ok"] and out["environ_kept"]
    from sim_core.physics import mvec
    key = numba_cache.physics_key() + ("" if mvec.BACKEND == "libmvec" else "-libm")
    assert Path(out["cache_dir"]) == cache / "landing-gear-station" / "numba" / key
    assert list(Path(out["cache_dir"]).rglob("*.nbi")), "the kernel was cached there"
    assert not list(tmp_path.glob("*.nbi"))


def test_home_cache_without_xdg(monkeypatch, tmp_path):
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    assert numba_cache.user_cache_root() == tmp_path / ".cache" / "landing-gear-station" / "numba"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/ignored")   # the XDG spec: only absolute paths count
    assert numba_cache.user_cache_root() == tmp_path / ".cache" / "landing-gear-station" / "numba"


def test_key_follows_every_physics_source(tmp_path):
    for name in ("a.py", "b.py"):
        (tmp_path / name).write_text("x = 1\n")
    k0 = numba_cache.physics_key(tmp_path)
    (tmp_path / "b.py").write_text("x = 2\n")   # a callee in another module changes
    k1 = numba_cache.physics_key(tmp_path)
    (tmp_path / "c.py").write_text("")
    assert len({k0, k1, numba_cache.physics_key(tmp_path)}) == 3
    assert numba_cache.physics_key(tmp_path) == numba_cache.physics_key(tmp_path)


def test_can_create_creates_nothing(tmp_path):
    target = tmp_path / "a" / "b" / "c"
    assert numba_cache.can_create(target)
    assert not (tmp_path / "a").exists()
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert not numba_cache.can_create(blocker / "sub")


def test_unwritable_cache_falls_back_without_failing(tmp_path):
    """A cache folder that cannot be made (here: below a plain file, which holds even for root)
    gives a private temporary cache, removed at exit: the kernels still compile and run."""
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("")
    out = _probe(tmp_path, XDG_CACHE_HOME=blocker)
    assert out["ok"] and out["environ_kept"]
    private = Path(out["cache_dir"])
    assert private.name.startswith("landing-gear-station-numba-")
    assert not private.exists(), "the private cache is removed when the process ends"


def test_users_numba_cache_dir_is_kept(tmp_path):
    mine = tmp_path / "mine"
    out = _probe(tmp_path, NUMBA_CACHE_DIR=mine, XDG_CACHE_HOME=tmp_path / "xdg")
    assert out["ok"] and Path(out["cache_dir"]) == mine
    assert not (tmp_path / "xdg").exists()


def test_processes_share_one_cache_folder(tmp_path):
    """Two processes compiling into the same, new folder at the same time both succeed, and a
    third loads what they wrote."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "PYTHONPATH")}
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    procs = [subprocess.Popen([sys.executable, "-c", PROBE], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [err[-2000:] for _out, err in outs]
    dirs = {json.loads(out.strip().splitlines()[-1])["cache_dir"] for out, _err in outs}
    assert len(dirs) == 1
    assert _probe(tmp_path, XDG_CACHE_HOME=tmp_path / "xdg")["ok"]
