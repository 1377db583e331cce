"""SPlisHSPlasH (PyPI `pysplishsplash`) as a peer: its scenes for the reference dam break and the
hydrostatic column, and one run of a scene in a child process (its bundled libGLdispatch needs
LD_PRELOAD of the system one, docs/benchmarks.md; its OpenMP threads are set to the cores here).
Used by `tallow bench solver --peer splishsplash` (pipeline/bench/peer.py) and by the peer points
of `tallow bench accuracy` (pipeline/validation/peer.py); never imports the solver.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

GLDISPATCH = "/lib/x86_64-linux-gnu/libGLdispatch.so.0"
# the dam breaks' water in the peer's units: its "Standard" viscosity takes ν (m²/s), tallow's shots
# μ (their override 0.01 Pa s) over ρ0 1000
DAMBREAK_NU = 0.01 / 1000.0


def _tank(box_obj: str, lo: list[float], hi: list[float], map_cell: float | None = None) -> dict:
    """The peer's static tank: its unit box scaled to [lo, hi], walls inward, as a volume map of 40³
    cells, or of cells about `map_cell` wide."""
    size = [b - a for a, b in zip(lo, hi)]
    cells = [40, 40, 40] if map_cell is None else [max(4, math.ceil(x / map_cell)) for x in size]
    return {
        "geometryFile": box_obj,
        "translation": [(a + b) / 2 for a, b in zip(lo, hi)],
        "scale": size,
        "isDynamic": False,
        "isWall": True,
        "mapInvert": True,
        "mapThickness": 0.0,
        "mapResolution": cells,
    }


def _scene(radius: float, method: str, tank: dict, block: tuple, viscosity: float, xsph: float = 0.0) -> dict:
    """A water block in a tank (Bender 2019 volume-map walls), DFSPH or WCSPH, ρ0 1000, standard
    viscosity `viscosity` (kinematic, m²/s), XSPH of coefficient `xsph` (0: none).

    The peer fills a block from one spacing inside its corner, with round(width / spacing) − 1
    particles an axis. Where the block's widths are whole spacings (the 28k dam break) it is given
    the block widened by a radius on each side, and places tallow's lattice: the cell centres of
    the block, width / spacing an axis, so both run the same water. Elsewhere (the 101k dam break,
    37.5 spacings wide) it keeps its own fill: widened there, it threw particles across the tank
    (1,223 substeps for 0.25 s against 205 with its own fill; docs/benchmarks.md)."""
    lo, hi = block
    widths = [(b - a) / (2 * radius) for a, b in zip(lo, hi)]
    if all(abs(w - round(w)) < 1e-6 for w in widths):
        lo, hi = [a - radius for a in lo], [b + radius for b in hi]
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
            {"id": "Fluid", "density0": 1000, "viscosityMethod": 1, "Standard viscosity": {"viscosity": viscosity}}
            | ({"xsph": xsph} if xsph else {})
        ],
        "RigidBodies": [tank],
        "FluidBlocks": [{"denseMode": 0, "start": list(lo), "end": list(hi)}],
    }


def dambreak_scene(
    radius: float,
    method: str,
    box_obj: str,
    tank_end: float = 0.8,
    viscosity: float = DAMBREAK_NU,
    map_cell: float | None = None,
    xsph: float = 0.0,
) -> dict:
    """The reference dam-break scene (docs/benchmarks.md): tank [-0.8, tank_end] x [0, 2] x [-0.4, 0.4],
    block [-0.8, -0.2] x [0, 1.2] x [-0.3, 0.3], water of 0.01 Pa s (ν = DAMBREAK_NU) as in tallow's
    dam-break shots."""
    tank = _tank(box_obj, [-0.8, 0.0, -0.4], [tank_end, 2.0, 0.4], map_cell)
    return _scene(radius, method, tank, ((-0.8, 0.0, -0.3), (-0.2, 1.2, 0.3)), viscosity, xsph)


def hydrostatic_scene(
    radius: float, box_obj: str, viscosity: float, map_cell: float | None = None, xsph: float = 0.0
) -> dict:
    """The hydrostatic case's column (pipeline/validation/flow.py): 0.2 x 0.4 x 0.2 m of water in a
    0.2 x 0.6 x 0.2 m tank, DFSPH."""
    tank = _tank(box_obj, [-0.1, 0.0, -0.1], [0.1, 0.6, 0.1], map_cell)
    return _scene(radius, "dfsph", tank, ((-0.1, 0.0, -0.1), (0.1, 0.4, 0.1)), viscosity, xsph)


_CHILD = r"""
import json, sys, time
import numpy as np
import pysplishsplash as sph
scene, stop, out = sys.argv[1], float(sys.argv[2]), sys.argv[3]
samples = json.loads(sys.argv[4])  # simulated times at which to record the front and the compression
base = sph.Exec.SimulatorBase()
base.init(useGui=False, sceneFile=scene, stopAt=stop, outputDir=out)
steps = [0]
marks = {"sampling_s": 0.0}
record = []
def fields():
    fm = sph.Simulation.getCurrent().getFluidModel(0)
    n = fm.numActiveParticles()
    x = np.asarray(fm.getFieldBuffer("position")).reshape(-1, 3)[:n]
    rho = np.asarray(fm.getFieldBuffer("density"))[:n] / fm.getDensity0()
    return x, rho
