"""Colliders as volume maps (solver/collider_map.py): the map against an independent quadrature
of a box (flat face, edge, corner), rotation, the disk cache, and the boundary in the density."""

import numpy as np
import pytest
import taichi as ti

from pipeline.shot.model import ColliderSpec
from solver import collider_map, wall_map
from solver.kernels import KernelSet
from solver.seeding import kernel_w

H = 0.05  # support (m)
LO, HI = (0.0, 0.0, 0.0), (0.3, 0.1, 0.3)


@pytest.fixture(scope="module")
def cpu():
    from solver import runtime

    runtime.init("cpu")
    return "cpu"


def _box(**extra):
    return ColliderSpec(name="b", shape={"type": "box", "min": LO, "max": HI, **extra}).shape


def _maps(family: str, shape, offset: float = 0.0):
    k = KernelSet(family)
    return collider_map.ColliderMaps(k, [(shape, None, 0.0, 0.0, 293.15)], H, offset, wall_map.cached_tables(k)["half"])


def _probe(m):
    @ti.kernel
    def probe(x: ti.math.vec3) -> ti.math.vec4:
        phi, g = m.sample(x)
        return ti.math.vec4(phi, g[0], g[1], g[2])

    return lambda x: probe(ti.math.vec3(*x)).to_numpy()


def _direct(family: str, x, cells: int = 120) -> float:
    """∫ W over the box around x, cell by cell with each cell's exact share of the box (h / 60 cells)."""
    d = 2 * H / cells
    r = np.arange(-H, H, d) + d / 2
    X, Y, Z = np.meshgrid(r + x[0], r + x[1], r + x[2], indexing="ij")

    def share(a, lo, hi):
        return np.clip(np.minimum(a + d / 2, hi) - np.maximum(a - d / 2, lo), 0, None) / d

    inside = share(X, LO[0], HI[0]) * share(Y, LO[1], HI[1]) * share(Z, LO[2], HI[2])
    q = np.sqrt((X - x[0]) ** 2 + (Y - x[1]) ** 2 + (Z - x[2]) ** 2) / H
    w = kernel_w(family, q * H, H)
    return float((w * inside).sum() * d**3)


FLAT = ([0.15, 0.11, 0.15], [0.15, 0.09, 0.15], [0.15, 0.13, 0.15], [0.12, 0.117, 0.13], [0.15, 0.05, 0.15])
EDGE = ([0.01, 0.11, 0.15], [0.0125, 0.1125, 0.15], [0.0, 0.1125, 0.15], [0.29, 0.095, 0.2])
CORNER = ([-0.01, 0.11, -0.005], [0.005, 0.105, 0.01], [0.31, -0.005, 0.29])


@pytest.mark.parametrize("family", ["cubic", "mcg03"])
def test_map_matches_an_independent_quadrature(cpu, family):
    """Exact on a flat face (the plane part is the table's); at an edge or a corner the map reads
    low by up to 0.6 % / 1.5 % of the full support (the indicator's ramp, one quadrature cell wide,
    under-counts the cells an edge cuts)."""
    probe = _probe(_maps(family, _box()))
    for points, tol in ((FLAT, 3e-4), (EDGE, 6.5e-3), (CORNER, 1.5e-2)):
        for x in points:
            assert probe(x)[0] == pytest.approx(_direct(family, x), abs=tol), x


def test_cubic_gradient_is_the_maps_own(cpu):
    """For the cubic family ∫ ∇W is the gradient of ∫ W: compare with central differences."""
    probe = _probe(_maps("cubic", _box()))
    e = 1e-3
    for x in ([0.15, 0.11, 0.15], [0.15, 0.05, 0.0 - 0.01], [0.2, 0.12, 0.28]):
        g = probe(x)[1:]
        num = [(probe(np.add(x, d))[0] - probe(np.subtract(x, d))[0]) / (2 * e) for d in np.eye(3) * e]
        np.testing.assert_allclose(g, num, atol=0.03 / H)


