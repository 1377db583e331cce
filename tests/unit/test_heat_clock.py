"""The heat clock ([solver] heat_step = "own"): the heat terms run on heat steps of their own, each
bounded by the heat limits and spanning several flow substeps. On the preview candle it takes fewer
heat steps than substeps, brings in the same heat as heating every substep, and a resumed run equals
the uninterrupted one. The case: the tiny drop (tests/shots/tiny_drop.toml) warm, cooling by
emission at its surface (conduction inside it), its WCSPH substeps far shorter than the heat limits."""

from pathlib import Path

import numpy as np
import pytest
from cpu_sim import dynamic, simulation

from pipeline.cache import CacheReader
from pipeline.cli import main
from pipeline.shot import load_shot
from pipeline.shot.overrides import parse_override
from solver.services.heat_budget import HeatBudget

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"
FRAMES = 4
WARM = [
    "objects.0.temperature_c=60.0",
    "objects.0.material_overrides.specific_heat=4.0",  # a thousandth of water's: kelvins in 4 frames
    "terms.emission.ambient_c=20.0",
    "terms.conduction.eta=0.1",
]


@pytest.fixture(scope="module")
def warm_drop(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("warm") / "warm_drop.toml"
    path.write_text(TINY.read_text())
    return path


def _shot(path: Path, heat_step: str):
    return load_shot(path, [parse_override(t) for t in WARM] + [parse_override(f'solver.heat_step="{heat_step}"')])


@pytest.fixture(scope="module")
def runs(warm_drop):
    out = {}
    for heat_step in ("substep", "own"):
        sim = simulation(_shot(warm_drop, heat_step))
        budget = sim.service(HeatBudget)
        applied = []
        apply = budget.begin_substep
        budget.begin_substep = lambda dt, apply=apply, applied=applied: (applied.append(dt), apply(dt))
        fps = sim.shot.spec.shot.fps
        heat_steps = substeps = 0
        for k in range(1, FRAMES + 1):
            substeps += sim.advance_to(k / fps, 1000 + k)
            heat_steps += sum(c for r, c in sim.binding_limits.items() if r.startswith("heat:"))
        out[heat_step] = {
            "substeps": substeps,
            "heat_steps": heat_steps,
            "applied": applied,
            "energy": sim.stats()["heat_energy_in_j"],
            "temperature": dynamic(sim, "temperature")[np.argsort(dynamic(sim, "id"))],
        }
    return out


def test_heat_steps_span_several_substeps(runs):
    own, every = runs["own"], runs["substep"]
    assert every["heat_steps"] == 0  # heating every substep: no heat steps of its own
    assert len(every["applied"]) == every["substeps"]
    assert 0 < own["heat_steps"] * 2 <= own["substeps"]
    assert len(own["applied"]) == own["heat_steps"]  # the budget closes once per heat step
    assert sum(own["applied"]) == pytest.approx(FRAMES / 60.0, rel=1e-9)  # the heat steps tile the time


def test_the_heat_clock_takes_out_the_same_heat(runs):
    own, every = runs["own"], runs["substep"]
    assert every["energy"] < 0  # the drop cools
    assert own["energy"] == pytest.approx(every["energy"], rel=0.02)
    drop = 333.15 - every["temperature"]  # what each particle lost, heating every substep
    assert drop.max() > 0.05
    assert np.abs(own["temperature"] - every["temperature"]).max() < 0.05 * drop.max()


def test_a_resumed_run_with_the_heat_clock_equals_the_uninterrupted_one(warm_drop, tmp_path):
    sets = [a for t in [*WARM, 'solver.heat_step="own"'] for a in ("--set", t)] + ["--stages", "simulate"]
    full, part = tmp_path / "full", tmp_path / "part"
    assert main(["run", str(warm_drop), "--out", str(full), "--frames", "1001:1004", *sets]) == 0
    assert main(["run", str(warm_drop), "--out", str(part), "--frames", "1001:1002", *sets]) == 0
    assert main(["run", str(warm_drop), "--out", str(part), "--frames", "1001:1004", "--resume", *sets]) == 0
    a, b = CacheReader(full / "cache"), CacheReader(part / "cache")
    for f in range(1001, 1005):
        fa, fb = a.read(f), b.read(f)
        for k in fa:
            np.testing.assert_array_equal(fa[k], fb[k], err_msg=f"frame {f} attribute {k}")
