"""Heat validation cases (docs/validation.md, heat): gaussian_conduction, stefan, radiative_cooling,
point_source. Each writes a shot, loads it through the normal shot path and runs the solver's heat
terms against an analytic reference.
"""

from __future__ import annotations

import math
import time

import numpy as np

from pipeline.constants import STEFAN_BOLTZMANN as SIGMA_SB
from pipeline.constants import ZERO_CELSIUS as CELSIUS

from .common import CaseResult, _simulation


def _dynamic(sim, name: str) -> np.ndarray:
    s = sim.state
    return getattr(s, name).to_numpy()[s.n_boundary : s.n]


def _budget(sim):
    from solver.services.heat_budget import HeatBudget

    return sim.service(HeatBudget)


# ---------------------------------------------------------------- Gaussian conduction (3D)
def gaussian_reference(
    x: np.ndarray, centre, sigma0: float, alpha: float, t: float, amplitude: float, period: float
) -> np.ndarray:
    """T − T∞ = A (σ0² / (σ0² + 2αt))^(3/2) exp(−r² / (2(σ0² + 2αt))), summed over the periodic images."""
    s2 = sigma0**2 + 2 * alpha * t
    out = np.zeros(len(x))
    for ix in (-1, 0, 1):
        for iy in (-1, 0, 1):
            for iz in (-1, 0, 1):
                d = x - (np.asarray(centre) + period * np.array([ix, iy, iz]))
                out += np.exp(-np.sum(d * d, axis=1) / (2 * s2))
    return amplitude * (sigma0**2 / s2) ** 1.5 * out


def _gaussian_run(per_sigma: int, arch: str, kernel: str = "cubic") -> dict:
    sigma0 = 3.0e-3
    box = 8 * sigma0
    dx = sigma0 / per_sigma
    k, rho, c = 0.21, 900.0, 2500.0
    alpha = k / (rho * c)
    t_end = sigma0**2 / (2 * alpha)  # σ² doubles: the peak falls to 35 %
    t_inf, amp = 20.0 + CELSIUS, 10.0
    text = f"""
[shot]
name = "gaussian_conduction"
frames = [1, 2]
[domain]
min = [0.0, 0.0, 0.0]
max = [{box}, {box}, {box}]
walls = "none"
periodic = [true, true, true]
[[objects]]
name = "slab"
material = "paraffin"
shape = {{ type = "box", min = [0.0, 0.0, 0.0], max = [{box}, {box}, {box}] }}
spacing = {dx}
temperature_c = 20.0
phase = "solid"
[solver]
kernel = "{kernel}"
gravity = [0.0, 0.0, 0.0]
dt_max = 1000.0
[solver.wcsph]
sound_speed = 1.0e-6
[terms.conduction]
"""
    sim = _simulation(text, arch)
    x = _dynamic(sim, "position").astype(np.float64)
    centre = np.full(3, box / 2)
    t0_field = t_inf + gaussian_reference(x, centre, sigma0, alpha, 0.0, amp, box)
    sim.set_temperature(t0_field)
    m = _dynamic(sim, "mass").astype(np.float64)
    e0 = _budget(sim).energy()
    excess0 = float(np.sum(m * c * (t0_field - t_inf)))
    absolute0 = float(np.sum(m * c * t0_field))
    steps = sim.advance_to(t_end, 2)
    x = _dynamic(sim, "position").astype(np.float64)  # the solver reorders particles by cell
    t = _dynamic(sim, "temperature").astype(np.float64)
    ref = gaussian_reference(x, centre, sigma0, alpha, t_end, amp, box)
    err = float(np.linalg.norm((t - t_inf) - ref) / np.linalg.norm(ref))
    drift = _budget(sim).energy() - e0
    return {
        "spacing": dx,
        "per_sigma": per_sigma,
        "particles": sim.state.n_dynamic,
        "substeps": steps,
        "rel_l2": err,
        "energy_drift_rel_excess": abs(drift) / excess0,
        "energy_drift_rel_total": abs(drift) / absolute0,
    }


