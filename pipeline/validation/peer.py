"""The dam break and the hydrostatic column run through SPlisHSPlasH (PyPI `pysplishsplash`), so that
`tallow bench accuracy` puts the peer's points beside tallow's on the same error and the same
reference. Only when the peer is installed (the dev install has it; `pip install '.[peer]'`);
tallow itself never needs it.

The scenes are tallow's cases at the same particle spacing (the peer's particle radius is half of
it): the dam break's 0.6 x 1.2 x 0.6 m column in the lengthened 2.8 m tank, the hydrostatic
0.2 x 0.4 x 0.2 m column in its 0.6 m tank, the kinematic viscosity of tallow's water in each case
(μ/ρ0) and its XSPH coefficient, the peer's DFSPH and its volume-map walls (Bender et al. 2019), at its own defaults
otherwise (pipeline/splishsplash.py). Its front and its compression are sampled
at the times tallow's cases sample theirs. Its cost is its substeps after the first (which builds
the volume maps), the sampling left out, as tallow's substep clock leaves out set-up and the first
substep.
"""

from __future__ import annotations

import importlib.util
import math
import time

import numpy as np

from .common import CaseResult, G
from .flow import (
    DAMBREAK_A,
    DAMBREAK_XSPH,
    HYDROSTATIC_XSPH,
    dambreak_result,
    dambreak_samples,
    martin_moyce_error,
)
from .stability import DFSPH_HYDROSTATIC_TOLERANCE

HYDROSTATIC_NU = 1.0e-3 / 1000.0  # water at 20 °C (materials.toml)
# the peer's volume-map cell, in particle spacings: the 0.2 m column needs 0.5 (at 1 its walls leak at
# 33 mm); the 2.8 m tank takes 2.5, whose set-up is seconds where 40³ cells cost two minutes
DAMBREAK_MAP_CELL = 1.5
HYDROSTATIC_MAP_CELL = 0.5


def installed() -> bool:
    return importlib.util.find_spec("pysplishsplash") is not None


def _cost(r: dict) -> dict:
    """What bench accuracy records of a peer run: its substeps and their wall seconds, the first
    substep costed at the others' mean (as tallow's SubstepClock does)."""
    steps = max(int(r["substeps"]), 1)
    return {"substeps": steps + 1, "wall_s": r["loop_wall_s"] * (steps + 1) / steps, "particles": r["particles"]}


def dambreak(quick: bool, arch: str, spacing: float | None = None) -> CaseResult:
    """The dam break's front against Martin & Moyce 1952 (flow.dambreak's metric), in SPlisHSPlasH DFSPH."""
    from pipeline.splishsplash import dambreak_scene, run_scene, unit_box

    s = spacing or (0.04 if quick else 0.024)
    samples = dambreak_samples()
    t0 = time.perf_counter()
    r = run_scene(
        dambreak_scene(
            s / 2,
            "dfsph",
            unit_box(),
            tank_end=2.0,
            map_cell=DAMBREAK_MAP_CELL * s,
            xsph=DAMBREAK_XSPH,
        ),
        samples[-1] + 1e-6,
        samples,
    )
    scale = math.sqrt(2 * G / DAMBREAK_A)
    ts = [0.0] + [p["time"] * scale for p in r["samples"]]
    zs = [1.0] + [(p["front_x"] + s / 2 + 0.8) / DAMBREAK_A for p in r["samples"]]
    # the same error on the front of the 99th percentile of x: how much of the lead is a few particles
    err_p99, _ = martin_moyce_error(ts, [1.0] + [(p["front_x_p99"] + s / 2 + 0.8) / DAMBREAK_A for p in r["samples"]])
    details = {"error_of_the_p99_front": round(err_p99, 4), "spacing": s, "peer_cost": _cost(r)}
    return dambreak_result(ts, zs, r["particles"], time.perf_counter() - t0, details)


def hydrostatic(quick: bool, arch: str, spacing: float | None = None) -> CaseResult:
    """The column at rest: mean compression |ρ/ρ0 − 1|⁺ over the settled half (the hydrostatic
    cases' metric and windows) in SPlisHSPlasH DFSPH, at tallow DFSPH's tolerance (the two solve to
    the same 0.05 % density error)."""
    from pipeline.splishsplash import hydrostatic_scene, run_scene, unit_box

    s = spacing or (0.025 if quick else 0.0125)
    t_end = 0.8 if quick else 1.5
    n_windows = 10
    samples = [t_end * k / n_windows for k in range(1, n_windows + 1)]
    t0 = time.perf_counter()
    r = run_scene(
        hydrostatic_scene(s / 2, unit_box(), HYDROSTATIC_NU, HYDROSTATIC_MAP_CELL * s, HYDROSTATIC_XSPH),
        t_end + 1e-6,
        samples,
    )
    settled = [p["mean_compression"] for p in r["samples"][n_windows // 2 :]]
    err = float(np.mean(settled))
    return CaseResult(
        "hydrostatic",
        "mean compression after settling",
        err,
        DFSPH_HYDROSTATIC_TOLERANCE,
        err <= DFSPH_HYDROSTATIC_TOLERANCE,
        r["particles"],
        round(time.perf_counter() - t0, 2),
        {"spacing": s, "peer_cost": _cost(r)},
    )
