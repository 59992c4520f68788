"""``kernel.run_batch`` with aircraft that stop at different steps for every reason the loop
has (their steps done, a pilot-caused threshold, a contact change with no room to keep it, a
non-finite state) while the others of their block go on, each from a step of its own (so
that its rows fall at other steps of the loop than its neighbours'): each aircraft ends exactly
as ``run_aircraft`` leaves it alone (steps taken, reason, rows, state, peaks, flags), bit for bit.

The block steps every lane, stopped ones too, and puts a stopped lane's state back afterwards
(issue 17: the loops have no branch per lane); a lane must neither move after its stop nor
disturb its neighbours. ``tests/test_sweep.py`` checks the same through the sweep's files for
the states a sweep reaches; here the stops are chosen."""
from __future__ import annotations

import threading

import numpy as np
import pytest

from conftest import ROOT
from sim_core import sliced
from sim_core.physics import kernel, layout as ix
from sim_core.scenario import load_scenario
from sim_core.simulation import Simulation

REST = ROOT / "assets" / "scenarios" / "rest.toml"
N_STEPS = 600
EVERY = 10


def _aircraft():
    """(x, B, S, P, U, flags, n_steps) of 24 aircraft on the runway at rest, pushed down onto
    their gear at different rates: some lifted clear (they stop at their touchdown: no event
    buffer), some with a tire threshold the push passes some steps in, one with a state that
    overflows, some with fewer steps than the others or flags that are wrong from the start; the
    others run on."""
    sim = Simulation(load_scenario(REST))
    sim.advance(1000)   # settled on its gear
    ns = len(sim.strut_names)
    dS = np.zeros((ns, ix.N_STRUT_DIAG))
    kernel.diagnostics(sim.x, sim.t, sim.B, sim.S, sim.P, sim.U, np.zeros_like(sim.x), dS,
                       np.zeros(ix.N_GLOBAL_DIAG), sim.flags.copy())
    static_N = dS[:, ix.D_F_TIRE].max()
    assert static_N > 1e4 and np.all(sim.flags[:ns] == 1)   # resting on its wheels
    out = []
    for k in range(24):
        x, S, flags = sim.x.copy(), sim.S.copy(), sim.flags.copy()
        x[ix.W] = 0.3 + 0.05 * k   # down onto the gear [m/s]
        n = N_STEPS
        kind = k % 6
        if kind == 1:   # a tire threshold, passed as the push compresses the gear
            S[:, ix.SP_TH_TIRE] = static_N * (1.1 + 0.05 * k)
        elif kind == 2:   # lifted clear, the flags saying so: stops at its touchdown
            x[ix.X_D] -= 0.02 + 0.005 * k
            flags[:ns] = 0
        elif kind == 3:
            n = 97 + 13 * k   # fewer steps than the others
        elif kind == 4 and k == 4:   # overflows within the first step: undone, and stops
            x[ix.U] = 1e200
        elif kind == 5:   # the flags wrong from the start: a contact change at once
            flags[0] = 1 - flags[0]
        out.append((x, sim.B.copy(), S, sim.P.copy(), sim.U.copy(), flags, n))
    return sim.dt, out


