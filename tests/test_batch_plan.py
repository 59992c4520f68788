"""``kernel.plan_batch``: how a batch's aircraft are split into blocks and single aircraft and
shared among the cores. The plan decides only speed (``tests/test_sweep.py`` checks that the
files do not depend on it); here: every aircraft runs exactly once, and the busiest core's share
is as small as the hand-worked cases say."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_core.physics.kernel import BATCH_BLOCK, plan_batch


def shares(steps, n_threads, lane_cost):
    """(blocks, the aircraft each core runs, each core's load in the planner's units)."""
    steps = np.asarray(steps, dtype=np.int64)
    n_blocks, order, start = plan_batch(steps, n_threads, lane_cost)
    n = len(steps)
    in_blocks = min(n, n_blocks * BATCH_BLOCK)
    cores, loads = [], []
    for c in range(n_threads):
        aircraft, load = [], 0.0
        for item in order[start[c]:start[c + 1]]:
            if item < n_blocks:
                lanes = list(range(item * BATCH_BLOCK, min(n, (item + 1) * BATCH_BLOCK)))
                load += lane_cost * BATCH_BLOCK * max(steps[lanes])
            else:
                lanes = [in_blocks + item - n_blocks]
                load += steps[lanes[0]]
            aircraft += lanes
        cores.append(aircraft)
        loads.append(load)
    return n_blocks, cores, loads


def test_hundred_equal_aircraft_on_two_cores():
    # worked by hand, in units of one aircraft's run (a block: 32 x 0.75 = 24): three blocks
    # and four alone give 48 and 28; two blocks and 36 alone give 24 + 18 on each core, the
    # best (one block: 46; none: 50; four, the last one nearly empty: 48)
    n_blocks, cores, loads = shares([1000] * 100, 2, 0.75)
    assert n_blocks == 2
    assert loads == [42000.0, 42000.0]
    assert sorted(a for c in cores for a in c) == list(range(100))


def test_one_core_takes_a_block_only_when_it_costs_less_than_its_aircraft_alone():
    assert shares([10] * 32, 1, 0.75)[0] == 1          # 24 < 32
    assert shares([10] * 23, 1, 0.75)[0] == 0          # a block still costs 24 > 23
    assert shares([10] * 57, 1, 0.75)[0] == 2          # 24 + 24 < 24 + 25


def test_lane_cost_zero_puts_everything_in_blocks_and_a_huge_one_nothing():
    assert shares([5] * 70, 2, 0.0)[0] == 3
    assert shares([5] * 70, 2, 1e9)[0] == 0
    assert shares([5] * 3, 4, 0.0)[0] == 1


def test_longer_aircraft_weigh_more():
    # one aircraft with ten times the steps of the others is a core's whole share
    n_blocks, cores, loads = shares([100] * 9 + [1000], 2, 0.75)
    assert n_blocks == 0
    assert [9] in cores and max(loads) == 1000.0


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(1, 5000), min_size=1, max_size=300), st.integers(1, 8),
       st.sampled_from([0.0, 0.3, 0.75, 1.0, 1e9]))
def test_every_aircraft_runs_exactly_once(steps, n_threads, lane_cost):
    n_blocks, cores, loads = shares(steps, n_threads, lane_cost)
    assert 0 <= n_blocks <= -(-len(steps) // BATCH_BLOCK)
    assert sorted(a for c in cores for a in c) == list(range(len(steps)))
    # never worse than all blocks, nor than the old rule (full blocks, a partial one of at
    # least a quarter, the rest alone), each dealt largest first to the least loaded core
    assert max(loads) <= max(shares_of_rule(steps, n_threads, lane_cost, quarter=False),
                             shares_of_rule(steps, n_threads, lane_cost, quarter=True)) * (1 + 1e-9)


def shares_of_rule(steps, n_threads, lane_cost, quarter):
    n = len(steps)
    nb = n // BATCH_BLOCK
    rest = n - nb * BATCH_BLOCK
    if rest and (not quarter or rest >= BATCH_BLOCK // 4):
        nb += 1
    costs = [lane_cost * BATCH_BLOCK * max(steps[b * BATCH_BLOCK:(b + 1) * BATCH_BLOCK]) for b in range(nb)]
    costs += list(steps[nb * BATCH_BLOCK:])
    load = [0.0] * n_threads
    for c in sorted(costs, reverse=True):
        load[load.index(min(load))] += c
    return max(load)
