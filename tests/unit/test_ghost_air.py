"""Air ghosts fill the support's deficit and never more: a free-surface particle that drifts a
quarter spacing off its lattice site sees every reflection land between sites at once, which
uncapped read as a sudden compression (the pressure kick that threw corner particles out)."""

from pathlib import Path

import numpy as np

from pipeline.shot import load_shot

TINY = Path(__file__).resolve().parents[1] / "shots" / "tiny_drop.toml"


def test_air_ghosts_never_compress_a_drifted_surface_particle():
    from solver.simulate import Simulation

    sim = Simulation(load_shot(TINY), "cpu")
    s = sim.state
    pos = s.position.to_numpy()
    dyn = np.arange(s.n_boundary, s.n)
    top = dyn[np.argmax(pos[dyn, 1] - 0.01 * np.abs(pos[dyn, 0] + 0.025) - 0.01 * np.abs(pos[dyn, 2]))]
    spacing = 0.008
    pos[top, 0] += 0.3 * spacing  # every reflection 0.6 spacing off the lattice
    s.position.from_numpy(pos)
    sim.scheme.build_and_density()
    rho = float(s.density.to_numpy()[top])
    assert rho <= 1000.0 * (1 + 1e-5), rho  # the air filled the deficit, it did not compress
    assert rho > 950.0, rho  # and it did fill it (a free-surface particle alone is ~40 % short)
