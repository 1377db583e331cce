"""The shipped heat shots do what they say (short runs through the solver)."""

from pathlib import Path

import numpy as np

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
