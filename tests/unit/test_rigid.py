"""Rigid remnants (solver/terms/rigid.py): a cold block falls as one body, lands on a collider and
rests there; clusters split by object and by connection; the same run twice gives the same state."""

import numpy as np
import pytest
from cpu_sim import dynamic, simulation

from pipeline.shot import load_shot

BLOCK = """
[shot]
name = "rigid"
frames = [1, 24]
[domain]
min = [-0.03, 0.0, -0.03]
max = [0.03, 0.08, 0.03]
walls = "none"
[[objects]]
name = "block"
material = "paraffin"
shape = {{ type = "box", min = [-0.01, 0.03, -0.01], max = [0.01, 0.05, 0.01] }}
spacing = 0.0025
temperature_c = 20.0
phase = "solid"
angular_velocity = [0.0, 0.0, {spin}]
[[colliders]]
name = "plate"
shape = {{ type = "box", min = [-0.03, 0.0, -0.03], max = [0.03, 0.01, 0.03] }}
[solver]
dt_max = 1.0e-3
[solver.wcsph]
sound_speed = 2.0
{terms}
"""


def block_sim(tmp_path, spin=0.0, terms="[terms.rigid_remnants]\n"):
    path = tmp_path / "rigid.toml"
    path.write_text(BLOCK.format(spin=spin, terms=terms))
    return simulation(load_shot(path))


def by_id(sim, name):
    return dynamic(sim, name)[np.argsort(dynamic(sim, "id"))].astype(np.float64)


@pytest.mark.parametrize("spin", [0.0, 3.0])
def test_a_block_falls_as_one_body_and_rests_on_the_plate(tmp_path, spin):
    sim = block_sim(tmp_path, spin)
    x0 = by_id(sim, "position")
    d0 = np.linalg.norm(x0[:, None] - x0[None], axis=2)
    sim.advance_to(0.05, 1)
    v = by_id(sim, "velocity")
    assert v[:, 1].mean() == pytest.approx(-9.81 * 0.05, rel=0.02)  # free fall
    sim.advance_to(0.4, 2)
    x, v = by_id(sim, "position"), by_id(sim, "velocity")
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    assert np.abs(d - d0).max() < 1e-4 * 0.02  # rigid, to 1e-4 of its size
    assert x[:, 1].min() == pytest.approx(0.01, abs=2.5e-4)  # on the plate: neither sunk nor bouncing
    assert np.abs(v).max() < 1e-4
    assert sim.stats()["rigid_remnants"] == {"clusters": 1, "particles": len(x)}


def test_without_the_term_the_solid_stays_in_the_air(tmp_path):
    sim = block_sim(tmp_path, terms="")
    x0 = by_id(sim, "position")
    sim.advance_to(0.1, 1)
    np.testing.assert_array_equal(by_id(sim, "position"), x0)


def test_clusters_follow_connection_and_object():
    from solver.terms.rigid import clusters_of

    x = np.array([[0.0, 0, 0], [1.0, 0, 0], [5.0, 0, 0], [6.0, 0, 0], [0.0, 1, 0]])
    obj = np.array([0, 0, 0, 0, 1])
    ids = np.array([40, 10, 30, 20, 0])
    label = clusters_of(x, obj, ids, np.full(5, 1.5))
    # {0, 1} and {2, 3} within object 0, {4} alone in object 1 although 1 from particle 0; numbered by
    # smallest id: {4} (id 0), then {0, 1} (id 10), then {2, 3} (id 20)
    assert label.tolist() == [1, 1, 2, 2, 0]


def test_the_same_shot_gives_the_same_state_twice(tmp_path):
    runs = []
    for _ in range(2):
        sim = block_sim(tmp_path, spin=3.0)
        sim.advance_to(0.2, 1)
        runs.append((by_id(sim, "position"), by_id(sim, "velocity")))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_a_resumed_run_equals_the_uninterrupted_one(tmp_path):
    """Clusters are found again at each frame's start, from the state the cache holds: a run resumed
    while the block spins in the air and after it has landed gives the same frames, bit for bit."""
    from pipeline.cache import CacheReader
    from pipeline.cli import main

    path = tmp_path / "rigid.toml"
    path.write_text(BLOCK.format(spin=3.0, terms="[terms.rigid_remnants]\n").replace("[1, 24]", "[1, 8]"))

    def run(out, *extra):
        return main(["run", str(path), "--out", str(out), "--stages", "simulate", "--arch", "cpu", *extra])

    full, part = tmp_path / "full", tmp_path / "part"
    assert run(full) == 0
    assert run(part, "--frames", "1:3") == 0
    assert run(part, "--resume") == 0
    a, b = CacheReader(full / "cache"), CacheReader(part / "cache")
    assert b.frames() == a.frames()
    for f in a.frames():
        fa, fb = a.read(f), b.read(f)
        for k in fa:
            np.testing.assert_array_equal(fa[k], fb[k], err_msg=f"frame {f} attribute {k}")


ON_LIQUID = """
[shot]
name = "on_liquid"
frames = [1, 24]
[domain]
min = [-0.04, 0.0, -0.04]
max = [0.04, 0.08, 0.04]
[[objects]]
name = "block"
material = "paraffin"
shape = { type = "box", min = [-0.01, 0.02, -0.01], max = [0.01, 0.035, 0.01] }
spacing = 0.0025
temperature_c = 20.0
phase = "solid"
[[objects]]
name = "support"
material = "butter"
shape = { type = "box", min = [-0.01, 0.01, -0.01], max = [0.01, 0.02, 0.01] }
spacing = 0.0025
temperature_c = 36.0
phase = "liquid"
[[colliders]]
name = "plate"
shape = { type = "box", min = [-0.04, 0.0, -0.04], max = [0.04, 0.01, 0.04] }
[solver]
dt_max = 1.0e-3
[solver.wcsph]
sound_speed = 3.0
[terms.ghost]
friction = 0.5
[terms.viscosity]
[terms.rigid_remnants]
objects = ["block"]
"""


def test_the_liquid_under_a_block_pushes_back_on_it(tmp_path):
    """Two-way coupling: a block let go on a column of melted butter falls slower than g (measured
    −0.27 m/s after 0.04 s against free fall's −0.39): the liquid's pressure and drag act on it."""
    path = tmp_path / "on_liquid.toml"
    path.write_text(ON_LIQUID)
    sim = simulation(load_shot(path))
    sim.advance_to(0.04, 1)
    v = dynamic(sim, "velocity")[dynamic(sim, "phase") == 0]
    assert -0.8 * 9.81 * 0.04 < v[:, 1].mean() < 0.0
