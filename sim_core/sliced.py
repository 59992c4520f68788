"""``run_batch`` with its blocks shared among the cores as they go, in slices of time (issue 17).

``kernel.run_batch`` shares a batch's blocks among the cores in advance (``plan_batch``): each
core takes its own blocks and the call ends when the last core is done. On this shared machine
one core is at times half again slower than the other for seconds on end (docs/speed.md,
sixteenth round: two one-thread processes side by side, one on each core, took 1.0-1.2 s and
1.55-1.6 s for the same work), and a plan made in advance waits for it. Here the blocks (the
widest the planner makes, ``slice_blocks``: the slices need no balance planned in advance) are
advanced ``SLICE_STEPS`` steps at a time by ``n_threads`` Python threads, each taking the free
block with the most steps left whenever it is done with one: a fast core takes more slices, and
the cores finish within a slice of each other. The kernel's ``_batch_block`` runs each slice without the
GIL.

A block's aircraft go on from slice to slice through their own rows of the arrays (state,
contact flags, record rows and count, peaks, event buffers), as they go on from one call of
``run_batch`` to the next; each step is the same operations on the same state, and an
aircraft's record rows fall at the same steps (the record rate counts from its step number), so
the results are those of ``run_batch``, bit for bit, whatever the slices and whichever core
takes them (``tests/test_batch_stops.py``). An aircraft that stops (a threshold, a contact change
with no room in its event buffer, a non-finite state) takes no further slice.

Where no plan puts every aircraft in two or more blocks (a small batch), or there is one thread,
this is ``run_batch`` itself.
"""
from __future__ import annotations

import threading

import numpy as np

from numba import parallel_chunksize

from .physics import layout as ix
from .physics.kernel import _batch_block, plan_batch, run_batch

# Steps of a block per slice: about 5 ms of a block of 24-28 lanes on this machine, so that the
# cores finish within a few ms of each other, against some 50 us of Python per slice.
SLICE_STEPS = 250


def batch_kernel_loaded() -> bool:
    """Whether this process has the batch kernel compiled or loaded from numba's cache already
    (the first sweep after an install compiles it: a minute or two): the blocks that
    ``run_batch_sliced`` calls (``_batch_block``), or ``run_batch`` that it falls back to."""
    return bool(run_batch.signatures or _batch_block.signatures)


def slice_blocks(steps, n_threads, lane_cost):
    """The blocks ``run_batch_sliced`` shares out, for aircraft with ``steps`` to take (all > 0):
    ``(n_blocks, first)`` as ``kernel.plan_batch`` gives them (block b the aircraft
    ``first[b]:first[b + 1]``), or None where the batch is better left to ``run_batch``.

    The plan for one core first: its blocks are the widest (100 aircraft in blocks of 32, 32, 32
    and 4), and a lane of a wide block costs less than one of a narrow block, while the plan for
    two cores balances them in advance (28, 24, 24 and 24), which the slices do as they go anyway
    (docs/speed.md, twentieth round: the 100-variant sweep's kernel x0.97 of its time). Where
    that plan is not two or more blocks and nothing else (a batch that fits in one block, or
    some aircraft alone), the plan for ``n_threads`` cores, if it is; else None."""
    for cores in (1, n_threads):
        n_blocks, first, _order, _start = plan_batch(steps, cores, lane_cost)
        if n_blocks >= 2 and first[n_blocks] == steps.shape[0]:   # blocks only, no aircraft alone
            return n_blocks, first
    return None


