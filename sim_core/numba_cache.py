"""Where numba keeps the compiled physics (docs/architecture.md, "The compiled kernel and its cache").

The kernels are decorated ``cache=True``; numba chooses a function's cache folder when the
function is decorated, that is when its module is imported. ``sim_core/__init__`` therefore calls
``configure_numba_cache`` before any kernel module can be imported. It sets numba's own
configuration (``numba.config.CACHE_DIR``), never an environment variable, and creates nothing:
numba creates the folder when it first writes a kernel there.

- The folder is ``$XDG_CACHE_HOME/landing-gear-station/numba/<key>`` (``~/.cache`` without
  ``XDG_CACHE_HOME``), with ``<key>`` a hash of the sources of ``sim_core/physics/``. numba
  invalidates a cached function only when its own file changes, not when a jitted function it
  calls in another module does; keying the folder on all the physics sources makes a stale
  kernel impossible (a change anywhere in the physics starts a new folder).
- Where glibc's vector maths is not available, the kernels call libm instead
  (``sim_core/physics/mvec.py``), and the key says so (``-libm``): compiled code that calls the
  library is never loaded where it is missing.
- Several processes (the sweep's Dask workers, a station and a runner) may share the folder:
  numba writes each file under a unique temporary name and renames it into place, and nothing
  here writes at all.
- A ``NUMBA_CACHE_DIR`` set by the user (or a host program's own ``numba.config.CACHE_DIR``)
  is kept as it is.
- When the folder cannot be written (a read-only home, for example), the kernels are cached in
  a private temporary folder that is removed when the process ends: they are compiled in every
  process and nothing is kept, but nothing fails.
"""
from __future__ import annotations

import atexit
import hashlib
import os
import shutil
import tempfile
import uuid
from pathlib import Path

APP_NAME = "landing-gear-station"
PHYSICS_DIR = Path(__file__).resolve().parent / "physics"


def user_cache_root() -> Path:
    """``$XDG_CACHE_HOME/landing-gear-station/numba`` or ``~/.cache/landing-gear-station/numba``."""
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg) if xdg and os.path.isabs(xdg) else Path.home() / ".cache"
    return base / APP_NAME / "numba"


def physics_key(physics_dir: Path = PHYSICS_DIR) -> str:
    """A hash of the names and contents of the physics sources (16 hex digits)."""
    h = hashlib.sha1()
    for f in sorted(physics_dir.glob("*.py")):
        h.update(f.name.encode())
        h.update(b"\0")
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def can_create(path: Path) -> bool:
    """Whether ``path`` is (or could be made) a writable folder, found without creating anything."""
    p = Path(path)
    while not p.exists():
        if p.parent == p:
            return False
        p = p.parent
    return p.is_dir() and os.access(p, os.W_OK | os.X_OK)


def backend_suffix() -> str:
    """"" with glibc's vector maths, "-libm" without it (``physics.mvec.BACKEND``)."""
    from .physics import mvec
    return "" if mvec.BACKEND == "libmvec" else "-" + mvec.BACKEND


def cache_dir() -> Path | None:
    """The folder for this version of the physics, or None if it cannot be written."""
    try:
        path = user_cache_root() / (physics_key() + backend_suffix())
    except (OSError, RuntimeError):   # no home folder, unreadable sources
        return None
    return path if can_create(path) else None


def _private_dir() -> str | None:
    """A process-private folder under the temporary directory (not created here), removed at exit."""
    try:
        path = os.path.join(tempfile.gettempdir(), f"{APP_NAME}-numba-{os.getpid()}-{uuid.uuid4().hex[:12]}")
    except OSError:  # no usable temporary directory at all
        return None
    atexit.register(shutil.rmtree, path, True)
    return path


_chosen: str | None = None


def configure_numba_cache() -> str | None:
    """Point numba's cache for the physics kernels at ``cache_dir()``; idempotent. Returns the
    folder numba will use (None: numba's own default)."""
    global _chosen
    import numba

    current = numba.config.CACHE_DIR
    if current and current != _chosen:
        return current   # the user's NUMBA_CACHE_DIR, or the host program's setting: theirs
    if _chosen is None:
        found = cache_dir()
        _chosen = str(found) if found is not None else _private_dir()
    if _chosen is not None:
        numba.config.CACHE_DIR = _chosen
    return _chosen
