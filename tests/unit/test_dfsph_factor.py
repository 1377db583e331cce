"""DFSPH's factor α is bounded by a multiple of a full neighbourhood's (`max_factor_ratio`): a liquid
particle among solids whose gradient sum nearly cancels is not thrown by the density solve."""

import textwrap

import numpy as np
import pytest
from cpu_sim import simulation

SPACING = 0.004


def block_shot(tmp_path, kernel: str, phase: str, overrides=()):
    """A paraffin cube of 7³ lattice particles under DFSPH, nothing else switched on."""
    from pipeline.shot import load_shot
    from pipeline.shot.overrides import parse_override

    path = tmp_path / f"block_{kernel}_{phase}.toml"
    path.write_text(
        textwrap.dedent(
            f"""\
            [shot]
            name = "block"
            frames = [1001, 1002]
            fps = 240

            [domain]
            min = [-0.03, -0.03, -0.03]
            max = [0.03, 0.03, 0.03]
            walls = "none"

            [[objects]]
            name = "block"
            material = "paraffin"
            shape = {{ type = "box", min = [-0.014, -0.014, -0.014], max = [0.014, 0.014, 0.014] }}
            spacing = {SPACING}
            phase = "{phase}"

            [solver]
            scheme = "dfsph"
            kernel = "{kernel}"

            [render]
            enabled = false

            [export.usd]
            enabled = false

            [export.vdb]
            enabled = false
            """
        )
    )
    return load_shot(path, [parse_override(o) for o in overrides])


def centre_index(sim) -> int:
    s = sim.state
    x = s.position.to_numpy()[s.n_boundary : s.n]
    return s.n_boundary + int(np.argmin(np.linalg.norm(x, axis=1)))


@pytest.mark.parametrize("kernel", ["mcg03", "cubic"])
def test_the_lattice_factor_is_the_solvers_inside_a_liquid_block(tmp_path, kernel):
    """The bound's reference, seeding.lattice_dfsph_factor, is the α the solver itself computes for a
    particle with a full neighbourhood (the poly6/spiky pair's dW/dr is not zero at r = 0: counting
    i itself made it 3.1× too small)."""
    from solver import seeding

    sim = simulation(block_shot(tmp_path, kernel, "liquid"))
    sim.scheme.prime()
    s, k = sim.state, centre_index(sim)
    support = float(sim.shot.spec.solver.support_factor)
    expected = seeding.lattice_dfsph_factor(kernel, support) * (float(s.h[k]) / support) ** 2
    assert float(s.dfsph_alpha[k]) == pytest.approx(expected, rel=1e-4)


def kicked_pocket(tmp_path, ratio: float) -> float:
    """The block's middle particle made liquid with 0.55 % more mass than its solid neighbours lend
    it (a standing over-density: the lamp's melt had 905 against 900) and moved a thousandth of a
    spacing off its site (a gradient sum near zero): its speed after one 1 ms substep."""
    from solver.state import LIQUID

    sim = simulation(block_shot(tmp_path, "mcg03", "solid", [f"solver.dfsph.max_factor_ratio={ratio}"]))
    s, k = sim.state, centre_index(sim)
    s.phase[k] = LIQUID
    s.mass[k] = float(s.mass[k]) * 1.0055
    s.position[k] = s.position[k] + np.array([1e-3 * SPACING, 0.0, 0.0], dtype=np.float32)
    sim.scheme.prime()
    sim.scheme.substep(1e-3)
    return float(np.linalg.norm(s.velocity[k].to_numpy()))


def test_a_liquid_particle_among_solids_is_not_thrown_by_the_density_solve(tmp_path):
    # unbounded, α is 1 / |Σ V ∇W|² (no liquid neighbour): measured 25 m/s in one substep
    assert kicked_pocket(tmp_path, 1e12) > 10.0
    # bounded at 4 × a full neighbourhood's α: measured 0.023 m/s
    assert kicked_pocket(tmp_path, 4.0) < 0.1
