"""Relaxed seeding (solver/relaxation.py, `seeding = { method = "relaxed" }`): the lattice's count,
inside the shape and clear of colliders, no lattice left (positions modulo the spacing spread
evenly, no pair much closer than the spacing), rest density kept, and deterministic."""

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from pipeline.shot import load_shot
from pipeline.shot.overrides import parse_override
from solver import seeding
from solver.layout import build_layout

SPACING = 0.004
SHOT = """
[shot]
name = "relaxed"
frames = [1001, 1002]
seed = 7

[domain]
min = [-0.06, 0.0, -0.06]
max = [0.06, 0.1, 0.06]
walls = "none"

[[objects]]
name = "wax"
material = "paraffin"
shape = { type = "cylinder", center = [0.0, 0.0285, 0.0], radius = 0.024, height = 0.05 }
spacing = 0.004
phase = "solid"
seeding = { method = "relaxed" }

[[colliders]]
name = "rod"
shape = { type = "cylinder", center = [0.0, 0.05, 0.0], radius = 0.004, height = 0.03 }

[[colliders]]
name = "plate"
shape = { type = "box", min = [-0.05, 0.0, -0.05], max = [0.05, 0.004, 0.05] }
"""


@pytest.fixture(scope="module")
def shot_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("relaxed") / "relaxed.toml"
    path.write_text(SHOT)
    return path


def _dynamic(shot):
    layout = build_layout(shot)
    nb = layout.n_boundary
    return {k: v[nb:] for k, v in layout.arrays.items()}


@pytest.fixture(scope="module")
def relaxed(shot_file):
    return _dynamic(load_shot(shot_file))


@pytest.fixture(scope="module")
def lattice(shot_file):
    return _dynamic(load_shot(shot_file, [parse_override('objects.0.seeding.method="lattice"')]))


def test_relaxed_keeps_the_lattices_count_inside_the_shape_and_clear_of_colliders(shot_file, relaxed, lattice):
    shot = load_shot(shot_file)
    x = relaxed["position"].astype(float)
    assert len(x) == len(lattice["position"])
    inside = -seeding.signed_distance(shot.spec.objects[0].shape, x)
    assert inside.min() >= 0.5 * SPACING * (1 - 1e-3)  # half a spacing in, as the lattice's centres
    for col in shot.spec.colliders:
        assert seeding.signed_distance(col.shape, x).min() >= 0.5 * SPACING * (1 - 1e-3)


def _phase_spread(x: np.ndarray) -> float:
    """Largest deviation from even of the positions modulo the spacing (10 bins per axis, x and z)."""
    worst = 0.0
    for axis in (0, 2):
        counts, _ = np.histogram(np.mod(x[:, axis] / SPACING, 1.0), 10, (0.0, 1.0))
        worst = max(worst, float(np.abs(counts / counts.mean() - 1.0).max()))
    return worst


def test_no_lattice_is_left(relaxed, lattice):
    assert _phase_spread(lattice["position"]) > 5.0  # the lattice: every point in one bin
    assert _phase_spread(relaxed["position"]) < 0.3
    x = relaxed["position"].astype(float)
    nearest = cKDTree(x).query(x, 2)[0][:, 1] / SPACING
    assert nearest.min() > 0.7 and 0.9 < nearest.mean() < 1.05


def _solid_sums(everything: np.ndarray, at: np.ndarray, h: float) -> np.ndarray:
    """Σ_j W(r_ij, h) over every particle, at the points `at`: in an all-solid neighbourhood every
    neighbour (solid or boundary) carries the particle's own mass, so ρ_i = m_i × this."""
    return np.array(
        [
            seeding.kernel_w("mcg03", np.linalg.norm(everything[n] - xi, axis=1), h).sum()
            for xi, n in zip(at, cKDTree(everything).query_ball_point(at, h))
        ]
    )


def test_no_relaxed_particle_starts_compressed_and_the_interior_is_near_rest_density(shot_file):
    shot = load_shot(shot_file)
    layout = build_layout(shot)
    x, nb = layout.arrays["position"].astype(float), layout.n_boundary
    mass, h = layout.arrays["mass"][nb:].astype(float), float(layout.arrays["h"][nb])
    mine = x[nb:]
    density = mass * _solid_sums(x, mine, h)
    rest = shot.materials["wax"].density
    deep = -seeding.signed_distance(shot.spec.objects[0].shape, mine) > h
    assert density.max() <= rest * (1 + 1e-4)  # nothing compressed: a melting particle has room
    assert abs(density[deep].mean() / rest - 1.0) < 0.015
    assert np.ptp(mass) / mass.mean() < 0.2  # masses vary by the packing's density sums, a few %


def test_relaxed_seeding_is_deterministic_and_follows_the_seed(shot_file, relaxed):
    again = _dynamic(load_shot(shot_file))
    assert np.array_equal(again["position"], relaxed["position"]) and np.array_equal(again["mass"], relaxed["mass"])
    other = _dynamic(load_shot(shot_file, [parse_override("shot.seed=8")]))
    assert not np.allclose(other["position"], relaxed["position"])


def test_relaxed_particles_beside_map_colliders_start_at_rest_density(shot_file):
    """With the rod and the plate as maps no boundary particle is in the sums: the maps' share
    ρ0 Φ stands in their place, and the masses are calibrated with it (layout.calibrate_relaxed).
    The masses are the solver's, Φ the assembled maps' own sample; the sums are the solid's, as in
    the test above."""
    from solver.simulate import Simulation

    maps = [parse_override(f'colliders.{k}.boundary="map"') for k in (0, 1)]
    shot = load_shot(shot_file, [*maps, parse_override('solver.scheme="dfsph"')])
    sim = Simulation(shot, "cpu")
    s = sim.state
    assert s.n_boundary == 0
    x, mass = s.position.to_numpy()[: s.n].astype(float), s.mass.to_numpy()[: s.n].astype(float)
    h = float(s.h.to_numpy()[0])
    phi = sim.ctx.walls.share_at(x, h)
    rest = shot.materials["wax"].density
    density = mass * _solid_sums(x, x, h) + rest * phi
    beside = phi > 0.05  # the particles the maps reach
    assert beside.sum() > 100
    assert density.max() <= rest * (1 + 1e-4), density.max()  # without the maps' Φ: 7 % over
    assert abs(np.median(density[beside]) / rest - 1.0) < 0.015
