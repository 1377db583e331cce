"""Surface tension and adhesion (Akinci et al. 2013; solver/terms/surface_tension.py): coefficients from
the material, a cube of melt rounding in zero gravity, a melt drawn to a wall it nearly touches."""

import math

import numpy as np
import pytest
from cpu_sim import dynamic, simulation


def roundness(x):
    """Largest over mean distance from the centroid: 1.52 for this lattice cube, about 1.2 for a ball."""
    r = np.linalg.norm(x - x.mean(0), axis=1)
    return float(r.max() / r.mean())


def test_coefficients_follow_the_irving_kirkwood_integrals():
    """γ and β reproduce σ and σ (1 + cos θ) through the integrals the docstring states, by quadrature
    on a fine grid (independent of the module's own integration)."""
    from solver.terms import surface_tension as st

    x = np.linspace(0.0, 1.0, 400001)
    c = np.array([st.cohesion_shape(v) for v in x[::100]])
    a = np.array([st.adhesion_shape(v) for v in x[::100]])
    xs = x[::100]
    sigma, rho0, theta = 0.027, 900.0, 20.0
    cohesion = math.pi / 8 * rho0**2 * st.cohesion_coefficient(sigma, rho0) * 32 / math.pi * np.trapezoid(xs**4 * c, xs)
    adhesion = math.pi / 4 * rho0**2 * st.adhesion_coefficient(sigma, theta, rho0) * np.trapezoid(xs**4 * a, xs)
    assert cohesion == pytest.approx(sigma, rel=1e-3)
    assert adhesion == pytest.approx(sigma * (1 + math.cos(math.radians(theta))), rel=1e-3)
    assert st.cohesion_shape(0.1) < 0 < st.cohesion_shape(0.5)  # the repulsive core, then attraction


@pytest.mark.parametrize("with_term", [False, True])
def test_a_cube_of_melt_rounds_in_zero_gravity_and_keeps_its_momentum(cube_shot, with_term):
    extra = "[terms.viscosity]\nviscosity = 0.1\n" + ("[terms.surface_tension]\n" if with_term else "")
    sim = simulation(cube_shot(extra, temperature_c=70.0, phase="liquid", sound_speed=1.0))
    n0 = sim.state.n
    start = roundness(dynamic(sim, "position"))
    sim.advance_to(0.2, 1)
    x, v, m = dynamic(sim, "position"), dynamic(sim, "velocity"), dynamic(sim, "mass")
    assert sim.state.n == n0  # nothing thrown off
    assert np.abs((m[:, None] * v).sum(0)).max() < 1e-6 * m.sum()  # pair forces: momentum kept
    if with_term:
        assert roundness(x) < 1.3 < start
    else:
        assert roundness(x) == pytest.approx(start, abs=0.01)


WALL = """
[[colliders]]
name = "wall"
shape = { type = "box", min = [0.0, 0.0, 0.0], max = [0.0025, 0.02, 0.02] }
"""


def test_adhesion_draws_a_melt_onto_a_wall_it_nearly_touches(cube_shot):
    """The cube's face lies under one spacing off a wall, in zero gravity. Without adhesion the
    wall's ghost density pushes it off; with adhesion its centroid moves toward the wall."""
    moved = {}
    for with_term in (False, True):
        extra = WALL + "[terms.viscosity]\nviscosity = 0.1\n" + ("[terms.adhesion]\n" if with_term else "")
        sim = simulation(cube_shot(extra, temperature_c=70.0, phase="liquid", sound_speed=1.0))
        x0 = dynamic(sim, "position")[:, 0].mean()
        sim.advance_to(0.1, 1)
        moved[with_term] = float(dynamic(sim, "position")[:, 0].mean() - x0)
    assert moved[False] > 0.0 > -1e-4 > moved[True], moved  # measured +0.26 mm and -0.15 mm
