"""[terms.viscoelasticity]: bad input refused before anything is written, the stress handed over at
the phase change, split/merge and resume keep it."""

import subprocess
from pathlib import Path

import numpy as np
import pytest

from pipeline.cache import CacheReader
from pipeline.cli import main
from pipeline.shot import ShotError, load_shot

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"

# the tiny drop (WCSPH) with a Maxwell melt: μ = 5 Pa s, G = 50 Pa (λ = 0.1 s)
MAXWELL = """[terms.viscosity]
method = "implicit"
viscosity = 5.0
[terms.viscoelasticity]
shear_modulus = 50.0
"""


def maxwell_text(extra: str = MAXWELL) -> str:
    text = TINY.read_text()
    return text.replace("[terms.viscosity]\n", extra)


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ("shear_modulus = 50.0", "terms.viscoelasticity.shear_modulus"),  # replaced below by the bad value
        ("relaxation_time", "terms.viscoelasticity.relaxation_time"),
        ("table", "objects[0].material_overrides.shear_modulus_table"),
        ("both", "terms.viscoelasticity"),
        ("explicit", "terms.viscosity.method"),
        ("no_table", "objects[0].material_overrides.shear_modulus_table"),
        ("no_viscosity", "terms.viscoelasticity"),
        ("map_walls", "domain.walls"),
        ("dfsph", "solver.scheme"),
    ],
)
def test_bad_input_is_refused_naming_the_key_and_nothing_is_written(tmp_path, tallow_cmd, change, key):
    text = maxwell_text()
    if change.startswith("shear_modulus"):
        text = text.replace("shear_modulus = 50.0", "shear_modulus = -50.0")  # a negative modulus
    elif change == "relaxation_time":
        text = text.replace("shear_modulus = 50.0", "relaxation_time = 0.0")
    elif change == "table":  # G(T) out of order
        text = maxwell_text(MAXWELL.replace("shear_modulus = 50.0\n", "")).replace(
            'phase = "liquid"',
            'phase = "liquid"\nmaterial_overrides = { shear_modulus_table = [[40.0, 1.0e3], [30.0, 1.0e4]] }',
        )
    elif change == "both":
        text = text.replace("shear_modulus = 50.0", "shear_modulus = 50.0\nrelaxation_time = 0.1")
    elif change == "explicit":
        text = text.replace('method = "implicit"', 'method = "explicit"')
    elif change == "no_table":  # water has no G(T) and the term fixes neither G nor λ
        text = text.replace("shear_modulus = 50.0\n", "")
    elif change == "map_walls":  # the stress's boundary terms are the particles' only
        text = text.replace("[domain]\n", '[domain]\nwalls = "map"\n')
    elif change == "dfsph":  # its density solve's kicks feed the elastic memory
        text = text.replace('kernel = "cubic"', 'kernel = "cubic"\nscheme = "dfsph"')
    elif change == "no_viscosity":
        text = text.replace('[terms.viscosity]\nmethod = "implicit"\nviscosity = 5.0\n', "")
    shot = tmp_path / "bad.toml"
    shot.write_text(text)
    out = tmp_path / "out"
    r = subprocess.run([*tallow_cmd, "run", str(shot), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 2, r.stderr
    assert str(shot) in r.stderr and key in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()


def test_a_good_maxwell_shot_loads(tmp_path):
    shot = tmp_path / "good.toml"
    shot.write_text(maxwell_text())
    spec = load_shot(shot).spec
    assert spec.terms.viscoelasticity.shear_modulus == 50.0


def test_every_melting_preset_has_a_modulus_table():
    from pipeline.shot.load import material_presets, resolve_material
    from pipeline.shot.model import MaterialOverrides

    for name in ("paraffin", "beeswax", "butter", "dark_chocolate", "caramel"):
        mat = resolve_material(name, MaterialOverrides())
        temps = [t for t, _ in mat.shear_modulus_table]
        assert temps == sorted(temps) and all(g > 0 for _, g in mat.shear_modulus_table), name
    assert "caramel" in material_presets()


def test_a_table_with_a_repeated_temperature_is_refused(tmp_path):
    text = maxwell_text(MAXWELL.replace("shear_modulus = 50.0\n", "")).replace(
        'phase = "liquid"',
        'phase = "liquid"\nmaterial_overrides = { shear_modulus_table = [[30.0, 1.0], [30.0, 2.0]] }',
    )
    shot = tmp_path / "bad.toml"
    shot.write_text(text)
    with pytest.raises(ShotError, match="shear_modulus_table"):
        load_shot(shot)


# ---------------------------------------------------------------- in the solver
@pytest.fixture(scope="module")
def prestrained(tmp_path_factory):
    """The tiny drop's water as a Maxwell melt that starts with a shear strain, in zero gravity."""
    from solver import runtime
    from solver.simulate import Simulation

    runtime.init("cpu")
    extra = MAXWELL + "initial_strain = [[0.0, 0.01, 0.0], [0.01, 0.0, 0.0], [0.0, 0.0, 0.0]]\n"
    text = maxwell_text(extra).replace("[solver]\n", "[solver]\ngravity = [0.0, 0.0, 0.0]\n")
    text += "\n[solver.wcsph]\nsound_speed = 2.0\n"
    shot = tmp_path_factory.mktemp("prestrained") / "shot.toml"
    shot.write_text(text)
    return Simulation(load_shot(shot), "cpu")


def _liquid_stress(sim):
    s = sim.state
    return s.elastic_stress.to_numpy()[: s.n], s.phase.to_numpy()[: s.n]


def test_the_initial_strain_sets_tau_equal_to_2_g_epsilon(prestrained):
    tau, phase = _liquid_stress(prestrained)
    liquid = phase == 1
    np.testing.assert_allclose(tau[liquid, 3], 2 * 50.0 * 0.01, rtol=1e-6)
    assert np.all(tau[~liquid] == 0)


def test_a_particle_that_sets_drops_its_stress_and_melts_back_from_zero(prestrained):
    """The hand-over: τ lives on the liquid only. A particle turned solid has τ = 0 after the next
    substep (the solid's own elasticity takes it: zero at its melting point); turned liquid again it
    starts from τ = 0, not from the stress it had, so nothing jumps at the transition."""
    sim = prestrained
    s = sim.state
    i = s.n_boundary + 3
    sim.advance_to(sim.time + 0.005, 1)
    assert abs(s.elastic_stress.to_numpy()[i][3]) > 0.5  # a liquid particle holds τ_xy ≈ 2 G ε e^(−t/λ)
    phase = s.phase.to_numpy()
    phase[i] = 0
    s.phase.from_numpy(phase)
    sim.advance_to(sim.time + 0.005, 2)
    assert np.all(s.elastic_stress.to_numpy()[i] == 0)
    phase = s.phase.to_numpy()
    phase[i] = 1
    s.phase.from_numpy(phase)
    before = float(np.abs(s.elastic_stress.to_numpy()[i]).max())
    assert before == 0
    sim.advance_to(sim.time + 0.005, 3)
    after = s.elastic_stress.to_numpy()[i]
    # one substep of its neighbours' strain rate only: far below the neighbours' stored 2 G ε
    assert float(np.abs(after).max()) < 0.2 * 2 * 50.0 * 0.01


def run_shot(shot, out, *extra):
    return main(["run", str(shot), "--out", str(out), "--stages", "simulate", "--arch", "cpu", *extra])


@pytest.mark.slow
def test_a_resumed_maxwell_run_equals_the_uninterrupted_one(tmp_path):
    """τ is restart state: the frame carries it, so a resumed run is bit-identical."""
    from tests.unit.test_simulate import frames_equal

    shot = tmp_path / "maxwell.toml"
    shot.write_text(maxwell_text())
    full, part = tmp_path / "full", tmp_path / "part"
    assert run_shot(shot, full) == 0
    assert run_shot(shot, part, "--frames", "1001:1004") == 0
    assert run_shot(shot, part, "--resume") == 0
    r = CacheReader(full / "cache")
    assert {a.name: a for a in r.manifest.attributes}["elastic_stress"].unit == "Pa"
    assert np.abs(r.read(1004)["elastic_stress"]).max() > 0  # something to carry
    frames_equal(full / "cache", part / "cache", range(1001, 1007))
