"""Adaptive splitting (seed section 3.4): the split and merge operations conserve mass and keep ids
unique through thousands of splits, the criterion fires on a stretched thread and not in a resting
pool, pre-split objects are seeded by eqs. 26-27, and a run that splits is cut off with the number it
needs when it would exceed its reserved room."""

import math
import textwrap

import numpy as np
import pytest
from cpu_sim import dynamic

from pipeline.shot import load_shot

SPLIT = """
[terms.splitting]
max_particles = 8000
[terms.splitting.merge]
min_neighbours = 1
"""


@pytest.fixture
def cube_sim(cube_shot):
    """A liquid paraffin cube (216 particles), no gravity or walls, with splitting on."""
    from solver import runtime
    from solver.simulate import Simulation

    runtime.init("cpu")
    return Simulation(cube_shot(SPLIT, temperature_c=60.0, phase="liquid", sound_speed=1.0), "cpu")


def split_everything(sim, rng) -> int:
    """Flag every liquid particle below the maximum level, with a small random back vector, and split."""
    s, term = sim.state, sim.term("splitting")
    flags = np.zeros(s.capacity, np.int32)
    level = s.split_level.to_numpy()
    flags[s.n_boundary : s.n] = level[s.n_boundary : s.n] < term.max_level
    back = np.zeros((s.capacity, 3), np.float32)
    back[: s.n] = rng.normal(scale=2e-4, size=(s.n, 3))
    s.split_flag.from_numpy(flags)
    s.split_back.from_numpy(back)
    return term.split(int(flags.sum()))


def test_mass_and_ids_survive_thousands_of_splits_and_merges(cube_sim):
    sim, rng = cube_sim, np.random.default_rng(3)
    s, term = sim.state, sim.term("splitting")
    mass0 = dynamic(sim, "mass").astype(np.float64).sum()
    ids_seen = set(dynamic(sim, "id").tolist())
    splits = 0
    for level in range(1, term.max_level + 1):
        splits += split_everything(sim, rng)
        ids = dynamic(sim, "id")
        assert len(set(ids.tolist())) == len(ids)  # new ids never collide with old ones
        ids_seen |= set(ids.tolist())
        assert set(dynamic(sim, "split_level").tolist()) == {level}
        assert abs(dynamic(sim, "mass").astype(np.float64).sum() / mass0 - 1) <= 1e-6
    assert splits > 2000 and s.n_dynamic == 216 * 27
    h0 = 2.0 * 0.002
    np.testing.assert_allclose(dynamic(sim, "h"), h0 * 3.0**-1.0, rtol=1e-5)  # eq. 27 at level 3
    np.testing.assert_allclose(dynamic(sim, "mass"), dynamic(sim, "mass")[0], rtol=1e-5)  # eq. 26

    s.split_flag.fill(0)
    merges = 0
    for _ in range(6):  # merge passes over fresh neighbour lists, as the substeps would run them
        sim.scheme.build_and_density()
        merges += term.merge()
        assert abs(dynamic(sim, "mass").astype(np.float64).sum() / mass0 - 1) <= 1e-6
    ids = dynamic(sim, "id")
    assert merges > 1000 and len(set(ids.tolist())) == len(ids) and set(ids.tolist()) <= ids_seen
    assert s.n_dynamic == 216 * 27 - 2 * merges
    levels = dynamic(sim, "split_level")
    h = dynamic(sim, "h")
    np.testing.assert_allclose(h, h0 * 3.0 ** (-levels / 3.0), rtol=1e-5)  # merged: one level down, h by eq. 27
    assert term.counts == {"splits": splits, "merges": merges, "substeps": 0}


def test_merging_keeps_momentum(cube_sim):
    sim, rng = cube_sim, np.random.default_rng(5)
    split_everything(sim, rng)
    s, term = sim.state, sim.term("splitting")
    v = np.zeros((s.capacity, 3), np.float32)
    v[s.n_boundary : s.n] = rng.normal(scale=1e-3, size=(s.n_dynamic, 3))
    s.velocity.from_numpy(v)
    s.split_flag.fill(0)
    momentum = (dynamic(sim, "mass")[:, None].astype(np.float64) * dynamic(sim, "velocity")).sum(0)
    sim.scheme.build_and_density()
    assert term.merge() > 0
    after = (dynamic(sim, "mass")[:, None].astype(np.float64) * dynamic(sim, "velocity")).sum(0)
    np.testing.assert_allclose(after, momentum, atol=1e-9)


# ---------------------------------------------------------------- the criterion
THREAD = """
[shot]
name = "thread_{variant}"
frames = [1, 12]
fps = 100
[domain]
min = [-0.02, 0.0, -0.02]
max = [0.02, 0.06, 0.02]
walls = "{walls}"
[[objects]]
name = "{variant}"
material = "paraffin"
shape = {shape}
spacing = 0.002
temperature_c = 80.0
phase = "liquid"
material_overrides = {{ viscosity_table = [[20.0, 2.0]] }}
{colliders}
[solver]
dt_max = 1.0e-3
[terms.ghost]
friction = 0.0
[terms.viscosity]
method = "explicit"
laplacian = "mcg03"  # a single file of particles: Weiler's operator assumes a full neighbourhood
[terms.xsph]
[terms.splitting]
max_level = 1
"""
# a single file of particles hanging from a ceiling: the lower part falls, viscosity holds it back
THREAD_SHAPES = {
    "variant": "thread",
    "walls": "none",
    "shape": '{ type = "box", min = [-0.001, 0.02, -0.001], max = [0.001, 0.05, 0.001] }',
    "colliders": """[[colliders]]
name = "ceiling"
shape = { type = "box", min = [-0.01, 0.04801, -0.01], max = [0.01, 0.056, 0.01] }""",
}
# a pool filling the bottom of a walled tank, at rest from the start
POOL_SHAPES = {
    "variant": "pool",
    "walls": "particles",
    "shape": '{ type = "box", min = [-0.02, 0.0, -0.02], max = [0.02, 0.016, 0.02] }',
    "colliders": "",
}


