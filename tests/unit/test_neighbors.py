"""Neighbour search equals brute force on random points (open and periodic), and the
cell-order permutation keeps every particle's data together."""

import numpy as np
import pytest

from solver import runtime

runtime.init("cpu")
from solver.neighbors import NeighborGrid, brute_force_neighbors  # noqa: E402
from solver.state import ParticleState  # noqa: E402


def make_state(n_boundary, n_dynamic, h, seed, lo=0.0, hi=1.0):
    rng = np.random.default_rng(seed)
    n = n_boundary + n_dynamic
    arrays = {
        "position": rng.uniform(lo, hi, (n, 3)).astype(np.float32),
        "velocity": rng.standard_normal((n, 3)).astype(np.float32),
        "mass": np.ones(n, np.float32),
        "h": np.full(n, h, np.float32),
        "radius": np.full(n, h / 4, np.float32),
        "density": np.ones(n, np.float32),
        "temperature": np.zeros(n, np.float32),
        "phase": np.r_[np.full(n_boundary, 2), np.ones(n_dynamic)].astype(np.uint8),
        "split_level": np.zeros(n, np.uint8),
        "object": np.zeros(n, np.int16),
        "id": np.arange(n, dtype=np.int64),
        "normal": np.zeros((n, 3), np.float32),
    }
    arrays["h"][n_boundary::7] = h * 0.6  # mixed kernel sizes
    state = ParticleState(n + 10)
    state.load(arrays, n_boundary)
    return state, arrays


@pytest.mark.parametrize("periodic", [(False, False, False), (True, False, True)])
def test_equals_brute_force(periodic):
    h = 0.09
    state, arrays = make_state(300, 1700, h, seed=11)
    grid = NeighborGrid(state, (0, 0, 0), (1, 1, 1), h, periodic=periodic, max_neighbors=200)
    grid.build()
    counts = grid.neighbor_count.to_numpy()
    first = grid.first.to_numpy()
    lists = grid.neighbors.to_numpy()
    ref = brute_force_neighbors(
        arrays["position"].astype(np.float64), arrays["h"], 300, periodic=periodic, period=(1, 1, 1)
    )
    for k, i in enumerate(range(300, 2000)):
        got = set(lists[first[i] : first[i] + counts[i]].tolist())
        assert got == ref[k], f"particle {i}"
    assert sum(len(r) for r in ref) > 5000  # the test is not trivially empty
    # compact lists: the particles' slot ranges are disjoint and inside the pair array
    start, stop = first[300:2000], first[300:2000] + counts[300:2000]
    order = np.argsort(start, kind="stable")
    assert np.all(start[order][1:] >= stop[order][:-1])
    assert stop.max() <= grid.pair_capacity


def test_spread_order_builds_the_same_lists():
    from solver.state import SPREAD_BLOCK

    h = 0.1
    n_dynamic = 3 * SPREAD_BLOCK + 100  # three whole blocks to permute, and a partial one
    state, _ = make_state(300, n_dynamic, h, seed=3)
    lists = {}
    for spread in (False, True):
        grid = NeighborGrid(state, (0, 0, 0), (1, 1, 1), h, max_neighbors=200)  # no lists left from before
        state.set_loop_order(spread)
        assert state.spread_on == spread and int(state._spread[0]) == (3 if spread else 0)
        grid.build()
        first, count = grid.first.to_numpy(), grid.neighbor_count.to_numpy()
        nbrs = grid.neighbors.to_numpy()
        lists[spread] = [nbrs[first[i] : first[i] + count[i]].tolist() for i in range(300, 300 + n_dynamic)]
    assert lists[True] == lists[False]  # same neighbours in the same order, every particle
    assert sum(map(len, lists[True])) > 10 * n_dynamic


def test_a_rebuild_after_the_particles_moved_and_fewer_remain_equals_a_fresh_build():
    """A second build, after every particle moved and the count shrank (as after evaporation),
    gives the lists and cell counts of a grid that never built: nothing of the first is left."""
    h = 0.1
    state, arrays = make_state(300, 1700, h, seed=11)
    grid = NeighborGrid(state, (0, 0, 0), (1, 1, 1), h, max_neighbors=200)
    grid.build()
    rng = np.random.default_rng(12)
    moved = rng.uniform(0.0, 1.0, arrays["position"].shape).astype(np.float32)
    state.position.from_numpy(np.concatenate([moved, np.zeros((10, 3), np.float32)]))
    state.n = 1500
    grid.build()
    fresh = NeighborGrid(state, (0, 0, 0), (1, 1, 1), h, max_neighbors=200)
    fresh.build()

    def lists(g):
        first, count, nbrs = g.first.to_numpy(), g.neighbor_count.to_numpy(), g.neighbors.to_numpy()
        return [nbrs[first[i] : first[i] + count[i]].tolist() for i in range(300, 1500)]

    assert lists(grid) == lists(fresh)  # the same neighbours in the same order
    np.testing.assert_array_equal(grid.cell_count.to_numpy(), fresh.cell_count.to_numpy())
    assert grid.cell_count.to_numpy().sum() == 1500
    ref = brute_force_neighbors(moved[:1500].astype(np.float64), arrays["h"][:1500], 300)
    assert [set(x) for x in lists(grid)] == ref


def test_overflow_is_reported():
    from solver.neighbors import NeighborOverflow

    state, _ = make_state(0, 500, 0.5, seed=1)
    grid = NeighborGrid(state, (0, 0, 0), (1, 1, 1), 0.5, max_neighbors=8)
    with pytest.raises(NeighborOverflow, match="max_neighbors"):
        grid.build()


