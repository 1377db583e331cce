"""Phase change: the hysteresis band below the melting point, and a normal for every particle
that sets (solver/terms/phase_change.py)."""

import numpy as np
import pytest
from cpu_sim import dynamic, simulation

MELTING_C = 55.0  # paraffin (materials.toml)


@pytest.mark.parametrize("latent", ["true", "false"])
def test_a_liquid_inside_the_band_stays_liquid_and_one_below_it_sets(cube_shot, latent):
    """With set_below = 0.5 K a liquid whose enthalpy puts it 0.3 K under T_m keeps flowing (no flip
    at T_m every step); one 0.8 K under sets on the first substep, with latent heat or without."""
    from solver.services.heat_budget import HeatBudget

    extra = f"[terms.phase_change]\nlatent_heat = {latent}\nset_below = 0.5\n"
    for kelvin_under, liquid in ((0.3, True), (0.8, False)):
        sim = simulation(cube_shot(extra, temperature_c=MELTING_C + 5.0, phase="liquid"))
        s = sim.state
        c = float(sim.service(HeatBudget).tables.specific_heat.to_numpy()[0])
        h = s.enthalpy.to_numpy()
        h[s.n_boundary : s.n] = -kelvin_under * c  # J/kg: the latent heat released, this far under T_m
        s.enthalpy.from_numpy(h)
        sim.advance_to(1.0e-3, 1)
        assert (dynamic(sim, "phase") == (1 if liquid else 0)).all(), (kelvin_under, latent)


def test_set_margin_of_a_cooling_contour_must_clear_the_band(cube_shot):
    from pipeline.shot import ShotError

    contour = (
        "[terms.shape_control]\n[[terms.shape_control.contours]]\nname = 'c'\n"
        "points = [[0.004, 0.01, 0.004], [0.016, 0.01, 0.004]]\nclosed = false\ncooling_rate = 5.0\n"
        "set_margin_k = 1.0\n[terms.phase_change]\nset_below = 2.0\n"
    )
    with pytest.raises(ShotError, match=r"contours\[0\]\.set_margin_k"):
        cube_shot(contour)


def test_a_particle_that_sets_among_liquid_gets_an_outward_normal(cube_shot):
    """A corner particle of a liquid cube sets alone: no solid of its own object around it, so its
    normal comes from the particles near it, pointing out of the cube, of unit length."""
    sim = simulation(cube_shot("[terms.phase_change]\nlatent_heat = false\n", temperature_c=70.0, phase="liquid"))
    s = sim.state
    x = dynamic(sim, "position")
    centre = x.mean(0)
    corner = int(np.argmax(np.linalg.norm(x - centre, axis=1)))
    h = s.enthalpy.to_numpy()
    h[s.n_boundary + corner] = -1.0e4  # J/kg: far under T_m
    s.enthalpy.from_numpy(h)
    corner_id = dynamic(sim, "id")[corner]
    sim.advance_to(1.0e-3, 1)
    corner = int(np.nonzero(dynamic(sim, "id") == corner_id)[0][0])  # the cell-order sort moves particles
    phase, normal = dynamic(sim, "phase"), dynamic(sim, "normal")
    assert phase[corner] == 0 and (np.delete(phase, corner) == 1).all()
    out = (x[corner] - centre) / np.linalg.norm(x[corner] - centre)
    assert np.linalg.norm(normal[corner]) == pytest.approx(1.0, abs=1e-5)
    assert normal[corner] @ out > 0.9


WALL = """
[[colliders]]
name = "wall"
shape = { type = "box", min = [0.0, 0.0, 0.0], max = [0.0035, 0.02, 0.02] }
"""


def test_a_particle_that_sets_against_a_wall_takes_the_walls_normal(cube_shot):
    """The middle particle of the liquid cube's face next to a wall sets alone: with no solid of its own
    object around, its normal is the wall's (+x, away from it), not the mixed colour field of the wall
    and the liquid around it."""
    sim = simulation(
        cube_shot(WALL + "[terms.phase_change]\nlatent_heat = false\n", temperature_c=70.0, phase="liquid")
    )
    s = sim.state
    x = dynamic(sim, "position")
    face = x[:, 0] < x[:, 0].min() + 1e-6
    middle = np.nonzero(face)[0][np.argmin(np.linalg.norm(x[face][:, 1:] - x[face][:, 1:].mean(0), axis=1))]
    h = s.enthalpy.to_numpy()
    h[s.n_boundary + middle] = -1.0e4
    s.enthalpy.from_numpy(h)
    middle_id = dynamic(sim, "id")[middle]
    sim.advance_to(1.0e-3, 1)
    middle = int(np.nonzero(dynamic(sim, "id") == middle_id)[0][0])  # the cell-order sort moves particles
    assert dynamic(sim, "phase")[middle] == 0
    assert dynamic(sim, "normal")[middle] @ np.array([1.0, 0.0, 0.0]) > 0.9