def gaussian_conduction(
    quick: bool, arch: str, kernel: str = "cubic", resolutions: tuple[int, ...] | None = None
) -> CaseResult:
    """3D Gaussian conduction: relative L2 ≤ 1 %, energy drift ≤ 1e-5, error falls with h."""
    t0 = time.perf_counter()
    resolutions = resolutions or ((2, 3) if quick else (2, 3, 4, 6))
    runs = [_gaussian_run(n, arch, kernel) for n in resolutions]
    test = runs[-1]
    orders = [
        math.log(a["rel_l2"] / b["rel_l2"]) / math.log(a["spacing"] / b["spacing"]) for a, b in zip(runs, runs[1:])
    ]
    drift = max(r["energy_drift_rel_excess"] for r in runs)
    falls = all(b["rel_l2"] < a["rel_l2"] for a, b in zip(runs, runs[1:]))
    passed = test["rel_l2"] <= 0.01 and drift <= 1e-5 and falls
    return CaseResult(
        "gaussian_conduction",
        "relative L2 of T − T∞ at the finest h",
        test["rel_l2"],
        0.01,
        passed,
        test["particles"],
        round(time.perf_counter() - t0, 2),
        {
            "runs": [{k: (round(v, 7) if isinstance(v, float) else v) for k, v in r.items()} for r in runs],
            "orders": [round(o, 3) for o in orders],
            "max_energy_drift": drift,
            "kernel": kernel,
        },
    )


# ---------------------------------------------------------------- one-phase Stefan problem
STEFAN_TABLE = [
    (0.01, 0.0706),
    (0.05, 0.1568),
    (0.1, 0.2200),
    (0.2, 0.3064),
    (0.5, 0.4648),
    (1.0, 0.6201),
    (2.0, 0.8006),
]


def stefan_lambda(st: float) -> float:
    """Root of λ e^(λ²) erf(λ) = St / √π (bisection; the table in docs/validation.md checks it)."""
    lo, hi = 1e-6, 5.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid * math.exp(mid * mid) * math.erf(mid) < st / math.sqrt(math.pi):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def stefan_shot(dx: float, length: float, latent_heat: bool = True, boundary: str = "particles") -> str:
    cross = 6 * dx  # periodic y, z: three kernel supports
    wall = 3 * dx
    # a map does not wrap across the periodic axes: the map face reaches a support beyond them
    # (the particles stay in the domain, so they see an unbounded face)
    over = 2 * dx if boundary == "map" else 0.0
    # the wall's face sits a hair below x = 0: seeding drops object particles within half a
    # spacing of a collider, and the first layer (x = dx/2) must stay
    return f"""
[shot]
name = "stefan"
frames = [1, 2]
[domain]
min = [{-wall}, 0.0, 0.0]
max = [{length}, {cross}, {cross}]
walls = "none"
periodic = [false, true, true]
[[objects]]
name = "paraffin"
material = "paraffin"
shape = {{ type = "box", min = [0.0, 0.0, 0.0], max = [{length}, {cross}, {cross}] }}
spacing = {dx}
temperature_c = 55.0
phase = "solid"
[[colliders]]
name = "hot_face"
shape = {{ type = "box", min = [{-wall}, {-over}, {-over}], max = [{-1e-3 * dx}, {cross + over}, {cross + over}] }}
temperature_c = 80.0
conductivity = 0.21
boundary = "{boundary}"
[solver]
kernel = "cubic"
gravity = [0.0, 0.0, 0.0]
dt_max = 1000.0
[solver.wcsph]
sound_speed = 1.0e-6
[terms.conduction]
[terms.phase_change]
latent_heat = {str(latent_heat).lower()}
evaporate = false
"""


def stefan(
    quick: bool, arch: str, latent_heat: bool = True, spacing: float | None = None, boundary: str = "particles"
) -> CaseResult:
    """Paraffin melting from a face held at 80 °C: front s(t) = 2λ√(α t) within 3 % at 60 s and 600 s."""
    k, rho, c, lat, tm, tw = 0.21, 900.0, 2500.0, 2.0e5, 55.0, 80.0
    alpha = k / (rho * c)
    st = c * (tw - tm) / lat
    lam = stefan_lambda(st)
    dx = spacing or (0.3e-3 if quick else 0.2e-3)
    times = (60.0, 600.0) if latent_heat else (60.0,)
    length = 2 * lam * math.sqrt(alpha * times[-1]) * 1.3
    length = math.ceil(length / dx) * dx
    t0 = time.perf_counter()
    sim = _simulation(stefan_shot(dx, length, latent_heat, boundary), arch)
    cross = (6 * dx) ** 2
    # boundary particles impose T_w at their own positions (as ghost nodes of a finite-difference
    # grid do): the held face is the plane of the wall's first particle layer, x_face = −dx/2;
    # the material starts at x = 0, so the front from the face is the melted thickness plus |x_face|;
    # a map face (collider_map.py) is scaled to that lattice's first layer, so it is held there too
    x_face = -dx / 2 if boundary == "map" else float(sim.state.position.to_numpy()[: sim.state.n_boundary, 0].max())
    fronts, errors = {}, {}
    for t in times:
        sim.advance_to(t, 2)
        if latent_heat:
            frac = np.clip(_dynamic(sim, "enthalpy") / lat, 0.0, 1.0)  # liquid fraction (1 where molten)
        else:  # the seed's model: a particle is molten once its phase has switched
            frac = (_dynamic(sim, "phase") == 1).astype(float)
        s = float(frac.sum() * dx**3 / cross) - x_face  # melted thickness from x = 0, plus x = 0 − x_face
        ref = 2 * lam * math.sqrt(alpha * t)
        fronts[f"t={t:g}"] = {"front_mm": round(s * 1e3, 4), "exact_mm": round(ref * 1e3, 4)}
        errors[f"t={t:g}"] = (s - ref) / ref
    err = max(abs(v) for v in errors.values())
    return CaseResult(
        ("stefan" if latent_heat else "stefan_no_latent") + ("_map" if boundary == "map" else ""),
        "max |s − s_exact| / s_exact at 60 s, 600 s",
        err,
        0.03,
        err <= 0.03,
        sim.state.n_dynamic,
        round(time.perf_counter() - t0, 2),
        {
            "fronts": fronts,
            "rel_errors": {k: round(v, 5) for k, v in errors.items()},
            "stefan_number": st,
            "lambda": lam,
            "spacing": dx,
            "substeps": sim.substeps,
            "face_x_mm": x_face * 1e3,
        },
    )


