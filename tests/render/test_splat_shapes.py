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


@pytest.mark.parametrize("width", [None, 4])  # 4: every block overflows and is asked again wider
def test_neighbourhoods_match_brute_force_with_per_particle_radii(monkeypatch, width):
    from render import neighbours

    if width is not None:
        monkeypatch.setattr(neighbours, "FIRST_WIDTH", width)
    rng = np.random.default_rng(4)
    n = 400
    x = rng.uniform(0, 0.03, (n, 3))
    x[1] = x[0]  # a duplicate position: still a neighbour, never itself
    radius = rng.uniform(0.004, 0.012, n)
    rows = np.flatnonzero(rng.uniform(size=n) < 0.7)
    hoods = neighbours.neighbourhoods(x, radius, rows)
    d = np.linalg.norm(x[None, :, :] - x[:, None, :], axis=2)
    want = (d <= radius[:, None]) & ~np.eye(n, dtype=bool)
    want[np.setdiff1d(np.arange(n), rows)] = False
    got = np.zeros_like(want)
    i, j = hoods.pairs()
    got[i, j] = True
    assert len(i) == want.sum() > 8 * len(rows) and np.array_equal(got, want)
    assert np.allclose(hoods.offset[hoods.valid], x[j] - x[i]) and np.allclose(hoods.dist[hoods.valid], d[i, j])
    assert np.array_equal(hoods.count(), want[rows].sum(1))
    assert not hoods.offset[~hoods.valid].any() and not hoods.dist[~hoods.valid].any()


def test_yu_turk_covariance_matches_the_brute_force_sum():
    from render.anisotropy import weighted_covariance
    from render.neighbours import neighbourhoods

    rng = np.random.default_rng(5)
    n = 500
    x = rng.uniform(0, 0.04, (n, 3)) * np.array([1.0, 0.3, 1.0])  # flattened: anisotropic neighbourhoods
    search = rng.uniform(0.006, 0.01, n)
    rows = np.arange(0, n, 3)
    mean, cov = weighted_covariance(neighbourhoods(x, search, rows), search)
    for k, i in enumerate(rows):
        d = np.linalg.norm(x - x[i], axis=1)
        w = np.where(d <= search[i], 1.0 - (d / search[i]) ** 3, 0.0)  # the particle itself: weight 1
        xw = (w[:, None] * x).sum(0) / w.sum()
        c = (w[:, None, None] * (x - xw)[:, :, None] * (x - xw)[:, None, :]).sum(0) / w.sum()
        assert np.allclose(mean[k], xw - x[i], rtol=1e-5, atol=1e-12)
        assert np.allclose(cov[k], c, rtol=1e-5, atol=1e-5 * np.abs(c).max())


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
