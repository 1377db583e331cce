"""The simulate stage: determinism, resume equals an uninterrupted run, and hard stops with a
diagnosis (frame, substep, particle, term) instead of garbage."""

import shutil
from pathlib import Path

import numpy as np
import pytest

from pipeline.cache import CacheReader
from pipeline.cli import main

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"


def run(out, *extra):
    return main(["run", str(TINY), "--out", str(out), "--stages", "simulate", "--arch", "cpu", *extra])


def frames_equal(a: Path, b: Path, frames):
    ra, rb = CacheReader(a), CacheReader(b)
    for f in frames:
        fa, fb = ra.read(f), rb.read(f)
        assert fa.keys() == fb.keys()
        for k in fa:
            np.testing.assert_array_equal(fa[k], fb[k], err_msg=f"frame {f} attribute {k}")


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("full")
    assert run(out) == 0
    return out


def test_cache_is_complete_and_physical(uninterrupted):
    r = CacheReader(uninterrupted / "cache")
    assert r.manifest.status == "complete"
    assert r.frames() == list(range(1001, 1007))
    first, last = r.read(1001), r.read(1006)
    liquid = last["phase"] == 1
    assert liquid.sum() == (first["phase"] == 1).sum()
    assert np.all(np.isfinite(last["position"]))
    # the block fell under gravity and stayed in the tank
    assert last["position"][liquid, 1].mean() < first["position"][liquid, 1].mean() - 0.005
    assert last["position"][liquid, 1].min() > -0.004
    assert sorted(last["id"].tolist()) == sorted(first["id"].tolist())  # ids stable through reordering
    assert np.isclose(last["mass"].sum(), first["mass"].sum())


def test_deterministic(uninterrupted, tmp_path):
    assert run(tmp_path) == 0
    frames_equal(uninterrupted / "cache", tmp_path / "cache", range(1001, 1007))


@pytest.mark.slow
def test_resume_equals_uninterrupted(uninterrupted, tmp_path):
    assert run(tmp_path, "--frames", "1001:1003") == 0
    assert CacheReader(tmp_path / "cache").frames() == [1001, 1002, 1003]
    assert run(tmp_path, "--resume") == 0
    frames_equal(uninterrupted / "cache", tmp_path / "cache", range(1001, 1007))


def test_resume_equals_uninterrupted_between_the_skins_searches(tmp_path):
    """Without cell-order sorts (each forces a search), the Verlet skin's lists at a resumed frame
    come from a search that the uninterrupted run must make there too (the frame's start)."""
    never = ("--set", "solver.reorder_every=0")
    assert run(tmp_path / "full", *never) == 0
    assert run(tmp_path / "part", "--frames", "1001:1003", *never) == 0
    assert run(tmp_path / "part", "--resume", *never) == 0
    frames_equal(tmp_path / "full" / "cache", tmp_path / "part" / "cache", range(1001, 1007))


def test_inline_loops_give_the_thread_pools_cache(tmp_path):
    """The same shot with its particle loops inline and on Taichi's thread pool (two threads, the
    liquid passes in spread order): no loop's outcome depends on how it is split."""
    from solver import loops

    for mode in ("inline", "pool"):
        assert run(tmp_path / mode, "--set", f'solver.loops="{mode}"') == 0
        assert loops.inline == (mode == "inline")  # the run made the choice asked for
    frames_equal(tmp_path / "inline" / "cache", tmp_path / "pool" / "cache", range(1001, 1007))


def test_auto_loops_run_inline_for_small_shots_on_a_cpu_only():
    from solver import loops

    assert loops.choose("auto", "x64", 2_000) and not loops.choose("auto", "x64", loops.INLINE_BELOW)
    assert not loops.choose("auto", "cuda", 2_000) and not loops.choose("inline", "cuda", 2_000)
    assert not loops.choose("pool", "x64", 2_000)


def test_resume_after_a_killed_frame(uninterrupted, tmp_path):
    """A run killed mid-frame leaves a gap: resume restarts after the last complete frame."""
    shutil.copytree(uninterrupted / "cache", tmp_path / "cache")
    (tmp_path / "cache" / "particles.1004.npz").unlink()  # 1005, 1006 exist but 1004 is missing
    assert run(tmp_path, "--resume") == 0
    frames_equal(uninterrupted / "cache", tmp_path / "cache", range(1001, 1007))


def test_foreign_cache_refused(uninterrupted, tmp_path, capsys):
    shutil.copytree(uninterrupted / "cache", tmp_path / "cache")
    other = tmp_path / "other.toml"
    other.write_text(TINY.read_text().replace("epsilon = 0.3", "epsilon = 0.2"))
    assert main(["run", str(other), "--out", str(tmp_path), "--stages", "simulate", "--arch", "cpu"]) == 2
    assert "another shot version" in capsys.readouterr().err
    frames_equal(uninterrupted / "cache", tmp_path / "cache", [1001, 1006])  # untouched


def variant(tmp_path, old, new):
    path = tmp_path / "variant.toml"
    text = TINY.read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    return path


def test_runaway_speed_stops_with_diagnosis(tmp_path, capsys):
    shot = variant(tmp_path, "reorder_every = 3", "reorder_every = 3\nmax_speed = 0.3")
    code = main(["run", str(shot), "--out", str(tmp_path / "o"), "--stages", "simulate", "--arch", "cpu"])
    err = capsys.readouterr().err
    assert code == 1
    assert "frame 100" in err and "particle id" in err and "term '" in err and "max_speed" in err
    r = CacheReader(tmp_path / "o" / "cache")
    assert r.manifest.status == "failed"
    for f in r.frames():  # what was written before the stop is finite
        assert np.all(np.isfinite(r.read(f, ["position"])["position"]))


