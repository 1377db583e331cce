"""Adaptive splitting validation cases (docs/validation.md): mass through the splits and merges of
a real run, and a hydrostatic column with a band of pre-split particles (the mixed-size sums of seed
eqs. 28-29 against the unsplit column's tolerance)."""

from __future__ import annotations

import math
import time

import numpy as np

from .common import CaseResult, G, _simulation

COLUMN_HEIGHT = 0.4  # m, the hydrostatic column's (as the unsplit case)
BAND = (0.15, 0.25)  # m: the pre-split band's bottom and top
COMPRESSION_TOLERANCE = 0.01  # the unsplit hydrostatic case's
CURRENT_TOLERANCE = 0.01  # spurious current: RMS speed over √(g H)
MASS_TOLERANCE = 1e-6


def band_column_shot(spacing: float, level: int) -> str:
    """The hydrostatic case's water column in its tank, with the band BAND seeded at split `level`
    (finer spacing, lighter particles, smaller kernels: eqs. 26-27) between two unsplit parts."""
    lo, hi = BAND

    def part(name: str, y0: float, y1: float, split: int) -> str:
        return f"""
[[objects]]
name = "{name}"
material = "water"
shape = {{ type = "box", min = [-0.1, {y0}, -0.1], max = [0.1, {y1}, 0.1] }}
spacing = {spacing}
phase = "liquid"
split_level = {split}
"""

    return (
        """
[shot]
name = "hydrostatic_band"
frames = [1, 100]
[domain]
min = [-0.1, 0.0, -0.1]
max = [0.1, 0.6, 0.1]
"""
        + part("below", 0.0, lo, 0)
        + part("band", lo, hi, level)
        + part("above", hi, COLUMN_HEIGHT, 0)
        + """
[solver]
max_neighbors = 192  # an unsplit particle at the band sees its half-space of level-1 ones, 3x as dense
[terms.viscosity]
[terms.xsph]
epsilon = 0.5
[terms.splitting]
[terms.splitting.merge]
enabled = false
"""
    )


def hydrostatic_band(quick: bool, arch: str, spacing: float | None = None) -> CaseResult:
    """Water column with a band of pre-split particles at rest: compression ≤ 1 % and RMS speed ≤ 1 % √(gH)."""
    s = spacing or (0.025 if quick else 0.0125)
    t_end = 0.8 if quick else 1.5
    t0 = time.perf_counter()
    sim = _simulation(band_column_shot(s, 1), arch)
    rho0 = 1000.0
    n_windows = 10
    comp, rms, peak, band_comp = [], [], 0.0, []
    for k in range(1, n_windows + 1):
        sim.advance_to(t_end * k / n_windows, k)
        st = sim.state
        sl = slice(st.n_boundary, st.n)
        rho = st.density.to_numpy()[sl]
        v = np.linalg.norm(st.velocity.to_numpy()[sl], axis=1)
        level = st.split_level.to_numpy()[sl]
        if k > n_windows // 2:  # the settled half, as the unsplit case
            comp.append(float(np.mean(np.maximum(rho / rho0 - 1, 0))))
            band_comp.append(float(np.mean(np.maximum(rho[level > 0] / rho0 - 1, 0))))
            rms.append(float(np.sqrt(np.mean(v**2))))
            peak = max(peak, float(v.max()))
    scale = math.sqrt(G * COLUMN_HEIGHT)
    err, current = float(np.mean(comp)), float(np.mean(rms)) / scale
    splitting = sim.term("splitting")
    return CaseResult(
        "hydrostatic_band",
        "mean compression after settling",
        err,
        COMPRESSION_TOLERANCE,
        err <= COMPRESSION_TOLERANCE and current <= CURRENT_TOLERANCE,
        sim.state.n_dynamic,
        round(time.perf_counter() - t0, 2),
        {
            "rms_speed_over_sqrt_gH": round(current, 5),
            "current_tolerance": CURRENT_TOLERANCE,
            "peak_speed_over_sqrt_gH": round(peak / scale, 5),
            "band_compression": round(float(np.mean(band_comp)), 5),
            "band_particles": int(np.count_nonzero(sim.state.split_level.to_numpy()[sl] > 0)),
            "splits_during_run": splitting.counts["splits"],
            "spacing": s,
        },
    )


SPLASH = """
[shot]
name = "split_mass"
frames = [1, 100]
fps = 60
[domain]
min = [-0.06, 0.0, -0.04]
max = [0.06, 0.12, 0.04]
outside = "stop"
[[objects]]
name = "water"
material = "water"
shape = {{ type = "box", min = [-0.05, 0.02, -0.03], max = [0.0, 0.07, 0.03] }}
spacing = {spacing}
phase = "liquid"
[solver]
kernel = "cubic"
reorder_every = 3
max_neighbors = 400
[terms.ghost]
[terms.viscosity]
[terms.xsph]
epsilon = 0.3
[terms.splitting]
[terms.splitting.merge]
every = 5
"""


def split_mass(quick: bool, arch: str, spacing: float | None = None) -> CaseResult:
    """A water block lands in a tank and splashes, splitting and merging: total mass kept to 1e-6."""
    s = spacing or (0.008 if quick else 0.005)
    frames = 10 if quick else 24
    t0 = time.perf_counter()
    sim = _simulation(SPLASH.format(spacing=s), arch)

    def mass() -> float:
        st = sim.state
        return float(st.mass.to_numpy()[st.n_boundary : st.n].astype(np.float64).sum())

    m0, worst, particles = mass(), 0.0, []
    for f in range(1, frames + 1):
        sim.advance_to(f / 60, f)
        worst = max(worst, abs(mass() / m0 - 1))
        particles.append(sim.state.n_dynamic)
    term = sim.term("splitting")
    levels = np.bincount(sim.state.split_level.to_numpy()[sim.state.n_boundary : sim.state.n], minlength=4)
    return CaseResult(
        "split_mass",
        "max relative change of the total mass",
        worst,
        MASS_TOLERANCE,
        worst <= MASS_TOLERANCE and term.counts["splits"] > 0,
        particles[-1],
        round(time.perf_counter() - t0, 2),
        {
            "splits": term.counts["splits"],
            "merges": term.counts["merges"],
            "seeded_particles": int(sim.layout.arrays["id"].size - sim.layout.n_boundary),
            "peak_particles": max(particles),
            "particles_by_level": [int(c) for c in levels],
            "spacing": s,
        },
    )