def test_a_rotated_box_is_the_box_rotated(cpu):
    """The map of the box rotated 30° about z at a point equals the unrotated map at the point
    rotated back (the construction does not favour the grid's axes)."""
    from solver.seeding import rotation_matrix

    straight, turned = _probe(_maps("cubic", _box())), _probe(_maps("cubic", _box(rotate_deg=(0.0, 0.0, 30.0))))
    rot = rotation_matrix((0.0, 0.0, 30.0))
    c = (np.asarray(LO) + np.asarray(HI)) / 2
    # flat faces within 0.1 %, edges within the edge error of either map
    for x, tol in (
        ([0.15, 0.115, 0.15], 1e-3),
        ([0.15, 0.09, 0.2], 1e-3),
        ([0.02, 0.105, 0.1], 1.2e-2),
        ([0.29, 0.0, 0.15], 1.2e-2),
    ):
        y = (np.asarray(x) - c) @ rot.T + c  # the point carried with the box
        a, b = straight(x), turned(y)
        assert b[0] == pytest.approx(a[0], abs=tol), x
        np.testing.assert_allclose(b[1:], rot @ a[1:], atol=0.15 / H)


def test_maps_cached_on_disk_and_a_damaged_file_rebuilt(cpu, tmp_path, monkeypatch):
    monkeypatch.setenv("TALLOW_CACHE_DIR", str(tmp_path))
    k, shape = KernelSet("cubic"), _box()
    grid, first = collider_map.cached_map(k, shape, None, H, 0.05)
    (path,) = (tmp_path / "collider_maps").glob("box-*.npy")
    _, again = collider_map.cached_map(k, shape, None, H, 0.05)
    np.testing.assert_array_equal(first, again)
    _, other = collider_map.cached_map(k, shape, None, H, 0.0)  # another offset: another file
    assert len(list((tmp_path / "collider_maps").glob("box-*.npy"))) == 2 and not np.array_equal(first, other)
    path.write_bytes(b"not a map")
    _, rebuilt = collider_map.cached_map(k, shape, None, H, 0.05)
    np.testing.assert_array_equal(first, rebuilt)
    assert np.load(path, allow_pickle=False).shape == (*grid.dims, 8)


def test_friction_scales_only_the_tangential_drag(cpu):
    """The drag tensor and XSPH's share of a collider with α: normal part whole, tangential (1 − α)."""
    from solver.boundary_map import BoundaryMaps

    k = KernelSet("cubic")
    maps = BoundaryMaps(k, 8, 2.0, colliders=[(_box(), None, 0.25, 0.0, 293.15)], h=H)
    maps.enable_drag(2.0)

    @ti.kernel
    def drag(x: ti.math.vec3) -> ti.math.mat3:
        return maps.drag(x, H)

    d = drag(ti.math.vec3(0.15, 0.1 + H / 4, 0.15)).to_numpy()
    assert d[1, 1] < 0.0
    assert d[0, 0] == pytest.approx(0.75 * d[1, 1], rel=1e-4) and d[2, 2] == pytest.approx(0.75 * d[1, 1], rel=1e-4)
    assert abs(d[0, 1]) < 1e-6 * abs(d[1, 1])
    assert np.all(drag(ti.math.vec3(0.15, 0.1 + 1.1 * H, 0.15)).to_numpy() == 0.0)

    @ti.kernel
    def xsph(x: ti.math.vec3) -> ti.math.mat3:
        return maps.colliders.ghost_share(x)

    # XSPH's share: Φ with the same split (eq. 16's ghost velocity α v_T, the collider at rest)
    x = [0.15, 0.1 + H / 4, 0.15]
    phi = _probe(maps.colliders)(x)[0]
    np.testing.assert_allclose(np.diag(xsph(ti.math.vec3(*x)).to_numpy()), [0.75 * phi, phi, 0.75 * phi], rtol=1e-4)
