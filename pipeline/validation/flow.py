"""Flow validation cases (docs/validation.md): hydrostatic, poiseuille, dambreak, stickiness. Each builds
its set-up as a shot file, loads it through the normal shot path, runs the solver and measures its
error against a reference no one here chose.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from pipeline.shot import load_shot

from .common import WAX_SLOPE_CASE, CaseResult, G, _liquid, _simulation

# ---------------------------------------------------------------- hydrostatic column
HYDROSTATIC_TOLERANCE = 0.01  # mean compression after settling
HYDROSTATIC_XSPH = 0.5
DAMBREAK_XSPH = 0.05


def hydrostatic_shot(spacing: float, name: str = "hydrostatic", solver: str = "", walls: str = "particles") -> str:
    """A 0.2 x 0.4 x 0.2 m water column in a 0.6 m tank; `solver` is an extra TOML block, `walls`
    the tank's (boundary particles or the map)."""
    return f"""
[shot]
name = "{name}"
frames = [1, 100]
[domain]
min = [-0.1, 0.0, -0.1]
max = [0.1, 0.6, 0.1]
walls = "{walls}"
[[objects]]
name = "water"
material = "water"
shape = {{ type = "box", min = [-0.1, 0.0, -0.1], max = [0.1, 0.4, 0.1] }}
spacing = {spacing}
phase = "liquid"
{solver}
[terms.viscosity]
[terms.xsph]
epsilon = {HYDROSTATIC_XSPH}
"""


def hydrostatic(quick: bool, arch: str, spacing: float | None = None, walls: str = "particles") -> CaseResult:
    """Column of water at rest: mean compression |ρ/ρ0 − 1|⁺ after settling ≤ 1 %, nothing leaks."""
    s = spacing or (0.025 if quick else 0.0125)
    t_end = 0.8 if quick else 1.5
    text = hydrostatic_shot(s, walls=walls)
    t0 = time.perf_counter()
    sim = _simulation(text, arch)
    comp, leaks, samples = [], 0, 0
    rho0 = 1000.0
    n_windows = 10
    for k in range(1, n_windows + 1):
        sim.advance_to(t_end * k / n_windows, k)
        liq = _liquid(sim)
        if k > n_windows // 2:  # settled half
            comp.append(float(np.mean(np.maximum(liq["density"] / rho0 - 1, 0))))
        x = liq["position"]
        leaks = max(
            leaks,
            int(
                np.count_nonzero(
                    (x[:, 0] < -0.1) | (x[:, 0] > 0.1) | (x[:, 2] < -0.1) | (x[:, 2] > 0.1) | (x[:, 1] < 0.0)
                )
            ),
        )
        samples += 1
    # pressure against p = ρ0 g (H − y) (reported)
    p = sim.state.pressure.to_numpy()[sim.state.n_boundary : sim.state.n]
    y = sim.state.position.to_numpy()[sim.state.n_boundary : sim.state.n, 1]
    height = float(y.max() + s / 2)
    ref = rho0 * G * (height - y)
    p_err = float(np.linalg.norm(p - ref) / np.linalg.norm(ref))
    err = float(np.mean(comp))
    return CaseResult(
        "hydrostatic_map" if walls == "map" else "hydrostatic",
        "mean compression after settling",
        err,
        HYDROSTATIC_TOLERANCE,
        err <= HYDROSTATIC_TOLERANCE and leaks == 0,
        len(y),
        round(time.perf_counter() - t0, 2),
        {
            "leaked_particles": leaks,
            "pressure_rel_l2": round(p_err, 4),
            "max_compression": float(
                np.max(np.maximum(sim.state.density.to_numpy()[sim.state.n_boundary : sim.state.n] / rho0 - 1, 0))
            ),
            "spacing": s,
        },
    )