def on_step():
    steps[0] += 1
    t = sph.TimeManager.getCurrent().getTime()
    if steps[0] == 1:  # the first step builds the volume maps: set-up, outside the timed loop
        marks["first"] = (time.perf_counter(), t)
    while samples and t >= samples[0]:
        s0 = time.perf_counter()
        x, rho = fields()
        record.append({"time": t, "front_x": float(x[:, 0].max()), "front_x_p99": float(np.percentile(x[:, 0], 99)),
                       "mean_compression": float(np.maximum(rho - 1.0, 0.0).mean())})
        samples.pop(0)
        marks["sampling_s"] += time.perf_counter() - s0
base.setTimeStepCB(on_step)
t0 = time.perf_counter()
base.initSimulation()
base.runSimulation()
t_end = time.perf_counter()
first_wall, first_time = marks["first"]
setup = first_wall - t0
loop = t_end - first_wall - marks["sampling_s"]
# the field buffers are not to be read once the run has ended (a segfault at some sizes): the final
# state is read particle by particle
fm = sph.Simulation.getCurrent().getFluidModel(0)
n = fm.numActiveParticles()
x = np.array([fm.getPosition(i) for i in range(n)])
rho = np.array([fm.getDensity(i) for i in range(n)]) / fm.getDensity0()
simulated = sph.TimeManager.getCurrent().getTime() - first_time  # before cleanup, which frees the time manager
base.cleanup()
json.dump({"particles": n, "substeps": steps[0] - 1, "simulated_s": simulated, "setup_s": setup,
           "loop_wall_s": loop, "density": (rho * 1000.0).tolist(), "front_x": float(x[:, 0].max()),
           "inside": int(np.count_nonzero((np.abs(x[:, 0]) <= 0.81) & (x[:, 1] >= -0.01) & (np.abs(x[:, 2]) <= 0.41))),
           "samples": record},
          open(out + "/result.json", "w"))
"""


def run_scene(scene: dict, stop: float, samples: list[float] = (), threads: int | None = None) -> dict:
    """Runs one SPlisHSPlasH scene to `stop` in a child process; returns the child's result: particles,
    substeps after the first, simulated seconds and loop wall seconds after the first step (sampling
    left out), set-up seconds, final densities and per-sample front and compression."""
    import importlib.util

    # never imported here: without LD_PRELOAD its bundled libGLdispatch segfaults this process
    if importlib.util.find_spec("pysplishsplash") is None:
        raise RuntimeError("pysplishsplash is not installed (pip install pysplishsplash)")
    work = Path(tempfile.mkdtemp(prefix="tallow-peer-"))
    (work / "scene.json").write_text(json.dumps(scene, indent=1))
    (work / "child.py").write_text(_CHILD)
    env = dict(os.environ, OMP_NUM_THREADS=str(threads or os.cpu_count() or 1))
    if Path(GLDISPATCH).exists():
        env["LD_PRELOAD"] = GLDISPATCH
    proc = subprocess.run(
        [
            sys.executable,
            str(work / "child.py"),
            str(work / "scene.json"),
            str(stop),
            str(work),
            json.dumps(list(samples)),
        ],
        env=env,
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0 or not (work / "result.json").exists():
        raise RuntimeError(f"SPlisHSPlasH run failed ({proc.returncode}): {proc.stderr[-2000:]}")
    result = json.loads((work / "result.json").read_text())
    result["threads"] = env["OMP_NUM_THREADS"]
    return result


def unit_box() -> str:
    """The peer's bundled unit box (its tanks are this mesh, scaled)."""
    box = Path(sys.prefix) / "bin" / "data" / "models" / "UnitBox.obj"
    if not box.exists():
        raise RuntimeError(f"pysplishsplash's UnitBox.obj not found at {box}")
    return str(box)
