"""The implicit viscosity's warm start (Weiler et al. 2018): CG from v* + the last substep's viscous
change reaches the same flow in fewer iterations than CG from v*."""

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"
SPACING = 0.008  # the tiny drop's


@pytest.fixture(scope="module")
def settling_block(tmp_path_factory):
    """The tiny drop at 200 Pa·s under DFSPH: it lands by frame 1005 and settles, where each
    substep's viscous change is much like the last."""
    text = TINY.read_text()
    assert 'kernel = "cubic"' in text and "[terms.viscosity]\n" in text
    text = text.replace('kernel = "cubic"', 'kernel = "cubic"\nscheme = "dfsph"').replace(
        "[terms.viscosity]\n", '[terms.viscosity]\nviscosity = 200.0\nmethod = "implicit"\n'
    )
    path = tmp_path_factory.mktemp("settling") / "settling.toml"
    path.write_text(text)
    return path


def _run(path, warm: bool):
    """CG iterations over frames 7-12 (after the landing), positions by id at frame 12."""
    from pipeline.shot import load_shot
    from pipeline.shot.overrides import parse_override
    from solver import runtime
    from solver.simulate import Simulation

    runtime.init("cpu")
    shot = load_shot(path, [parse_override(f"terms.viscosity.warm_start={str(warm).lower()}")])
    sim = Simulation(shot, "cpu")
    (visc,) = (t for t in sim.terms if t.name == "viscosity")
    fps = shot.spec.shot.fps
    for f in range(1, 13):
        if f == 7:
            before = visc.cg_stats["iterations"]
        sim.advance_to(f / fps, 1001 + f)
    s = sim.state
    assert visc.cg_stats["unconverged"] == 0
    order = np.argsort(s.id.to_numpy()[: s.n])
    return visc.cg_stats["iterations"] - before, s.position.to_numpy()[: s.n][order]


def test_the_warm_start_reaches_the_same_flow_in_fewer_iterations(settling_block):
    warm_iterations, warm_x = _run(settling_block, True)
    cold_iterations, cold_x = _run(settling_block, False)
    # measured 1,235 against 1,545 (0.80); the thread shot's solves go from 85-95 to 42-54
    assert warm_iterations <= 0.85 * cold_iterations, (warm_iterations, cold_iterations)
    # both stop at the same residual: the particles end within 1 % of a spacing (measured 0.2 %)
    assert np.abs(warm_x - cold_x).max() <= 0.01 * SPACING


def test_a_warm_start_on_the_explicit_force_is_refused(tmp_path, capsys):
    from pipeline.cli import main

    path = tmp_path / "explicit_warm.toml"
    text = TINY.read_text()
    assert "[terms.viscosity]\n" in text
    path.write_text(text.replace("[terms.viscosity]\n", "[terms.viscosity]\nwarm_start = true\n"))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    assert "explicit_warm.toml" in err and "terms.viscosity" in err and "warm_start" in err