# ---------------------------------------------------------------- Poiseuille start-up
def poiseuille_reference(y, t, L=1e-3, nu=1e-6, F=2e-4, terms=200):
    u = F / (2 * nu) * y * (L - y)
    for n in range(terms):
        k = 2 * n + 1
        u -= (
            4
            * F
            * L**2
            / (nu * math.pi**3 * k**3)
            * np.sin(k * math.pi * y / L)
            * math.exp(-k * k * math.pi**2 * nu * t / L**2)
        )
    return u


def poiseuille_shot(
    layers: int,
    nu: float = 1e-6,
    kernel: str = "cubic",
    method: str = "explicit",
    laplacian: str = "morris",
    walls: str = "particles",
    extra: str = "",
) -> tuple[str, float, float]:
    """The start-up flow between plates y = 0 and L = 1 mm, driven by the body force F along x
    (periodic in x and z), `layers` particles across; `extra`: more TOML (a term). Returns (the
    shot, L, F)."""
    L, F = 1e-3, 2e-4 * (nu / 1e-6)
    s = L / layers
    lx, lz = 8 * s, 6 * s
    u_max = F * L**2 / (8 * nu)
    # Morris et al. 1997 size c so that density varies by δ ≈ 1 %: c² ≥ max(U², ν U / L, F L) / δ
    sound_speed = math.sqrt(max(u_max**2, nu * u_max / L, F * L) / 0.01)
    text = f"""
[shot]
name = "poiseuille"
frames = [1, 100]
[domain]
min = [0.0, 0.0, 0.0]
max = [{lx}, {L}, {lz}]
periodic = [true, false, true]
open_top = false
walls = "{walls}"
[[objects]]
name = "fluid"
material = "water"
shape = {{ type = "box", min = [0.0, 0.0, 0.0], max = [{lx}, {L}, {lz}] }}
spacing = {s}
phase = "liquid"
material_overrides = {{ viscosity_table = [[20.0, {nu * 1000.0}]] }}
[solver]
kernel = "{kernel}"
gravity = [{F}, 0.0, 0.0]
dt_max = 1.0
[solver.wcsph]
sound_speed = {sound_speed}
clamp_negative = false
[terms.viscosity]
method = "{method}"
laplacian = "{laplacian}"
{extra}"""
    return text, L, F


def poiseuille(
    quick: bool,
    arch: str,
    laplacian: str = "morris",
    nu: float = 1e-6,
    kernel: str = "cubic",
    method: str = "explicit",
    times: tuple | None = None,
    layers: int | None = None,
    walls: str = "particles",
) -> CaseResult:
    """Morris, Fox & Zhu 1997 start-up flow between plates: relative L2 of u(y, t) ≤ 2 %."""
    n = layers or (16 if quick else 30)
    text, L, F = poiseuille_shot(n, nu, kernel, method, laplacian, walls)
    if times is None:
        times = (0.05, 0.2, 1.0) if nu == 1e-6 else (0.05 * 1e-6 / nu, 0.2 * 1e-6 / nu, 1.0 * 1e-6 / nu)
    t0 = time.perf_counter()
    sim = _simulation(text, arch)
    errors = {}
    for t in times:
        sim.advance_to(t, 1)
        liq = _liquid(sim)
        y, u = liq["position"][:, 1].astype(np.float64), liq["velocity"][:, 0].astype(np.float64)
        ref = poiseuille_reference(y, t, L=L, nu=nu, F=F)
        errors[f"t={t:g}"] = float(np.linalg.norm(u - ref) / np.linalg.norm(ref))
    err = max(errors.values())
    name = ("poiseuille" if nu == 1e-6 else f"poiseuille_nu{nu:g}") + ("_map" if walls == "map" else "")
    extra = {}
    visc = next(t for t in sim.terms if t.name == "viscosity")
    if hasattr(visc, "cg_stats"):
        extra = {
            "cg": dict(visc.cg_stats),
            "substeps": sim.substeps,
            "dt_over_explicit_limit": round(sim.time / max(sim.substeps, 1) / visc.explicit_limit(), 2),
        }
    return CaseResult(
        name,
        "max relative L2 of u(y,t)",
        err,
        0.02,
        err <= 0.02,
        sim.state.n_dynamic,
        round(time.perf_counter() - t0, 2),
        {k: round(v, 5) for k, v in errors.items()}
        | {"laplacian": laplacian, "kernel": kernel, "layers": n, "method": method}
        | extra,
    )


