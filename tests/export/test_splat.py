"""The splat: mass-conserving, density in kg/m^3, mass-weighted temperature and velocity."""

import numpy as np
import pytest

from render.export.splat import SplatTooLarge, splat

DX = 0.004
RHO = 900.0


def lattice(n: int, spacing: float, shift: float = 0.0) -> np.ndarray:
    g = np.arange(n) * spacing + shift
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)


def test_mass_is_conserved_for_scattered_particles_of_mixed_support():
    rng = np.random.default_rng(3)
    n = 3000
    position = rng.normal(0.0, 0.02, (n, 3))
    mass = rng.uniform(1e-6, 1e-4, n)
    h = rng.choice([0.3 * DX, DX, 2 * DX, 3.5 * DX], n)  # below the voxel size too
    block = splat(position, mass, h, DX, chunk_entries=20_000)  # several batches
    assert block.mass == pytest.approx(mass.sum(), rel=1e-6)
    assert (block.density >= 0).all()


@pytest.mark.parametrize("shift", [0.0, 0.3 * DX, 0.5 * DX])
def test_a_uniform_lattice_gives_its_density_inside(shift):
    position = lattice(16, DX, shift)
    mass = np.full(len(position), RHO * DX**3)  # one particle per voxel volume
    block = splat(position, mass, np.full(len(position), 2 * DX), DX)
    inner = block.density[6:-6, 6:-6, 6:-6]
    np.testing.assert_allclose(inner, RHO, rtol=1e-5)


def test_temperature_and_velocity_are_mass_weighted_means():
    position = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    mass = np.array([1.0, 3.0])
    block = splat(
        position,
        mass,
        np.full(2, 2 * DX),
        DX,
        temperature=np.array([300.0, 400.0]),
        velocity=np.array([[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]]),
    )
    filled = block.density > 0
    np.testing.assert_allclose(block.temperature[filled], 375.0, rtol=1e-6)
    np.testing.assert_allclose(block.velocity[filled], np.broadcast_to([0.25, 1.5, 0.0], (filled.sum(), 3)), rtol=1e-6)
    assert (block.temperature[~filled] == 0).all() and (block.velocity[~filled] == 0).all()


def test_the_kernel_reaches_the_support_and_falls_off():
    block = splat(np.array([[0.0, 0.0, 0.0]]), np.array([1.0]), np.array([2 * DX]), DX)
    origin = np.array(block.origin)
    centre = tuple(-origin)  # voxel index 0 sits at -origin in the block
    assert block.density[centre] == block.density.max()
    filled = np.argwhere(block.density > 0) + origin
    r = np.arange(-3, 4)
    cube = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    inside = cube[(cube**2).sum(1) < 4]  # voxel centres closer than h = 2 dx (q < 1)
    assert sorted(map(tuple, filled)) == sorted(map(tuple, inside))
    distance = np.sqrt(((np.argwhere(block.density > 0) + origin) ** 2).sum(1))
    values = block.density[block.density > 0]
    assert (np.diff(values[np.argsort(distance)]) <= 1e-9).all()  # falls off with distance


def test_no_particles_give_an_empty_block():
    block = splat(np.zeros((0, 3)), np.zeros(0), np.zeros(0), DX, temperature=np.zeros(0), velocity=np.zeros((0, 3)))
    assert block.density.size == 0 and block.mass == 0.0 and block.velocity.shape == (0, 0, 0, 3)


def test_a_box_too_large_names_the_fix():
    with pytest.raises(SplatTooLarge, match="voxel_size"):
        splat(np.array([[0.0, 0.0, 0.0], [10.0, 10.0, 10.0]]), np.ones(2), np.full(2, DX), DX)
