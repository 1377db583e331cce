"""The SPlisHSPlasH peer's dam-break scene is tallow's case: the same lattice, water and XSPH."""

import math
from pathlib import Path

from pipeline.bench.peer import RADIUS, peer_case
from pipeline.shot import load_shot
from pipeline.splishsplash import dambreak_scene

ROOT = Path(__file__).resolve().parents[2]


def test_the_peer_runs_the_water_and_xsph_of_tallows_shot():
    shot = load_shot(ROOT / "shots" / "dambreak_28k_dfsph.toml").spec
    (row,) = shot.objects[0].material_overrides.viscosity_table
    nu, xsph = peer_case("28k")
    assert nu == row[1] / 1000.0  # water's 0.01 Pa s as ν: the peer's "Standard" viscosity takes ν, not μ
    assert xsph == shot.terms.xsph.epsilon


def test_the_peer_block_places_tallows_lattice():
    """The peer fills round(width / 2r) − 1 particles an axis from 2r inside its block's corner: the
    block widened by r gives the cell centres of the case's block, width / 2r an axis."""
    r = RADIUS["28k"]
    (block,) = dambreak_scene(r, "dfsph", "box.obj")["FluidBlocks"]
    lo, hi = (-0.8, 0.0, -0.3), (-0.2, 1.2, 0.3)
    for a, b, start, end in zip(lo, hi, block["start"], block["end"]):
        count = round((end - start) / (2 * r)) - 1
        assert count == round((b - a) / (2 * r))  # 25, 50, 25: tallow's 31,250
        assert math.isclose(start + 2 * r, a + r)  # the first particle at the first cell centre
