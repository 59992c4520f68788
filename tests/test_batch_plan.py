"""``kernel.plan_batch``: how a batch's aircraft are split into blocks and single aircraft and
shared among the cores. The plan decides only speed (``tests/test_sweep.py`` checks that the
files do not depend on it); here: every aircraft runs exactly once, and the busiest core's share
is as small as the hand-worked cases say."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from sim_core.physics.kernel import BATCH_BLOCK, LANE_GROUP, plan_batch


def block_cost(lanes, steps, lane_cost):
    """The planner's cost of a block of these aircraft: its width (rounded up to a group of
    LANE_GROUP lanes) x lane_cost x its longest aircraft's steps."""
    width = -(-len(lanes) // LANE_GROUP) * LANE_GROUP
    return lane_cost * width * max(steps[lanes])


def shares(steps, n_threads, lane_cost):
    """(blocks, the aircraft each core runs, each core's load in the planner's units, the
    blocks' sizes)."""
    steps = np.asarray(steps, dtype=np.int64)
    n_blocks, first, order, start = plan_batch(steps, n_threads, lane_cost)
    n = len(steps)
    assert first[0] == 0 and len(first) == n_blocks + 1 and np.all(np.diff(first) >= 1)
    in_blocks = first[n_blocks]
    cores, loads = [], []
    for c in range(n_threads):
        aircraft, load = [], 0.0
        for item in order[start[c]:start[c + 1]]:
            if item < n_blocks:
                lanes = list(range(first[item], first[item + 1]))
                load += block_cost(lanes, steps, lane_cost)
            else:
                lanes = [in_blocks + item - n_blocks]
                load += steps[lanes[0]]
            aircraft += lanes
        cores.append(aircraft)
        loads.append(load)
    return n_blocks, cores, loads, np.diff(first).tolist()


def test_hundred_equal_aircraft_on_two_cores():
    # worked by hand, in units of one aircraft's run (a block of 32: 32 x 0.75 = 24; a block
    # costs its width in groups of 4): 4 blocks of 28, 24, 24, 24 aircraft give 21 + 18 and
    # 18 + 18, the best. Three full blocks and 4 aircraft, in a block (3) or alone (4): 48 and
    # 27 or 28; two blocks and 36 alone: 24 + 18 on each core; one block: 46; none: 50; five
    # blocks of 20: 45
    n_blocks, cores, loads, sizes = shares([1000] * 100, 2, 0.75)
    assert n_blocks == 4 and sizes == [28, 24, 24, 24]
    assert sorted(loads) == [36000.0, 39000.0]
    assert sorted(a for c in cores for a in c) == list(range(100))


def test_a_thousand_equal_aircraft_fill_both_cores_alike():
    # 1000 = 26 x 32 + 6 x 28 in 32 blocks, 16 a core: 26 x 24 + 6 x 21 = 750 in all, 375 each
    n_blocks, cores, loads, sizes = shares([10] * 1000, 2, 0.75)
    assert n_blocks == 32 and sizes == [32] * 26 + [28] * 6
    assert loads == [3750.0, 3750.0]


def test_one_core_takes_a_block_only_when_it_costs_less_than_its_aircraft_alone():
    assert shares([10] * 32, 1, 0.75)[0] == 1          # 24 < 32
    assert shares([10] * 23, 1, 0.75)[0] == 1          # a block of 24 lanes: 18 < 23
    assert shares([10] * 3, 1, 0.7)[0] == 1            # a block of 4 lanes: 2.8 < 3
    assert shares([10] * 2, 1, 0.7)[0] == 0            # still 4 lanes: 2.8 > 2
    assert shares([10] * 57, 1, 0.75)[0] == 2          # 24 + 21 < 24 + 25


def test_lane_cost_zero_puts_everything_in_blocks_and_a_huge_one_nothing():
    assert shares([5] * 70, 2, 0.0)[0] == 3
    assert shares([5] * 70, 2, 1e9)[0] == 0
    assert shares([5] * 3, 4, 0.0)[0] == 1


def test_longer_aircraft_weigh_more():
    # one aircraft with ten times the steps of the others is a core's whole share
    n_blocks, cores, loads, _sizes = shares([100] * 9 + [1000], 2, 0.75)
    assert n_blocks == 0
    assert [9] in cores and max(loads) == 1000.0


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(1, 5000), min_size=1, max_size=300), st.integers(1, 8),
       st.sampled_from([0.0, 0.3, 0.75, 1.0, 1e9]))
def test_every_aircraft_runs_exactly_once(steps, n_threads, lane_cost):
    n_blocks, cores, loads, sizes = shares(steps, n_threads, lane_cost)
    assert 0 <= n_blocks <= -(-len(steps) // BATCH_BLOCK) + n_threads - 1
    assert all(1 <= m <= BATCH_BLOCK for m in sizes)
    assert sorted(a for c in cores for a in c) == list(range(len(steps)))
    # never worse than all blocks, nor than the old rule (full blocks, a partial one of at
    # least a quarter, the rest alone), each dealt largest first to the least loaded core
    assert max(loads) <= max(shares_of_rule(steps, n_threads, lane_cost, quarter=False),
                             shares_of_rule(steps, n_threads, lane_cost, quarter=True)) * (1 + 1e-9)


def shares_of_rule(steps, n_threads, lane_cost, quarter):
    n = len(steps)
    steps = np.asarray(steps)
    nb = n // BATCH_BLOCK
    rest = n - nb * BATCH_BLOCK
    if rest and (not quarter or rest >= BATCH_BLOCK // 4):
        nb += 1
    costs = [block_cost(list(range(b * BATCH_BLOCK, min(n, (b + 1) * BATCH_BLOCK))), steps, lane_cost)
             for b in range(nb)]
    costs += list(steps[nb * BATCH_BLOCK:])
    load = [0.0] * n_threads
    for c in sorted(costs, reverse=True):
        load[load.index(min(load))] += c
    return max(load)