def stefan_map(quick: bool, arch: str) -> CaseResult:
    """The Stefan melt with the held face a volume map (no collider particles): front within 3 % at 60 s and 600 s."""
    return stefan(quick, arch, boundary="map")


def point_source_map(quick: bool, arch: str) -> CaseResult:
    """Point-source irradiance with the screen a volume map (its surface samples cast the shadow): as point_source."""
    return point_source(quick, arch, boundary="map")


# ---------------------------------------------------------------- lumped radiative cooling
def radiative_time(temp: float, t0: float, t_inf: float, k: float) -> float:
    """t(T) of m c dT/dt = −ε σ A (T⁴ − T∞⁴), k = ε σ A / (m c) (docs/validation.md)."""
    return (
        1.0
        / (4 * k * t_inf**3)
        * (
            math.log((t0 - t_inf) * (temp + t_inf) / ((t0 + t_inf) * (temp - t_inf)))
            + 2 * (math.atan(temp / t_inf) - math.atan(t0 / t_inf))
        )
    )


def radiative_cooling(quick: bool, arch: str, dt_max: float | None = None) -> CaseResult:
    """A lumped body (one particle: Biot 0) cools by emission: t(T) within 0.5 % of the closed form.

    At 1/4, 1/2, 3/4 and all of the closed form's t(320 K), the closed form's t at the simulated T
    is compared with the simulated time."""
    t0_k, t_inf_k = 350.0, 293.0
    s = 0.015  # one particle whose A/m is that of a 1 cm sphere (A = 4.5 s² with the cubic kernel)
    text = f"""
[shot]
name = "radiative_cooling"
frames = [1, 2]
[domain]
min = [0.0, 0.0, 0.0]
max = [{4 * s}, {4 * s}, {4 * s}]
walls = "none"
[[objects]]
name = "bead"
material = "paraffin"
shape = {{ type = "box", min = [{1.2 * s}, {1.2 * s}, {1.2 * s}], max = [{2.2 * s}, {2.2 * s}, {2.2 * s}] }}
spacing = {s}
temperature_c = {t0_k - CELSIUS}
phase = "solid"
[solver]
kernel = "cubic"
gravity = [0.0, 0.0, 0.0]
dt_max = {dt_max or (2.0 if quick else 0.5)}
[solver.wcsph]
sound_speed = 1.0e-6
[terms.emission]
ambient_c = {t_inf_k - CELSIUS}
"""
    start = time.perf_counter()
    sim = _simulation(text, arch)
    sim.advance_to(1e-6, 2)  # one tiny step: the surface pass has run, T is still T0
    s_ = sim.state
    area = float(_dynamic(sim, "surface_area")[0])
    m = float(_dynamic(sim, "mass")[0])
    eps, c = 0.95, 2500.0
    k = eps * SIGMA_SB * area / (m * c)
    errors = {}
    t_end = radiative_time(320.0, t0_k, t_inf_k, k)
    for frac in (0.25, 0.5, 0.75, 1.0):
        t = frac * t_end
        sim.advance_to(t, 2)
        temp = float(_dynamic(sim, "enthalpy")[0] / c + 55.0 + CELSIUS)  # solid: h = c (T − T_m)
        errors[f"T={temp:.2f}K"] = (radiative_time(temp, t0_k, t_inf_k, k) - t) / t
    err = max(abs(v) for v in errors.values())
    return CaseResult(
        "radiative_cooling",
        "max |t_sim − t(T)| / t(T), 350 K → 320 K",
        err,
        0.005,
        err <= 0.005,
        s_.n_dynamic,
        round(time.perf_counter() - start, 2),
        {
            "rel_errors": {k_: round(v, 6) for k_, v in errors.items()},
            "k_per_K3_s": k,
            "area_m2": area,
            "mass_kg": m,
            "t_320K_s": round(t_end, 2),
            "substeps": sim.substeps,
        },
    )


