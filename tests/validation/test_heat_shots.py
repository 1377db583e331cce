"""The shipped heat shots do what they say (short runs through the solver)."""

from pathlib import Path

import numpy as np
import pytest

from pipeline.shot import load_shot
from pipeline.shot.overrides import parse_override

SHOTS = Path(__file__).resolve().parents[2] / "shots"


def test_wax_block_melts_from_the_lit_side_and_runs_down():
    from solver import runtime
    from solver.simulate import Simulation

    runtime.init("cpu")
    # the preview profile: the final one (32k particles) is the hero shot, not a test
    sim = Simulation(load_shot(SHOTS / "wax_block_lamp.toml", [parse_override("shot.profile=preview")]), "cpu")
    s = sim.state
    x0 = dict(zip(s.id.to_numpy()[: s.n].tolist(), s.position.to_numpy()[: s.n]))
    fps = sim.shot.spec.shot.fps
    sim.advance_to(18 / fps, 1018)
    ids = s.id.to_numpy()[s.n_boundary : s.n]
    phase = s.phase.to_numpy()[s.n_boundary : s.n]
    pos = s.position.to_numpy()[s.n_boundary : s.n]
    liquid = phase == 1
    assert liquid.sum() > 20
    start = np.array([x0[i] for i in ids[liquid]])
    assert (start[:, 0] > 0.0).all()  # every molten particle started on the lamp's (+x) half
    assert pos[liquid, 1].min() < start[:, 1].min() - 0.005  # the melt has run down
    assert (
        sim.stats()["phase_change"]["melted"]
        == liquid.sum() + sim.stats()["phase_change"]["evaporated"] - sim.stats()["phase_change"]["solidified"]
    )


@pytest.mark.slow
def test_the_lit_block_at_final_resolution_throws_no_melt_out():
    """The final lamp shot (32k particles, relaxed) to frame 1038: its melt runs at 0.2-0.4 m/s and
    stays in the tank. Before DFSPH's factor was bounded, three particles had been thrown out of it
    by then, at up to 3.0 m/s (38 by frame 1048): a liquid particle among the solid and table
    particles at their kernel tails had α 2,600× a full neighbourhood's."""
    from solver import runtime
    from solver.simulate import Simulation
    from solver.state import LIQUID

    runtime.init("cpu")
    sim = Simulation(load_shot(SHOTS / "wax_block_lamp.toml"), "cpu")
    s, fps = sim.state, sim.shot.spec.shot.fps
    fastest = 0.0
    for frame in range(1002, 1039):
        sim.advance_to((frame - 1001) / fps, frame)
        liquid = s.phase.to_numpy()[s.n_boundary : s.n] == LIQUID
        speed = np.linalg.norm(s.velocity.to_numpy()[s.n_boundary : s.n][liquid], axis=1)
        fastest = max(fastest, float(speed.max(initial=0.0)))
    assert sim.left_domain == 0
    assert fastest < 1.0, fastest  # measured 0.53 m/s
