"""Helpers shared by the station tests (importable from tests/ and tests/e2e/)."""
from __future__ import annotations

import socket
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# how long a browser test waits for a page to show what the station sent: a page with a 3D view
# renders in software WebGL on a shared 2-core machine, and while it loads (or another page does)
# it draws a frame every few seconds; Playwright's clicks and waits advance with its frames (a
# click took 7-24 s there, measured with two busy processes). Slow, not stuck: a wait ends as soon
# as its condition holds, so a long bound costs only a failing test its time.
PAGE_TIMEOUT_MS = 90_000


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_station(scenario, record_dir, **kw):
    """A running ``Station`` on free loopback ports (call ``shutdown()`` when done)."""
    from station.app import Station
    kw.setdefault("designer_port", free_port())
    st = Station(scenario, "127.0.0.1", free_port(), free_port(), record_dir, **kw)
    st.start()
    # a sim thread opens its first run once it is running (on a loaded machine, seconds after
    # start(); minutes if the kernel is compiled first, as on a fresh install, while its status
    # is "starting"); the tests read that run's files, so wait for it (or for the thread's error)
    threads = [s.sim for s in st.classroom.seats] if st.classroom is not None else [st.sim]
    if not wait_for(lambda: all((th.run_dirs and th._status != "starting") or th._status == "error"
                                for th in threads), timeout=600.0):
        st.shutdown()
        raise AssertionError("a sim thread did not open its first run within 600 s")
    return st


def wait_for(pred, timeout=10.0, step=0.05) -> bool:
    """Poll ``pred`` until it is true (True) or ``timeout`` seconds pass (False)."""
    t0 = time.time()
    while time.time() - t0 < timeout:
        if pred():
            return True
        time.sleep(step)
    return False


class StandInWidget:
    """A GUI handle for the redraw-race tests: it takes a moment to appear (as a message to the
    browser does: the window of a race), is listed in ``live`` while on the screen, and notes in
    ``problems`` a second ``remove``. Usable as a folder (``with``) and a slider (``on_update``)."""

    def __init__(self, live: list, problems: list, *args, **kwargs):
        self.live, self.problems = live, problems
        self.removed = False
        time.sleep(0.002)
        live.append(self)

    def remove(self):
        if self.removed:
            self.problems.append("removed twice")
        self.removed = True
        if self in self.live:
            self.live.remove(self)

    def on_update(self, fn):
        return fn

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
