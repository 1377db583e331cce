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
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]  # the repository: shots/ lives here
RADIUS = {"28k": 0.012, "101k": 0.008}
GLDISPATCH = "/lib/x86_64-linux-gnu/libGLdispatch.so.0"


def dambreak_scene(radius: float, method: str, box_obj: str) -> dict:
    """The reference dam-break scene (docs/benchmarks.md): tank [-0.8, 0.8] x [0, 2] x [-0.4, 0.4], block [-0.8, -0.2] x [0, 1.2] x
    [-0.3, 0.3], ρ0 1000, viscosity 0.01 (Standard), volume-map walls (Bender 2019)."""
    cfg = {
        "particleRadius": radius,
        "numberOfStepsPerRenderUpdate": 1,
        "gravitation": [0, -9.81, 0],
        "cflMethod": 1,
        "cflFactor": 1,
        "cflMaxTimeStepSize": 0.005,
        "boundaryHandlingMethod": 2,
    }
    if method == "dfsph":
        cfg["simulationMethod"] = 4
        cfg["DFSPH"] = {
            "minIterations": 2,
            "maxIterations": 100,
            "maxError": 0.05,
            "maxIterationsV": 100,
            "maxErrorV": 0.1,
            "enableDivergenceSolver": True,
        }
    else:
        cfg["simulationMethod"] = 0
        cfg["cflMaxTimeStepSize"] = 0.0005
        cfg["WCSPH"] = {"stiffness": 50000, "exponent": 7}
    return {
        "Configuration": cfg,
        "Materials": [
            {"id": "Fluid", "density0": 1000, "viscosityMethod": 1, "Standard viscosity": {"viscosity": 0.01}}
        ],
        "RigidBodies": [
            {
                "geometryFile": box_obj,
                "translation": [0, 1.0, 0],
                "scale": [1.6, 2.0, 0.8],
                "isDynamic": False,
                "isWall": True,
                "mapInvert": True,
                "mapThickness": 0.0,
                "mapResolution": [40, 40, 40],
            }
        ],
        "FluidBlocks": [{"denseMode": 0, "start": [-0.8, 0.0, -0.3], "end": [-0.2, 1.2, 0.3]}],
    }


_CHILD = r"""
import json, sys, time
import numpy as np
import pysplishsplash as sph
scene, stop, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
base = sph.Exec.SimulatorBase()
base.init(useGui=False, sceneFile=scene, stopAt=stop, outputDir=out)
steps = [0]
marks = {}
def on_step():
    steps[0] += 1
    if steps[0] == 1:  # the first step builds the volume maps: set-up, outside the timed loop
        marks["first"] = (time.perf_counter(), sph.TimeManager.getCurrent().getTime())
base.setTimeStepCB(on_step)
t0 = time.perf_counter()
base.initSimulation()
base.runSimulation()
t_end = time.perf_counter()
first_wall, first_time = marks["first"]
setup = first_wall - t0
loop = t_end - first_wall
sim = sph.Simulation.getCurrent()
fm = sim.getFluidModel(0)
n = fm.numActiveParticles()
rho = np.array([fm.getDensity(i) for i in range(n)])
x = np.array([fm.getPosition(i) for i in range(n)])
tm = sph.TimeManager.getCurrent()
base.cleanup()
json.dump({"particles": n, "substeps": steps[0] - 1, "simulated_s": tm.getTime() - first_time, "setup_s": setup,
           "loop_wall_s": loop, "density": rho.tolist(), "front_x": float(x[:, 0].max()),
           "inside": int(np.count_nonzero((np.abs(x[:, 0]) <= 0.81) & (x[:, 1] >= -0.01) & (np.abs(x[:, 2]) <= 0.41)))},
          open(out + "/result.json", "w"))
"""


def run_splishsplash(size: str, sim_time: float, method: str = "dfsph", threads: int | None = None) -> dict:
    import importlib.util

    # never imported here: without LD_PRELOAD its bundled libGLdispatch segfaults this process
    if importlib.util.find_spec("pysplishsplash") is None:
        raise RuntimeError("pysplishsplash is not installed (pip install pysplishsplash)")
    box = Path(sys.prefix) / "bin" / "data" / "models" / "UnitBox.obj"
    if not box.exists():
        raise RuntimeError(f"pysplishsplash's UnitBox.obj not found at {box}")
    work = Path(tempfile.mkdtemp(prefix="tallow-peer-"))
    scene = work / "dambreak.json"
    scene.write_text(json.dumps(dambreak_scene(RADIUS[size], method, str(box)), indent=1))
    (work / "child.py").write_text(_CHILD)
    env = dict(os.environ, OMP_NUM_THREADS=str(threads or os.cpu_count() or 1))
    if Path(GLDISPATCH).exists():
        env["LD_PRELOAD"] = GLDISPATCH
    proc = subprocess.run(
        [sys.executable, str(work / "child.py"), str(scene), str(sim_time), str(work)],
        env=env,
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0 or not (work / "result.json").exists():
        raise RuntimeError(f"SPlisHSPlasH run failed ({proc.returncode}): {proc.stderr[-2000:]}")
    r = json.loads((work / "result.json").read_text())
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
        "threads": env["OMP_NUM_THREADS"],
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