# ---------------------------------------------------------------- dam break
MARTIN_MOYCE = [
    (0.832, 1.217),
    (1.219, 1.474),
    (1.997, 2.292),
    (2.547, 2.995),
    (3.345, 4.134),
    (4.034, 4.944),
    (4.418, 5.881),
    (5.091, 6.980),
    (5.685, 7.945),
    (6.306, 8.966),
]


def dambreak_shot(
    spacing: float,
    frames: int,
    name: str = "dambreak",
    xsph: float = DAMBREAK_XSPH,
    kernel: str = "cubic",
    tank_end: float = 0.8,
    scheme: str = "wcsph",
    dfsph_cfl: float | None = None,
    walls: str = "particles",
) -> str:
    step = f"[solver.dfsph]\ncfl = {dfsph_cfl}\n" if dfsph_cfl is not None else ""
    return f"""
[shot]
name = "{name}"
frames = [1001, {1000 + frames}]
fps = 24
[domain]
min = [-0.8, 0.0, -0.4]
max = [{tank_end}, 2.0, 0.4]
walls = "{walls}"
[[objects]]
name = "water"
material = "water"
shape = {{ type = "box", min = [-0.8, 0.0, -0.3], max = [-0.2, 1.2, 0.3] }}
spacing = {spacing}
phase = "liquid"
material_overrides = {{ viscosity_table = [[20.0, 0.01]] }}
[solver]
scheme = "{scheme}"
kernel = "{kernel}"
[terms.viscosity]
{step}[terms.xsph]
epsilon = {xsph}
"""


DAMBREAK_A = 0.6  # m, the column's width (and Martin & Moyce's a)
DAMBREAK_TOLERANCE = 0.05


def dambreak_samples(samples: int = 24) -> list[float]:
    """The simulated times at which the front is sampled: T = t √(2g/a) up to 3, evenly."""
    t_max = 3.0 / math.sqrt(2 * G / DAMBREAK_A)
    return [t_max * k / samples for k in range(1, samples + 1)]


def martin_moyce_error(ts: list[float], zs: list[float]) -> tuple[float, dict]:
    """(max |Z − Z_MM| / Z_MM, per-T relative errors) for the front history Z(T), T ≤ its last."""
    rel = {f"T={T}": (float(np.interp(T, ts, zs)) - Z) / Z for T, Z in MARTIN_MOYCE if T <= ts[-1]}
    return max(abs(v) for v in rel.values()), rel


def dambreak(
    quick: bool,
    arch: str,
    spacing: float | None = None,
    scheme: str = "wcsph",
    dfsph_cfl: float | None = None,
    walls: str = "particles",
) -> CaseResult:
    """Front position z/a against Martin & Moyce 1952 for T = t √(2g/a) ≤ 3: max relative error ≤ 5 %.

    The bench tank (1.6 m) stops the front at Z = 2.67 before T = 2.5; this case lengthens the tank
    to 2.8 m so that the front runs free for every T ≤ 3 (the column is the bench's, a = 0.6 m)."""
    a = DAMBREAK_A
    s = spacing or (0.04 if quick else 0.024)
    t0 = time.perf_counter()
    sim = _simulation(dambreak_shot(s, 13, tank_end=2.0, scheme=scheme, dfsph_cfl=dfsph_cfl, walls=walls), arch)
    ts, zs = [0.0], [1.0]
    for k, t in enumerate(dambreak_samples(), start=1):
        sim.advance_to(t, 1000 + k)
        x = _liquid(sim)["position"][:, 0]
        ts.append(t * math.sqrt(2 * G / a))
        zs.append(float((x.max() + s / 2 + 0.8) / a))
    name = "dambreak_map" if walls == "map" else "dambreak"
    return dambreak_result(ts, zs, sim.state.n_dynamic, time.perf_counter() - t0, {"spacing": s}, name)


