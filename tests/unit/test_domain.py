"""Particles that leave the domain are removed and counted, or stop the run with a diagnosis, as
the shot chooses; never clamped into the grid's edge cells."""

import numpy as np
import pytest


def _thrown(cube_shot, outside: str):
    """The paraffin cube (liquid, no walls, no gravity) thrown along +x at 2 m/s out of its 2 cm domain."""
    from solver import runtime
    from solver.simulate import Simulation

    runtime.init("cpu")
    shot = cube_shot("", temperature_c=60.0, phase="liquid", sound_speed=1.0)
    text = (
        shot.path.read_text()
        .replace('walls = "none"', f'walls = "none"\noutside = "{outside}"')
        .replace('phase = "liquid"', 'phase = "liquid"\nvelocity = [2.0, 0.0, 0.0]')
    )
    shot.path.write_text(text)
    from pipeline.shot import load_shot

    return Simulation(load_shot(shot.path), "cpu")


def test_leaving_particles_are_removed_and_counted(cube_shot):
    sim = _thrown(cube_shot, "remove")
    n0 = sim.state.n_dynamic
    sim.advance_to(0.05, 1)  # 10 cm: past the domain and its margin
    assert sim.state.n_dynamic == 0
    assert sim.stats()["left_domain"] == n0 == 216
    assert sim.frame_meta()["left_domain"] == n0


def test_a_particle_that_stays_is_not_removed(cube_shot):
    sim = _thrown(cube_shot, "remove")
    sim.advance_to(0.002, 1)  # 4 mm: still inside
    assert sim.state.n_dynamic == 216 and sim.stats()["left_domain"] == 0
    x = sim.state.position.to_numpy()[sim.state.n_boundary : sim.state.n]
    assert np.all(np.isfinite(x))


def test_stop_names_particle_and_position(cube_shot):
    from solver.simulate import ParticleLeftDomain

    sim = _thrown(cube_shot, "stop")
    with pytest.raises(ParticleLeftDomain, match=r"frame 1, substep \d+, particle id \d+: left the domain at"):
        sim.advance_to(0.05, 1)