# ---------------------------------------------------------------- point-source irradiance
def point_source(quick: bool, arch: str, resolution: int | None = None, boundary: str = "particles") -> CaseResult:
    """Point-source irradiance a·E·A on lit face particles within 2 %; zero in an occluder's shadow.

    A plate facing a point source, half of it behind a screen: lit front particles absorb
    a·E·A (E = P cos θ / 4πd²) within 2 %; shadowed ones and the layers behind the face absorb 0."""
    s = 2.0e-3
    d = 0.05  # source to the plate's lit face
    w = 24 * s  # plate half-width
    power, absorb = 10.0, 0.6
    z_screen = d / 2
    text = f"""
[shot]
name = "point_source"
frames = [1, 2]
[domain]
min = [{-w - 4 * s}, {-w - 4 * s}, {-0.02}]
max = [{w + 4 * s}, {w + 4 * s}, {d + 6 * s}]
walls = "none"
[[objects]]
name = "plate"
material = "paraffin"
shape = {{ type = "box", min = [{-w}, {-w}, {d}], max = [{w}, {w}, {d + 3 * s}] }}
spacing = {s}
temperature_c = 20.0
phase = "solid"
[[colliders]]
name = "screen"
shape = {{ type = "box", min = [{-w}, {-w}, {z_screen}], max = [{-s}, {w}, {z_screen + 2 * s}] }}
layers = 2
boundary = "{boundary}"
[[heat_sources]]
name = "bulb"
position = [0.0, 0.0, 0.0]
power_w = {power}
radius = 0.001
[solver]
kernel = "cubic"
gravity = [0.0, 0.0, 0.0]
dt_max = 0.01
[solver.wcsph]
sound_speed = 1.0e-6
[terms.radiation]
resolution = {resolution or (256 if quick else 512)}
"""
    start = time.perf_counter()
    sim = _simulation(text, arch)
    h0 = _dynamic(sim, "enthalpy").copy()
    ids0 = _dynamic(sim, "id").copy()
    duration = 0.1
    sim.advance_to(duration, 2)
    order = np.argsort(_dynamic(sim, "id"))
    back = np.argsort(ids0)
    x = _dynamic(sim, "position")[order].astype(np.float64)
    m = _dynamic(sim, "mass")[order].astype(np.float64)
    area = _dynamic(sim, "surface_area")[order].astype(np.float64)
    q = (_dynamic(sim, "enthalpy")[order] - h0[back]) * m / duration  # absorbed power (W)
    dist = np.linalg.norm(x, axis=1)
    cos = x[:, 2] / dist  # the lit face's outward normal is −z, the direction to the source −x/d
    expected = absorb * power * cos * area / (4 * math.pi * dist**2)
    front = np.abs(x[:, 2] - (d + s / 2)) < 1e-6
    inner = (np.abs(x[:, 0]) < w - 3 * s) & (np.abs(x[:, 1]) < w - 3 * s)
    shadow_edge = -s * (d / z_screen)  # the screen's edge x = −s projected onto the plate
    lit = front & inner & (x[:, 0] > shadow_edge + 3 * s)
    dark = front & inner & (x[:, 0] < shadow_edge - 3 * s)
    behind = ~front & inner
    rel = np.abs(q[lit] / expected[lit] - 1.0)
    err = float(rel.max()) if lit.any() else 1.0
    dark_q = float(np.abs(q[dark]).max()) if dark.any() else 1.0
    behind_q = float(np.abs(q[behind]).max())
    # a particle of a flat face stands for one lattice cell face of it: A = s²
    area_err = float(np.abs(area[lit] / s**2 - 1.0).max()) if lit.any() else 1.0
    passed = bool(
        lit.sum() > 10 and dark.sum() > 10 and err <= 0.02 and dark_q == 0.0 and behind_q == 0.0 and area_err <= 0.01
    )
    return CaseResult(
        "point_source_map" if boundary == "map" else "point_source",
        "max |Q / (a E A) − 1| over lit face particles",
        err,
        0.02,
        passed,
        sim.state.n_dynamic,
        round(time.perf_counter() - start, 2),
        {
            "lit": int(lit.sum()),
            "shadowed": int(dark.sum()),
            "area_vs_s2": area_err,
            "max_shadowed_W": dark_q,
            "max_behind_face_W": behind_q,
            "mean_lit_W": float(q[lit].mean()) if lit.any() else 0.0,
        },
    )