def hydrostatic_map(quick: bool, arch: str) -> CaseResult:
    """The water column at rest in a tank whose walls are a map (no wall particles): mean compression ≤ 1 %, nothing leaks."""
    return hydrostatic(quick, arch, walls="map")


def poiseuille_map(quick: bool, arch: str) -> CaseResult:
    """The start-up flow between plates that are map walls (no-slip by the walls' integral): relative L2 of u(y, t) ≤ 2 %."""
    return poiseuille(quick, arch, walls="map")


def dambreak_map(quick: bool, arch: str) -> CaseResult:
    """The dam break in a tank whose walls are a map (no wall particles): front against Martin & Moyce within 5 %."""
    return dambreak(quick, arch, walls="map")


def stickiness_map(quick: bool, arch: str) -> CaseResult:
    """The stickiness ordering with the slope and the plate as volume maps (no collider particles): travel rises strictly with α."""
    return stickiness(quick, arch, boundary="map")


def dambreak_result(
    ts: list[float], zs: list[float], particles: int, seconds: float, details: dict, name: str = "dambreak"
) -> CaseResult:
    """The dam-break case's result for a front history Z(T), tallow's or the peer's."""
    err, rel = martin_moyce_error(ts, zs)
    return CaseResult(
        name,
        "max |Z − Z_MM| / Z_MM for T ≤ 3",
        err,
        DAMBREAK_TOLERANCE,
        err <= DAMBREAK_TOLERANCE,
        particles,
        round(seconds, 2),
        {k: round(v, 4) for k, v in rel.items()} | details,
    )


# ---------------------------------------------------------------- stickiness (seed figs. 27-29)
def stickiness(quick: bool, arch: str, boundary: str = "particles") -> CaseResult:
    """The same blob on the same slope with α = 0.2, 0.5, 0.8 travels strictly farther as α grows."""
    src = WAX_SLOPE_CASE.read_text()
    if boundary == "map":  # the slope and the plate as volume maps (solver/collider_map.py)
        src = src.replace("\n[[colliders]]\n", '\n[[colliders]]\nboundary = "map"\n')
    duration = 0.6 if quick else 1.5
    travel, airborne = {}, {}
    t0 = time.perf_counter()
    particles = 0
    from solver.simulate import Simulation

    for alpha in (0.2, 0.5, 0.8):
        text = src.replace("friction = 0.5", f"friction = {alpha}")
        folder = Path(tempfile.mkdtemp(prefix="tallow-validate-"))
        (folder / "case.toml").write_text(text)
        shot = load_shot(folder / "case.toml")
        sim = Simulation(shot, arch)
        start = _liquid(sim)["position"].mean(0)
        sim.advance_to(duration, 1)
        liq = _liquid(sim)
        travel[alpha] = float(np.linalg.norm(liq["position"].mean(0) - start))
        airborne[alpha] = _airborne(sim)
        particles = sim.state.n_dynamic
    increasing = travel[0.2] < travel[0.5] < travel[0.8]
    ratio = travel[0.2] / travel[0.8] if travel[0.8] > 0 else 1.0
    passed = increasing and airborne[0.2] == 0
    return CaseResult(
        "stickiness_map" if boundary == "map" else "stickiness",
        "travel(0.2)/travel(0.8) (must rise strictly with alpha)",
        ratio,
        1.0,
        passed,
        particles,
        round(time.perf_counter() - t0, 2),
        {
            "travel_m": {str(k): round(v, 5) for k, v in travel.items()},
            "airborne_at": {str(k): v for k, v in airborne.items()},
            "duration_s": duration,
        },
    )


def _airborne(sim) -> int:
    """Liquid particles with no solid and no liquid neighbour (in free flight off the surface)."""
    s, g = sim.state, sim.grid
    g.build()
    counts = g.neighbor_count.to_numpy()[s.n_boundary : s.n]
    phase = s.phase.to_numpy()[s.n_boundary : s.n]
    return int(np.count_nonzero((phase == 1) & (counts == 0)))