def test_stiff_viscosity_hits_dt_floor(tmp_path, capsys):
    shot = variant(tmp_path, "[terms.viscosity]", "[terms.viscosity]\nviscosity = 1.0e6")
    code = main(["run", str(shot), "--out", str(tmp_path / "o"), "--stages", "simulate", "--arch", "cpu"])
    err = capsys.readouterr().err
    assert code == 1
    assert "limited by 'viscosity'" in err and "dt_min" in err


def test_nan_is_caught_and_named(tmp_path):
    from pipeline.shot import load_shot
    from solver.simulate import Simulation, SimulationDiverged

    sim = Simulation(load_shot(TINY), "cpu")
    sim.advance_to(0.002, 1001)
    i = sim.state.n_boundary + 5
    sim.state.density[i] = float("nan")
    sim.scheme.measure()
    with pytest.raises(SimulationDiverged) as info:
        sim._check(1001)
    assert info.value.term == "density"
    assert info.value.particle_id == int(sim.state.id[i])


# ---------------------------------------------------------------- DFSPH restart state
VISCOSITY = {
    "plain": "",
    # μ = 10 Pa·s, so the explicit viscous limit (μ/ρ, ρ measured in the last substep) sets dt
    "viscous": "viscosity = 10.0\n",
    # the CG solve, warm-started from each particle's last viscous change
    "implicit": 'viscosity = 10.0\nmethod = "implicit"\nwarm_start = true\n',
}


def dfsph_text(viscosity: str) -> str:
    """The tiny drop under DFSPH to frame 1007 (it lands by 1005, so the solves are busy where a run
    resumes), with the viscosity of `VISCOSITY[viscosity]`."""
    text = TINY.read_text()
    assert 'kernel = "cubic"' in text and "frames = [1001, 1006]" in text and "[terms.viscosity]\n" in text
    text = text.replace('kernel = "cubic"', 'kernel = "cubic"\nscheme = "dfsph"').replace(
        "frames = [1001, 1006]", "frames = [1001, 1007]"
    )
    return text.replace("[terms.viscosity]\n", "[terms.viscosity]\n" + VISCOSITY[viscosity])


@pytest.fixture(scope="module", params=["plain", "viscous"])
def dfsph_shot(request, tmp_path_factory):
    path = tmp_path_factory.mktemp("dfsph_shot") / "tiny_drop_dfsph.toml"
    path.write_text(dfsph_text(request.param))
    return path


def run_shot(shot, out, *extra):
    return main(["run", str(shot), "--out", str(out), "--stages", "simulate", "--arch", "cpu", *extra])


@pytest.mark.slow
def test_dfsph_resume_equals_uninterrupted(dfsph_shot, tmp_path):
    """DFSPH warm-starts each solve from the last substep's κ totals: the frame carries them (and
    the step controller's state), so a resumed run is bit-identical to an uninterrupted one."""
    full, part = tmp_path / "full", tmp_path / "part"
    assert run_shot(dfsph_shot, full) == 0
    assert run_shot(dfsph_shot, part, "--frames", "1001:1006") == 0
    assert CacheReader(part / "cache").frames() == list(range(1001, 1007))
    assert run_shot(dfsph_shot, part, "--resume") == 0
    r = CacheReader(full / "cache")
    attrs = {a.name: a for a in r.manifest.attributes}
    for name in ("dfsph_kappa", "dfsph_kappa_v"):  # declared through the cache contract
        assert attrs[name].unit and attrs[name].description
    at_resume = r.read(1006)
    # the warm start has something to carry (else the test could not tell)
    assert np.any(at_resume["dfsph_kappa"] > 0) and np.any(at_resume["dfsph_kappa_v"] > 0)
    frames_equal(full / "cache", part / "cache", range(1001, 1008))


@pytest.mark.slow
def test_implicit_viscosity_resume_equals_uninterrupted(tmp_path):
    """The implicit viscosity warm-starts each CG solve from the last substep's v − v*: the frame
    carries it, so a resumed run is bit-identical to an uninterrupted one."""
    shot = tmp_path / "tiny_drop_implicit.toml"
    shot.write_text(dfsph_text("implicit"))
    full, part = tmp_path / "full", tmp_path / "part"
    assert run_shot(shot, full) == 0
    assert run_shot(shot, part, "--frames", "1001:1006") == 0
    assert run_shot(shot, part, "--resume") == 0
    r = CacheReader(full / "cache")
    assert {a.name: a for a in r.manifest.attributes}["viscous_dv"].unit == "m/s"
    assert np.abs(r.read(1006)["viscous_dv"]).max() > 0  # something to carry
    frames_equal(full / "cache", part / "cache", range(1001, 1008))


def test_dfsph_inline_loops_give_the_thread_pools_cache(dfsph_shot, tmp_path):
    """DFSPH's solves sum their residuals over the pool's threads: inline, the same cache."""
    for mode in ("inline", "pool"):
        assert run_shot(dfsph_shot, tmp_path / mode, "--set", f'solver.loops="{mode}"') == 0
    frames_equal(tmp_path / "inline" / "cache", tmp_path / "pool" / "cache", range(1001, 1008))