def _alone(dt, a, step0):
    x, B, S, P, U, flags, n = a
    x = x.copy()
    flags = flags.copy()
    rec = np.zeros((n // EVERY + 2, kernel.record_width(S.shape[0])))
    peaks = np.zeros((S.shape[0], 2))
    done, reason, nrec = kernel.run_aircraft(x, step0, n, dt, B, S, P, U, flags, EVERY, rec, 0, peaks, 0, 0.0, 0.0)
    return done, reason, nrec, x, rec, peaks, flags


def _batch(aircraft, n_buf=0):
    """The batch's arrays for ``aircraft`` (``_aircraft``), an event buffer of ``n_buf`` a
    aircraft (0: no room, a contact change stops the aircraft), each aircraft from a step of its
    own (so that their rows fall at different steps of the loop)."""
    n = len(aircraft)
    X = np.stack([a[0] for a in aircraft])
    B = np.stack([a[1] for a in aircraft])
    S = np.stack([a[2] for a in aircraft])
    P = np.stack([a[3] for a in aircraft])
    U = np.stack([a[4] for a in aircraft])
    flags = np.stack([a[5] for a in aircraft])
    n_steps = np.array([a[6] for a in aircraft], dtype=np.int64)
    ns = S.shape[1]
    nf = flags.shape[1]
    return dict(X=X, step0=3 * np.arange(n, dtype=np.int64) + 1, n_steps=n_steps, B=B, S=S, P=P, U=U,
                flags=flags, rec=np.zeros((n, N_STEPS // EVERY + 2, kernel.record_width(ns))),
                n_rec0=np.zeros(n, dtype=np.int64), peaks=np.zeros((n, ns, 2)),
                out=np.zeros((n, 3), dtype=np.int64), ev_step=np.zeros((n, n_buf), dtype=np.int64),
                ev_flags=np.zeros((n, n_buf, nf), dtype=np.int64), ev_x=np.zeros((n, n_buf, X.shape[1])),
                n_ev=np.zeros(n, dtype=np.int64))


def _call(run, dt, b, lane_cost, n_threads, **kw):
    run(b["X"], b["step0"], b["n_steps"], dt, b["B"], b["S"], b["P"], b["U"], b["flags"], EVERY, b["rec"],
        b["n_rec0"], b["peaks"], b["out"], b["ev_step"], b["ev_flags"], b["ev_x"], b["n_ev"], lane_cost,
        n_threads, **kw)


def _check_as_alone(dt, aircraft, b):
    X, out, rec, peaks, flags, step0 = b["X"], b["out"], b["rec"], b["peaks"], b["flags"], b["step0"]
    reasons = set()
    for k, a in enumerate(aircraft):
        done, reason, nrec, x, rec1, peaks1, flags1 = _alone(dt, a, int(step0[k]))
        reasons.add(reason)
        assert tuple(out[k]) == (done, reason, nrec), k
        assert np.array_equal(X[k].view(np.int64), x.view(np.int64)), k
        assert np.array_equal(rec[k, :nrec].view(np.int64), rec1[:nrec].view(np.int64)), k
        # the rows are those of the record rate's steps (multiples of EVERY) among the steps
        # taken, whatever step the aircraft started from: the steps from the rows' times
        s0 = int(step0[k])
        want = [s for s in range(s0, s0 + done) if s % EVERY == 0]
        assert np.rint(rec1[:nrec, 0] / dt).astype(int).tolist() == want, k
        assert np.array_equal(peaks[k].view(np.int64), peaks1.view(np.int64)), k
        assert np.array_equal(flags[k], flags1), k
        assert np.all(np.isfinite(X[k])), k
    # every way a lane stops, and lanes that run to the end, are in the batch
    assert reasons == {ix.STOP_DONE, ix.STOP_THRESHOLD, ix.STOP_WOW, ix.STOP_NONFINITE}
    assert (out[:, 0] == N_STEPS).sum() >= 3 and (out[:, 0] < N_STEPS).sum() >= 12


@pytest.mark.parametrize("lane_cost", [0.0, kernel.BLOCK_LANE_COST])
def test_aircraft_that_stop_in_a_block_end_as_they_do_alone(lane_cost):
    dt, aircraft = _aircraft()
    b = _batch(aircraft)
    _call(kernel.run_batch, dt, b, lane_cost, 2)
    _check_as_alone(dt, aircraft, b)


def _no_fallback(*args):
    raise AssertionError("run_batch_sliced fell back to run_batch: the test would not test the slices")


# slices that do not divide the record interval nor the steps, of one step, and longer than the run;
# three threads on the two blocks too
@pytest.mark.parametrize("n_threads, slice_steps", [(2, 37), (2, 1), (3, 250), (2, 10_000)])
def test_blocks_in_slices_end_as_the_aircraft_do_alone(monkeypatch, n_threads, slice_steps):
    """``sliced.run_batch_sliced``: the blocks advanced a slice at a time by threads that take
    the next free block, each aircraft ends as it does alone, and the inputs it only reads are
    unchanged."""
    monkeypatch.setattr(sliced, "run_batch", _no_fallback)
    dt, aircraft = _aircraft()
    b = _batch(aircraft)
    n_blocks, first, _order, _start = kernel.plan_batch(b["n_steps"], n_threads, kernel.BLOCK_LANE_COST)
    assert n_blocks >= 2 and first[n_blocks] == len(aircraft)   # blocks only: the sliced path
    step0, n_steps, n_rec0 = b["step0"].copy(), b["n_steps"].copy(), b["n_rec0"].copy()
    _call(sliced.run_batch_sliced, dt, b, kernel.BLOCK_LANE_COST, n_threads, slice_steps=slice_steps)
    _check_as_alone(dt, aircraft, b)
    assert np.array_equal(b["step0"], step0) and np.array_equal(b["n_steps"], n_steps)
    assert np.array_equal(b["n_rec0"], n_rec0)


def test_the_slices_take_the_widest_blocks_and_end_the_aircraft_as_alone(monkeypatch):
    """100 aircraft (the 24 four times over, and four more) go in the one-core plan's full blocks
    of 32, 32, 32 and 4, whose lanes cost less than the two-core plan's 28, 24, 24 and 24
    (``sliced.slice_blocks``), and each aircraft still ends as it does alone."""
    monkeypatch.setattr(sliced, "run_batch", _no_fallback)
    real = sliced._batch_block
    calls = []

    def counting(*args):
        calls.append(args[14].copy())   # ``which``: the block's aircraft with steps left
        real(*args)

    monkeypatch.setattr(sliced, "_batch_block", counting)
    dt, aircraft = _aircraft()
    aircraft = (aircraft * 5)[:100]
    b = _batch(aircraft)
    _call(sliced.run_batch_sliced, dt, b, kernel.BLOCK_LANE_COST, 2, slice_steps=150)
    # every slice within one of the blocks 0-31, 32-63, 64-95 and 96-99 (the two-core plan's
    # 28-51 and 76-99 straddle them), each block's first slice all of it
    assert all(w.min() // 32 == w.max() // 32 for w in calls)
    firsts = {}
    for w in calls:
        firsts.setdefault(int(w.min()) // 32, w)
    assert {k: v.tolist() for k, v in firsts.items()} == {
        blk: list(range(32 * blk, min(32 * blk + 32, 100))) for blk in range(4)}
    _check_as_alone(dt, aircraft, b)


def test_slice_blocks_falls_back_to_the_cores_plan_then_to_none():
    """One block for one core is no block to share: the plan for the threads' cores (two blocks of
    12 for 24 aircraft); six aircraft the plans run alone: None (``run_batch``'s own sharing)."""
    cost = kernel.BLOCK_LANE_COST
    n_blocks, first = sliced.slice_blocks(np.full(24, 600, dtype=np.int64), 2, cost)
    assert n_blocks == 2 and first[:3].tolist() == [0, 12, 24]
    assert sliced.slice_blocks(np.full(6, 600, dtype=np.int64), 2, cost) is None
    n_blocks, first = sliced.slice_blocks(np.full(100, 5000, dtype=np.int64), 2, cost)
    assert first[:n_blocks + 1].tolist() == [0, 32, 64, 96, 100]


def test_blocks_in_slices_keep_the_events_run_batch_keeps(monkeypatch):
    """With room for a few contact events each (some aircraft fill it and stop at the next one),
    the sliced blocks keep the same events, steps, states and rows as ``run_batch``, bit for bit."""
    dt, aircraft = _aircraft()
    ref = _batch(aircraft, n_buf=2)
    _call(kernel.run_batch, dt, ref, kernel.BLOCK_LANE_COST, 2)
    assert (ref["n_ev"] > 0).sum() >= 4 and (ref["n_ev"] == 2).sum() >= 2   # events kept, buffers full
    monkeypatch.setattr(sliced, "run_batch", _no_fallback)
    got = _batch(aircraft, n_buf=2)
    _call(sliced.run_batch_sliced, dt, got, kernel.BLOCK_LANE_COST, 2, slice_steps=23)
    for name in ("X", "rec", "peaks", "ev_x"):
        assert np.array_equal(got[name].view(np.int64), ref[name].view(np.int64)), name
    for name in ("out", "flags", "ev_step", "ev_flags", "n_ev"):
        assert np.array_equal(got[name], ref[name]), name


@pytest.mark.parametrize("n_threads", [1, 2])
def test_each_block_is_handed_on_once_when_its_aircraft_are_through(monkeypatch, n_threads):
    """``run_batch_sliced``'s ``on_block_done``: each aircraft with steps to take is handed on
    exactly once (one that has none, never), after its last slice, with its state and ``out``
    row final (what the aircraft alone ends with); sliced, by a kernel thread, a block at a time
    while the other thread may still be going; on one thread (``run_batch``), all at once."""
    import threading
    dt, aircraft = _aircraft()
    aircraft = (aircraft * 3)[:64]
    b = _batch(aircraft)
    b["n_steps"][5] = 0   # no steps: not handed on
    seen, snapshots, lock = [], {}, threading.Lock()
    main = threading.get_ident()

    def done(w):
        with lock:
            seen.append((w.tolist(), threading.get_ident() != main))
            for k in w.tolist():
                snapshots[k] = (b["X"][k].copy(), b["out"][k].copy())

    if n_threads == 2:
        monkeypatch.setattr(sliced, "run_batch", _no_fallback)
    _call(sliced.run_batch_sliced, dt, b, kernel.BLOCK_LANE_COST, n_threads, slice_steps=97, on_block_done=done)
    handed = sorted(k for w, _thread in seen for k in w)
    assert handed == [k for k in range(64) if k != 5]   # each once
    if n_threads == 2:
        assert len(seen) == 2 and all(thread for _w, thread in seen)   # the two blocks of 32, by the threads
    else:
        assert seen == [(handed, False)]
    for k, (x, out) in snapshots.items():   # what it was handed on with is what it ends with
        assert np.array_equal(x.view(np.int64), b["X"][k].view(np.int64)) and np.array_equal(out, b["out"][k]), k
    assert tuple(b["out"][5]) == (0, ix.STOP_DONE, 0)


def test_a_small_batch_or_one_thread_is_run_batch_itself(monkeypatch):
    """Where the plan runs aircraft alone, or there is one thread, ``run_batch_sliced`` hands the
    call to ``run_batch`` (its own sharing), with the same arguments."""
    calls = []
    monkeypatch.setattr(sliced, "run_batch", lambda *a: calls.append(a))
    dt, aircraft = _aircraft()
    b = _batch(aircraft)
    _call(sliced.run_batch_sliced, dt, b, kernel.BLOCK_LANE_COST, 1)
    few = _batch(aircraft[:6])   # six aircraft: the plan runs them alone
    _call(sliced.run_batch_sliced, dt, few, kernel.BLOCK_LANE_COST, 2)
    assert len(calls) == 2 and calls[0][0] is b["X"] and calls[1][0] is few["X"]
    assert calls[0][-1] == 1 and calls[1][-1] == 2
    with pytest.raises(ValueError, match="slice_steps"):
        _call(sliced.run_batch_sliced, dt, b, kernel.BLOCK_LANE_COST, 2, slice_steps=0)


def test_an_error_in_a_slice_reaches_the_caller_and_stops_the_other_threads(monkeypatch):
    """A slice that raises (the kernel failing in one thread) is raised by ``run_batch_sliced``
    itself, once every thread has stopped taking slices: it neither hangs nor is lost."""
    real = sliced._batch_block
    calls = []

    def failing(*args):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("slice failed")
        real(*args)

    monkeypatch.setattr(sliced, "run_batch", _no_fallback)
    monkeypatch.setattr(sliced, "_batch_block", failing)
    dt, aircraft = _aircraft()
    b = _batch(aircraft)
    with pytest.raises(RuntimeError, match="slice failed"):
        _call(sliced.run_batch_sliced, dt, b, kernel.BLOCK_LANE_COST, 2, slice_steps=5)
    n = len(calls)
    assert 3 <= n < 10   # the other thread finished its slice and took no more
    assert not [t for t in threading.enumerate() if t.name.startswith("batch-slices-")]