def run_thread_case(tmp_path, shapes: dict, frames: int, extra: str = ""):
    from solver.simulate import Simulation

    path = tmp_path / f"{shapes['variant']}.toml"
    path.write_text(THREAD.format(**shapes) + textwrap.dedent(extra))
    sim = Simulation(load_shot(path), "cpu")
    for f in range(1, frames + 1):
        sim.advance_to(f / 100, f)
    return sim


def test_the_criterion_fires_on_a_stretched_thread(tmp_path):
    sim = run_thread_case(tmp_path, THREAD_SHAPES, 8)
    term = sim.term("splitting")
    assert term.counts["splits"] > 0
    levels = dynamic(sim, "split_level")
    assert levels.max() == 1 and dynamic(sim, "id").size == len(set(dynamic(sim, "id").tolist()))


def test_the_criterion_does_not_fire_in_a_resting_pool(tmp_path):
    sim = run_thread_case(tmp_path, POOL_SHAPES, 12)
    assert sim.term("splitting").counts["splits"] == 0


# ---------------------------------------------------------------- pre-split seeding and capacity
def test_a_pre_split_object_is_seeded_by_eqs_26_27(cube_shot):
    from solver.layout import build_layout

    base = build_layout(cube_shot(""))
    shot = cube_shot("[terms.splitting]\n", phase="liquid", temperature_c=60.0)
    text = shot.path.read_text().replace('phase = "liquid"', 'phase = "liquid"\nsplit_level = 1')
    shot.path.write_text(text)
    split = build_layout(load_shot(shot.path))
    a, b = base.arrays, split.arrays
    assert np.all(b["split_level"] == 1)
    assert math.isclose(float(b["h"][0]), float(a["h"][0]) / 3 ** (1 / 3), rel_tol=1e-6)
    assert math.isclose(float(b["mass"][0]), float(a["mass"][0]) / 3, rel_tol=1e-6)
    # the same box holds about 3x the particles at the finer spacing
    assert 2.0 < len(b["id"]) / len(a["id"]) < 4.0
    assert split.base_size[0] == pytest.approx(base.base_size[0])


def test_split_level_needs_the_splitting_term(cube_shot):
    from pipeline.shot import ShotError

    shot = cube_shot("")
    shot.path.write_text(shot.path.read_text().replace('phase = "solid"', 'phase = "solid"\nsplit_level = 1'))
    with pytest.raises(ShotError, match=r"objects\[0\]\.split_level"):
        load_shot(shot.path)


def test_a_split_beyond_the_reserved_room_stops_with_the_number_needed(tmp_path):
    from solver.diagnosis import CapacityExceeded

    with pytest.raises(CapacityExceeded, match=r"frame \d+, substep \d+: .* set it to at least \d+"):
        run_thread_case(tmp_path, THREAD_SHAPES, 8, "max_particles = 16\n")


# ---------------------------------------------------------------- resume
@pytest.mark.slow
def test_a_run_resumed_after_splits_equals_the_uninterrupted_run(tmp_path, monkeypatch):
    from pipeline.cache import CacheReader
    from pipeline.cli import main
    from solver import loops

    counted = []  # the particle count each run's loop choice is made from
    choose = loops.choose
    monkeypatch.setattr(loops, "choose", lambda mode, arch, n: counted.append(n) or choose(mode, arch, n))

    path = tmp_path / "thread.toml"
    path.write_text(THREAD.format(**THREAD_SHAPES).replace("frames = [1, 12]", "frames = [1, 8]"))

    def run(out, *extra):
        return main(["run", str(path), "--out", str(out), "--stages", "simulate", "--arch", "cpu", *extra])

    full, part = tmp_path / "full", tmp_path / "part"
    assert run(full) == 0
    assert run(part, "--frames", "1:3") == 0
    a, b = CacheReader(full / "cache"), CacheReader(part / "cache")
    before = b.read(3)
    assert before["split_level"].max() > 0  # the run resumes after splits
    assert run(part, "--resume") == 0
    assert CacheReader(part / "cache").frames() == a.frames()
    for f in a.frames():
        fa, fb = a.read(f), CacheReader(part / "cache").read(f)
        assert fa.keys() == fb.keys()
        for k in fa:
            np.testing.assert_array_equal(fa[k], fb[k], err_msg=f"frame {f} attribute {k}")
    assert a.read(8)["id"].size > before["id"].size  # and it splits again after the resume
    # the resumed run chose where its loops run from the seeded count, not from the grown one (a
    # split shot that crosses loops.INLINE_BELOW resumes on the uninterrupted run's choice)
    assert len(counted) == 3 and len(set(counted)) == 1
    assert before["id"].size > counted[0]  # the frame it resumed from holds more than were seeded
