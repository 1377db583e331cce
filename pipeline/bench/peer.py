"""Peer runs for `tallow bench solver --peer splishsplash` (docs/benchmarks.md): the
reference dam break in SPlisHSPlasH (PyPI `pysplishsplash`), DFSPH or WCSPH, on this machine.

`run_splishsplash(size, sim_time, method="dfsph")` returns one bench row (the keys of
pipeline/bench/solver.py's rows). The peer runs in a child process: its bundled libGLdispatch needs
LD_PRELOAD of the system one (docs/benchmarks.md), and its OpenMP threads are set to the cores here.
`run_tallow_dfsph(size, arch, sim_time)`: the same dam break through tallow's DFSPH shot
(shots/dambreak_<size>_dfsph.toml), measured the way bench/solver.py measures the WCSPH one.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from pipeline.shot import load_shot
from pipeline.splishsplash import dambreak_scene, run_scene, unit_box

ROOT = Path(__file__).resolve().parents[2]  # the repository: shots/ lives here
RADIUS = {"28k": 0.012, "101k": 0.008}


def peer_case(size: str) -> tuple[float, float]:
    """The peer's viscosity ν (m²/s) and XSPH coefficient, from tallow's DFSPH shot of this size: its
    water's μ over its density (the peer's "Standard" viscosity takes ν) and its XSPH ε (the peer's
    XSPH changes a step's velocity by the same c Σ (m_j / ρ_j)(v_j − v_i) W_ij)."""
    shot = load_shot(ROOT / "shots" / f"dambreak_{size}_dfsph.toml")
    water = shot.materials[shot.spec.objects[0].name]
    ((_, mu),) = water.viscosity_table
    return mu / water.density, float(shot.spec.terms.xsph.epsilon)


def run_splishsplash(size: str, sim_time: float, method: str = "dfsph", threads: int | None = None) -> dict:
    nu, xsph = peer_case(size)
    r = run_scene(dambreak_scene(RADIUS[size], method, unit_box(), viscosity=nu, xsph=xsph), sim_time, threads=threads)
    rho = np.asarray(r.pop("density")) / 1000.0
    comp = np.maximum(rho - 1.0, 0.0)
    loop, t = r["loop_wall_s"], r["simulated_s"]
    return {
        "solver": "SPlisHSPlasH " + _peer_version(),
        "method": method.upper(),
        "size": size,
        "particles": r["particles"],
        "substeps": r["substeps"],
        "simulated_s": round(t, 4),
        "setup_s": round(r["setup_s"], 2),
        "loop_wall_s": round(loop, 2),
        "wall_s_per_simulated_s": round(loop / t, 2) if t > 0 else None,
        "particle_steps_per_s": round(r["particles"] * r["substeps"] / loop) if loop > 0 else None,
        "mean_density_err": float(comp.mean()),
        "max_density_err": float(comp.max()),
        "front_x": r["front_x"],
        "inside_tank": r["inside"],
        "threads": r["threads"],
    }


def _peer_version() -> str:
    from importlib.metadata import version

    try:
        return version("pysplishsplash")
    except Exception:  # pragma: no cover
        return "?"


def run_tallow_dfsph(size: str, arch: str, sim_time: float) -> dict:
    """tallow's DFSPH dam break, timed like pipeline.bench.solver.run_dambreak (compile outside the
    loop); the density error is the mean compression |ρ/ρ0 − 1|⁺ at the end (fresh density of the
    last positions)."""
    from pipeline.shot import load_shot
    from solver.simulate import Simulation

    shot = load_shot(ROOT / "shots" / f"dambreak_{size}_dfsph.toml")
    t0 = time.perf_counter()
    sim = Simulation(shot, arch)
    sim.advance_to(min(1e-3, sim_time), 1001)
    setup = time.perf_counter() - t0
    steps0, time0 = sim.substeps, sim.time
    it0 = dict(sim.scheme.totals)
    t1 = time.perf_counter()
    frames = max(1, round((sim_time - time0) * shot.spec.shot.fps))
    errs = []
    for k in range(1, frames + 1):
        sim.advance_to(time0 + (sim_time - time0) * k / frames, 1001 + k)
        errs.append(sim.scheme.last["density_error"])
    loop = time.perf_counter() - t1
    steps = sim.substeps - steps0
    s = sim.state
    sim.scheme.build_and_density()
    phase = s.phase.to_numpy()[: s.n]
    rho = s.density.to_numpy()[: s.n][phase == 1] / 1000.0
    x = s.position.to_numpy()[: s.n][phase == 1]
    comp = np.maximum(rho - 1.0, 0.0)
    tot = sim.scheme.totals
    return {
        "solver": "tallow",
        "method": f"DFSPH ({shot.spec.solver.kernel})",
        "size": size,
        "particles": s.n_dynamic,
        "boundary_particles": s.n_boundary,
        "arch": sim.arch,
        "substeps": steps,
        "simulated_s": round(sim.time - time0, 4),
        "setup_s": round(setup, 2),
        "loop_wall_s": round(loop, 2),
        "wall_s_per_simulated_s": round(loop / (sim.time - time0), 2),
        "particle_steps_per_s": round(s.n_dynamic * steps / loop),
        "mean_density_err": float(comp.mean()),
        "max_density_err": float(comp.max()),
        "front_x": float(x[:, 0].max()),
        "solver_density_err_mean_over_frames": float(np.mean(errs)),
        "density_iterations_per_step": round(
            (tot["density_iterations"] - it0["density_iterations"]) / max(steps, 1), 2
        ),
        "divergence_iterations_per_step": round(
            (tot["divergence_iterations"] - it0["divergence_iterations"]) / max(steps, 1), 2
        ),
    }


def main(argv=None) -> int:
    """python -m pipeline.bench.peer [SIZE] [SIM_TIME] [--no-peer]: tallow DFSPH and the peer, one table."""
    argv = list(sys.argv[1:] if argv is None else argv)
    peer = "--no-peer" not in argv
    argv = [a for a in argv if a != "--no-peer"]
    size = argv[0] if argv else "28k"
    t = float(argv[1]) if len(argv) > 1 else 1.0
    from solver import runtime

    runtime.init("cpu")
    rows = [run_tallow_dfsph(size, "cpu", t)]
    print(json.dumps(rows[0]), flush=True)
    if peer:
        rows.append(run_splishsplash(size, t, "dfsph"))
    print(json.dumps({"load_avg_before_after": os.getloadavg(), "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