def run_batch_sliced(X, step0, n_steps, dt, B, S, P, U, flags_prev, rec_every, rec, n_rec0, peaks, out,
                     ev_step, ev_flags, ev_x, n_ev, lane_cost, n_threads, slice_steps=SLICE_STEPS,
                     on_block_done=None):
    """``kernel.run_batch`` (the same arguments and results), its blocks advanced ``slice_steps``
    steps at a time by ``n_threads`` threads that each take the next free block (module
    docstring). ``step0``, ``n_steps`` and ``n_rec0`` are read, not changed, as by
    ``run_batch``.

    ``on_block_done(aircraft)``, if given, is called for every aircraft that had steps to take,
    once each, when they are through this call (their states, rows, peaks, events and ``out``
    rows final): for each block by the thread that advanced its last slice, while the other
    threads go on with theirs (a sweep's pass over a block's rows then fills the time a core
    would wait at the call's end); for all of them at once after ``run_batch``, where the blocks
    are not sliced. It may run in several threads at once, each with aircraft of its own; what
    it raises is raised here, once the threads have stopped."""
    if slice_steps < 1:
        raise ValueError(f"slice_steps must be at least 1, not {slice_steps}")
    todo = np.flatnonzero(n_steps > 0)
    plan = slice_blocks(n_steps[todo], n_threads, lane_cost) if n_threads >= 2 and todo.size > 0 else None
    if plan is None:   # run_batch's own sharing: one core's share per iteration (kernel.plan_batch)
        with parallel_chunksize(1):
            run_batch(X, step0, n_steps, dt, B, S, P, U, flags_prev, rec_every, rec, n_rec0, peaks, out,
                      ev_step, ev_flags, ev_x, n_ev, lane_cost, n_threads)
        if on_block_done is not None and todo.size > 0:
            on_block_done(todo)
        return
    n_blocks, first = plan
    out[:, 0] = 0   # as run_batch leaves an aircraft with no steps to take; the others add up below
    out[:, 1] = ix.STOP_DONE
    out[:, 2] = n_rec0
    # each aircraft's progress through this call: next step, steps left, rows so far
    at = np.array(step0, dtype=np.int64)
    left = np.array(n_steps, dtype=np.int64)
    nrec = np.array(n_rec0, dtype=np.int64)
    this = np.zeros_like(left)            # a slice's steps, per aircraft (each block its own rows)
    sl_out = np.zeros_like(out)           # a slice's (steps, reason, rows), per aircraft
    blocks = [todo[first[b]:first[b + 1]] for b in range(n_blocks)]
    longest = [int(left[w].max()) for w in blocks]   # a block's most steps left (0: done)
    busy = [False] * n_blocks
    cond = threading.Condition()
    errors: list[BaseException] = []

    def take() -> int:
        """The free block with the most steps left (waiting while all such blocks are taken),
        or -1 when none is left or another thread has failed."""
        with cond:
            while True:
                if errors:
                    return -1
                b = -1
                for c in range(n_blocks):
                    if not busy[c] and longest[c] > 0 and (b < 0 or longest[c] > longest[b]):
                        b = c
                if b >= 0:
                    busy[b] = True
                    return b
                if not any(busy):
                    return -1
                cond.wait()

    def work() -> None:
        while True:
            b = take()
            if b < 0:
                return
            try:
                w = blocks[b]
                w = w[left[w] > 0]
                this[w] = np.minimum(left[w], slice_steps)
                _batch_block(X, at, this, dt, B, S, P, U, flags_prev, rec_every, rec, nrec, peaks, sl_out, w,
                             ev_step, ev_flags, ev_x, n_ev)
                done = sl_out[w, 0]
                if np.any((sl_out[w, 1] == ix.STOP_DONE) & (done != this[w])):   # never: each slice must end
                    raise RuntimeError("a block's aircraft ended a slice early without a reason")
                out[w, 0] += done
                out[w, 1] = sl_out[w, 1]
                out[w, 2] = sl_out[w, 2]
                at[w] += done
                nrec[w] = sl_out[w, 2]
                left[w] = np.where(sl_out[w, 1] == ix.STOP_DONE, left[w] - done, 0)   # a stop ends it
                rest = left[blocks[b]]
                most = int(rest.max())   # (kept here: once free, another thread may take the block)
                with cond:
                    longest[b] = most
                    busy[b] = False
                    cond.notify_all()
                if most == 0 and on_block_done is not None:   # the block's aircraft are through this call
                    on_block_done(blocks[b])
            except BaseException as exc:   # handed to the caller; the other threads stop
                with cond:
                    errors.append(exc)
                    busy[b] = False
                    cond.notify_all()
                return

    threads = [threading.Thread(target=work, name=f"batch-slices-{c}", daemon=True) for c in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        raise errors[0]
