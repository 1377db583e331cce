"""ParticleState's balanced loop order (`spread`): a permutation of the dynamic particles, whose
every contiguous part of turns (what one CPU thread runs) samples the whole range, turned on only
where the threads' parts would hold unequal liquid."""

import numpy as np
import pytest
import taichi as ti

from solver import runtime

runtime.init("cpu")
from solver.neighbors import LIST_BLOCK  # noqa: E402
from solver.state import LIQUID, SOLID, SPREAD_BLOCK, ParticleState  # noqa: E402

N_BOUNDARY = 300
CAPACITY = N_BOUNDARY + 64 * SPREAD_BLOCK + 77


@ti.kernel
def _orders(s: ti.template(), particles: ti.template(), runs: ti.template()):
    for turn in range(s.n_boundary, s.n):
        particles[turn - s.n_boundary] = s.spread(turn)
    for turn in range((s.n - s.n_boundary + LIST_BLOCK - 1) // LIST_BLOCK):
        runs[turn] = s.spread_run(turn, LIST_BLOCK)


@pytest.fixture(scope="module")
def state():
    return ParticleState(CAPACITY)


@pytest.mark.parametrize(
    "n_dynamic", [0, 5, SPREAD_BLOCK - 1, 2 * SPREAD_BLOCK, 3 * SPREAD_BLOCK + 100, 31250, 64 * SPREAD_BLOCK + 77]
)  # 31,250: the 28k dam break
def test_spread_is_a_balanced_permutation(state, n_dynamic):
    particles = ti.field(ti.i32, CAPACITY)
    runs = ti.field(ti.i32, CAPACITY)
    state.n_boundary = N_BOUNDARY
    state.n = N_BOUNDARY + n_dynamic
    state.set_loop_order(True)
    _orders(state, particles, runs)
    order = particles.to_numpy()[:n_dynamic]
    n_runs = -(-n_dynamic // LIST_BLOCK)
    run_order = runs.to_numpy()[:n_runs]
    assert sorted(order.tolist()) == list(range(N_BOUNDARY, N_BOUNDARY + n_dynamic))
    assert sorted(run_order.tolist()) == list(range(n_runs))
    # the list build's runs are the same order, LIST_BLOCK particles at a time
    by_runs = (run_order[:, None] * LIST_BLOCK + np.arange(LIST_BLOCK)).ravel() + N_BOUNDARY
    np.testing.assert_array_equal(by_runs[by_runs < N_BOUNDARY + n_dynamic], order)
    # inside a block the particles stay in order (their cache lines together)
    whole = n_dynamic // SPREAD_BLOCK * SPREAD_BLOCK
    assert np.all(np.diff(order[:whole].reshape(-1, SPREAD_BLOCK), axis=1) == 1)
    if n_dynamic >= 60 * SPREAD_BLOCK:
        # each half of the turns (one thread of two) takes about half its particles from each
        # half of the range: in cell order the halves are two regions of space
        first_half = order[: n_dynamic // 2] < N_BOUNDARY + n_dynamic // 2
        assert 0.4 <= first_half.mean() <= 0.6
        for q in np.array_split(order, 4):  # and for four threads
            hist = np.histogram(q, bins=4, range=(N_BOUNDARY, N_BOUNDARY + n_dynamic))[0] / len(q)
            assert hist.min() >= 0.15, hist


def test_spread_only_where_the_threads_parts_are_unequal(state):
    particles = ti.field(ti.i32, CAPACITY)
    runs = ti.field(ti.i32, CAPACITY)
    n_dynamic = 20 * SPREAD_BLOCK
    state.n_boundary = N_BOUNDARY
    state.n = N_BOUNDARY + n_dynamic
    phase = np.full(CAPACITY, LIQUID, np.int32)
    state.phase.from_numpy(phase)
    assert not state.choose_loop_order(2)  # all liquid: natural order
    _orders(state, particles, runs)
    np.testing.assert_array_equal(particles.to_numpy()[:n_dynamic], np.arange(N_BOUNDARY, N_BOUNDARY + n_dynamic))
    phase[N_BOUNDARY : N_BOUNDARY + n_dynamic // 2] = SOLID  # a half-solid block: one thread would idle
    state.phase.from_numpy(phase)
    assert not state.choose_loop_order(1)  # one thread: nothing to balance
    assert state.choose_loop_order(2)
    state.n = N_BOUNDARY + n_dynamic - 5  # a change of count (removal) keeps the order, new blocks
    assert state.spread_on and state._spread[0] == (n_dynamic - 5) // SPREAD_BLOCK
    state.n = N_BOUNDARY + n_dynamic
    phase[N_BOUNDARY : N_BOUNDARY + n_dynamic] = SOLID
    state.phase.from_numpy(phase)
    assert not state.choose_loop_order(2)  # no liquid at all