def test_reorder_keeps_rows_together():
    h = 0.1
    state, arrays = make_state(50, 950, h, seed=5)
    grid = NeighborGrid(state, (0, 0, 0), (1, 1, 1), h)
    grid.build()
    grid.reorder([state.position, state.velocity, state.id, state.h])
    ids = state.id.to_numpy()[:1000]
    pos = state.position.to_numpy()[:1000]
    vel = state.velocity.to_numpy()[:1000]
    assert sorted(ids.tolist()) == list(range(1000))
    np.testing.assert_array_equal(ids[:50], np.arange(50))  # boundary block untouched
    np.testing.assert_array_equal(pos, arrays["position"][ids])
    np.testing.assert_array_equal(vel, arrays["velocity"][ids])
    grid.build()
    flat = grid.particle_cell.to_numpy()[50:1000]
    assert np.all(np.diff(flat) >= 0)  # dynamic particles now in cell order


def _nudge(state, arrays, n_boundary, step, seed):
    """Every dynamic particle moved by up to `step` per axis (the boundary stays)."""
    rng = np.random.default_rng(seed)
    x = arrays["position"].copy()
    x[n_boundary:] += rng.uniform(-step, step, x[n_boundary:].shape).astype(np.float32)
    x = np.clip(x, 0.0, 0.999)
    state.position.from_numpy(np.concatenate([x, np.zeros((10, 3), np.float32)]))
    arrays["position"] = x
    return x


@pytest.mark.parametrize("periodic", [(False, False, False), (True, False, True)])
def test_skin_lists_equal_brute_force_until_a_particle_moves_half_the_skin(periodic):
    """With a Verlet skin the substeps' lists are the candidates filtered: exact after moves under
    half the skin (no new search), and a move past it searches again."""
    h, skin = 0.1, 0.3
    state, arrays = make_state(300, 1700, h, seed=21)
    grid = NeighborGrid(state, (0, 0, 0), (1, 1, 1), h, periodic=periodic, max_neighbors=200, skin=skin)
    for k in range(4):
        x = _nudge(state, arrays, 300, 0.2 * skin * h / np.sqrt(3), seed=k) if k else arrays["position"]
        grid.build()
        first, counts, nbrs = grid.first.to_numpy(), grid.neighbor_count.to_numpy(), grid.neighbors.to_numpy()
        ref = brute_force_neighbors(x.astype(np.float64), arrays["h"], 300, periodic=periodic, period=(1, 1, 1))
        assert [set(nbrs[first[i] : first[i] + counts[i]].tolist()) for i in range(300, 2000)] == ref
    assert grid.searches == 1 and grid.builds == 4  # three substeps served by the filter
    x = arrays["position"].copy()
    x[700] += np.float32(0.6 * skin * h)  # past half the skin (it was about 0.35 of it away)
    arrays["position"] = x
    state.position.from_numpy(np.concatenate([x, np.zeros((10, 3), np.float32)]))
    grid.build()
    assert grid.searches == 2
    state.n = 1900  # a count change (evaporation) searches again too
    grid.build()
    assert grid.searches == 3


@pytest.mark.parametrize("skin", [0.0, 0.3])
@pytest.mark.parametrize("periodic", [(False, False, False), (True, False, True)])
def test_occupied_query_equals_brute_force(periodic, skin):
    """The grid's point query (the air-ghost test: any particle but one within a radius of a
    point) agrees with brute force, for points inside, near and across the domain's faces; with a
    skin, also after the particles moved since the cells were searched."""
    import taichi as ti

    h, radius, exclude = 0.09, 0.03, 5
    state, arrays = make_state(300, 1700, h, seed=3)
    grid = NeighborGrid(state, (0, 0, 0), (1, 1, 1), h, periodic=periodic, max_neighbors=200, skin=skin)
    grid.build()
    if skin:
        _nudge(state, arrays, 0, 0.45 * skin * h / np.sqrt(3), seed=9)  # boundary particles too: the
        grid.build()  # query sees every particle, so all of them must be where they now are
        assert grid.searches == 1
    points = np.random.default_rng(1).uniform(-0.05, 1.05, (3000, 3)).astype(np.float32)
    query = ti.Vector.field(3, ti.f32, len(points))
    query.from_numpy(points)
    found = ti.field(ti.i32, len(points))

    @ti.kernel
    def ask():
        for m in query:
            found[m] = grid.occupied(grid.wrap(query[m]), radius, exclude)

    ask()
    pos = arrays["position"].astype(np.float64)
    ref = np.zeros(len(points), np.int32)
    for m, x in enumerate(points.astype(np.float64)):
        r = x - pos
        for a in range(3):
            if periodic[a]:
                r[:, a] -= np.round(r[:, a])
        d = np.linalg.norm(r, axis=1)
        d[exclude] = np.inf
        ref[m] = int((d < radius).any())
    np.testing.assert_array_equal(found.to_numpy(), ref)
    assert 0.05 < ref.mean() < 0.5  # both answers occur
    if skin:  # every particle, queried where it now is: found, though many left their searched cell
        at = ti.Vector.field(3, ti.f32, 2000)
        at.from_numpy(arrays["position"])
        hit = ti.field(ti.i32, 2000)

        @ti.kernel
        def ask_at():
            for m in at:
                hit[m] = grid.occupied(at[m], 1e-4, -1)

        ask_at()
        assert hit.to_numpy().all()
