"""The pre-render steps on cache arrays: radii by mass, seed ellipsoids, Yu & Turk anisotropy."""

import cases
import numpy as np
import pytest

from pipeline.shot.render import SplatSpec
from render.anisotropy import yu_turk_ellipsoids
from render.splat_shapes import render_radii, seed_ellipsoids


def test_split_particles_draw_smaller():
    arrays = cases.thread_with_split_levels()
    r = render_radii(arrays, SplatSpec(radius_scale=1.0))
    level = arrays["split_level"]
    liquid = arrays["phase"] == 1
    r0 = r[liquid & (level == 0)].mean()
    for k in (1, 2, 3):  # each split halves the mass: r shrinks by 2^(-1/3)
        assert r[liquid & (level == k)].mean() == pytest.approx(r0 / 2 ** (k / 3), rel=1e-3)
    assert r0 == pytest.approx(cases.SPACING / 2, rel=1e-3)


def plane_of_points(n=13, s=0.004):
    g = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 2) * s
    return np.column_stack([g[:, 0], np.zeros(len(g)), g[:, 1]])


def test_anisotropy_flattens_along_the_normal_of_a_sheet():
    x = plane_of_points()
    n = len(x)
    spec = SplatSpec(shape="anisotropic", position_smoothing=0.0, min_neighbours=10)
    radii = np.full(n, 0.002)
    centres, axes = yu_turk_ellipsoids(x, radii, np.full(n, 0.012), spec)
    middle = np.argmin(np.linalg.norm(x - x.mean(0), axis=1))
    lengths = np.linalg.norm(axes[middle], axis=1)
    shortest = axes[middle][np.argmin(lengths)] / lengths.min()
    assert abs(shortest[1]) == pytest.approx(1.0, abs=1e-4)  # along the sheet's normal (Y)
    assert lengths.max() / lengths.min() == pytest.approx(spec.k_r, rel=1e-3)  # capped at k_r
    assert np.prod(lengths) == pytest.approx(0.002**3, rel=1e-3)  # volume kept
    assert np.allclose(centres, x, atol=1e-7)


def test_anisotropy_is_isotropic_below_the_neighbour_threshold():
    x = plane_of_points(n=3)  # 9 points: fewer than 25 neighbours
    centres, axes = yu_turk_ellipsoids(x, np.full(9, 0.002), np.full(9, 0.02), SplatSpec())
    assert np.allclose(np.linalg.norm(axes, axis=2), 0.002, rtol=1e-5)


def test_seed_ellipsoids_stretch_along_the_flow_and_rest_as_spheres():
    arrays = cases.thread_with_split_levels()
    spec = SplatSpec(shape="ellipsoid")
    radii = render_radii(arrays, spec)
    axes = seed_ellipsoids(arrays, radii, spec)
    lengths = np.linalg.norm(axes, axis=2)
    moving = np.linalg.norm(arrays["velocity"], axis=1) > 0
    long_axis = axes[moving, 0] / lengths[moving, 0:1]
    assert np.all(np.abs(long_axis[:, 1]) > 0.99)  # the thread falls along -Y
    assert np.all(lengths[moving, 0] > 1.5 * lengths[moving, 1])
    assert np.allclose(lengths[~moving], radii[~moving, None], rtol=1e-5)  # at rest: spheres
    assert np.allclose(np.prod(lengths, axis=1), radii**3, rtol=1e-4)  # volume kept


def test_neighbour_pairs_match_brute_force_with_per_particle_radii():
    from render.neighbours import neighbour_pairs

    rng = np.random.default_rng(4)
    x = rng.uniform(0, 0.05, (300, 3))
    radius = rng.uniform(0.004, 0.012, 300)
    radius[::7] = -1.0  # no pairs of their own, still neighbours of others
    pairs = neighbour_pairs(x, radius)
    d = np.linalg.norm(x[None, :, :] - x[:, None, :], axis=2)
    want = (d <= radius[:, None]) & ~np.eye(300, dtype=bool)
    got = np.zeros_like(want)
    got[pairs.i, pairs.j] = True
    assert len(pairs.i) == want.sum() and np.array_equal(got, want)
    assert np.allclose(pairs.offset.T, x[pairs.j] - x[pairs.i]) and np.allclose(pairs.dist, d[pairs.i, pairs.j])
    assert np.array_equal(pairs.count(), want.sum(1))
    w = rng.uniform(size=len(pairs.i))
    expect = np.zeros((300, 2))
    np.add.at(expect, pairs.i, np.stack([w * pairs.offset[0], w * pairs.offset[1] * pairs.offset[2]], 1))
    assert np.allclose(pairs.weighted_sum(w, (0,), (1, 2)), expect)


@pytest.mark.parametrize("spread", [False, True])
def test_interior_mask_keeps_every_particle_next_to_an_empty_cell(spread):
    """Both the dense grid and (for spread-out particles) the sorted keys give the same answer."""
    from render.splat_shapes import interior_mask

    s = 0.004
    g = np.stack(np.meshgrid(*[np.arange(5)] * 3, indexing="ij"), -1).reshape(-1, 3)
    x = (g + 0.5) * s
    if spread:  # a far-away particle makes the box too sparse for a dense grid
        x = np.vstack([x, [[10.0, 10.0, 10.0]]])
    inside = interior_mask(x, s)
    expect = np.all((g >= 1) & (g <= 3), axis=1)  # the 3x3x3 core of the 5x5x5 block
    assert np.array_equal(inside[:125], expect)
    if spread:
        assert not inside[125]
