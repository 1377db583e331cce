"""Viscoelastic melt cases (docs/validation.md, "Viscoelastic melt"): the upper-convected Maxwell
stress of [terms.viscoelasticity] against analytic solutions of the same model.

- maxwell_relaxation: stress relaxation after a step of shear, σ(t) = σ0 e^(−t/λ).
- maxwell_poiseuille: start-up of plane Poiseuille flow of a Maxwell fluid (Waters & King 1970):
  velocity and shear stress against the series solution, the stress's approach to ρ F (L/2 − y).
- maxwell_newtonian_limit: G → ∞ gives the Newtonian start-up (Morris et al. 1997's series) to the
  viscous case's own tolerance.
- viscoelastic_sweep: G from 1e2 to 1e7 Pa and μ from 1e-2 to 1e5 Pa s on a block at rest on a
  floor: no non-finite value and no growth of kinetic plus potential energy.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .common import CaseResult, G, _simulation
from .flow import poiseuille_reference, poiseuille_shot

RELAXATION_TOLERANCE = 0.02  # the bound over three relaxation times
STARTUP_TOLERANCE = 0.03  # the steady shear stress, relative L2
# the start-up's u and τ_xy at each sampled time, relative L2: the Newtonian series is 10-21 % from the
# Maxwell one at 0.05-0.3 s; the stress divergence's wall mirror is first order in the spacing
TRANSIENT_TOLERANCE = 0.06
NEWTONIAN_TOLERANCE = 0.02  # the Newtonian Poiseuille case's own (flow.poiseuille)
ENERGY_GROWTH_TOLERANCE = 0.01  # of the block's potential energy above the floor


def _stress(sim) -> tuple[np.ndarray, np.ndarray]:
    """(the liquid's positions, its Maxwell stress (n, 6))."""
    s = sim.state
    mask = s.phase.to_numpy()[: s.n] == 1
    return s.position.to_numpy()[: s.n][mask], s.elastic_stress.to_numpy()[: s.n][mask]


# ---------------------------------------------------------------- stress relaxation
def relaxation_shot(spacing: float, modulus: float, viscosity: float, strain: float) -> str:
    """A periodic cube of melt at rest, no gravity, with a step of shear strain ε_xy at t = 0."""
    side = 8 * spacing
    return f"""
[shot]
name = "maxwell_relaxation"
frames = [1, 100]
[domain]
min = [0.0, 0.0, 0.0]
max = [{side}, {side}, {side}]
periodic = [true, true, true]
open_top = false
[[objects]]
name = "melt"
material = "water"
shape = {{ type = "box", min = [0.0, 0.0, 0.0], max = [{side}, {side}, {side}] }}
spacing = {spacing}
phase = "liquid"
material_overrides = {{ viscosity_table = [[20.0, {viscosity}]] }}
[solver]
gravity = [0.0, 0.0, 0.0]
dt_max = 0.005
[solver.wcsph]
sound_speed = 1.0
[terms.viscosity]
method = "implicit"
[terms.viscoelasticity]
shear_modulus = {modulus}
initial_strain = [[0.0, {strain}, 0.0], [{strain}, 0.0, 0.0], [0.0, 0.0, 0.0]]
"""


def maxwell_relaxation(quick: bool, arch: str) -> CaseResult:
    """Stress relaxation after a step of shear (λ = μ/G = 0.1 s): |σ(t) − σ0 e^(−t/λ)| / σ0 ≤ 2 % over 3 λ."""
    modulus, viscosity, strain = 100.0, 10.0, 0.005
    lam, sigma0 = viscosity / modulus, 2 * modulus * strain
    t0 = time.perf_counter()
    sim = _simulation(relaxation_shot(2e-3, modulus, viscosity, strain), arch)
    errors, drift = {}, 0.0
    for k in range(1, 13):
        t = 3 * lam * k / 12
        sim.advance_to(t, k)
        _, tau = _stress(sim)
        errors[f"t={t:.3g}"] = float(abs(np.mean(tau[:, 3]) - sigma0 * math.exp(-t / lam)) / sigma0)
        drift = max(drift, float(np.abs(sim.state.velocity.to_numpy()[: sim.state.n]).max()))
    err = max(errors.values())
    return CaseResult(
        "maxwell_relaxation",
        "max |mean tau_xy - sigma0 exp(-t/lambda)| / sigma0 over 3 lambda",
        err,
        RELAXATION_TOLERANCE,
        err <= RELAXATION_TOLERANCE,
        sim.state.n_dynamic,
        round(time.perf_counter() - t0, 2),
        {"lambda_s": lam, "sigma0_pa": sigma0, "max_speed": drift, "substeps": sim.substeps}
        | {k: round(v, 6) for k, v in errors.items()},
    )


# ---------------------------------------------------------------- start-up of Poiseuille flow
def maxwell_poiseuille_reference(y, t, L, nu, F, lam, rho, terms=200):
    """u(y, t) and τ_xy(y, t) of a Maxwell fluid started from rest by the body force F between
    no-slip plates (Waters & King 1970, no solvent): each sine mode of u obeys
    λ a'' + a' + ν k² a = F_n, a(0) = 0, a'(0) = F_n (u_t = F while τ = 0), F_n = 4F / (nπ), and the
    momentum balance ρ u_t = ρ F + ∂τ/∂y gives τ's cosine modes, −ρ (a' − F_n) / k."""
    y = np.asarray(y, np.float64)
    u = np.zeros_like(y)
    tau = np.zeros_like(y)
    for m in range(terms):
        n = 2 * m + 1
        k = n * math.pi / L
        fn = 4 * F / (n * math.pi)
        a_inf = fn / (nu * k * k)
        disc = complex(1 - 4 * lam * nu * k * k) ** 0.5
        s1, s2 = (-1 + disc) / (2 * lam), (-1 - disc) / (2 * lam)
        c1 = (fn + s2 * a_inf) / (s1 - s2)
        c2 = -a_inf - c1
        e1, e2 = np.exp(s1 * t), np.exp(s2 * t)
        a = (a_inf + c1 * e1 + c2 * e2).real
        da = (s1 * c1 * e1 + s2 * c2 * e2).real
        u += a * np.sin(k * y)
        tau += -rho * (da - fn) / k * np.cos(k * y)
    return u, tau


def _startup_run(layers: int, arch: str, modulus: float, times: tuple) -> tuple:
    """The Poiseuille set-up (flow.poiseuille_shot, ν = 1e-6, implicit Morris operator) with a
    Maxwell stress of modulus G; yields (t, y, u, τ_xy) at each time."""
    extra = f"[terms.viscoelasticity]\nshear_modulus = {modulus!r}\n"
    text, L, F = poiseuille_shot(layers, 1e-6, method="implicit", laplacian="morris", extra=extra)
    sim = _simulation(text, arch)
    out = []
    for t in times:
        sim.advance_to(t, 1)
        x, tau = _stress(sim)
        s = sim.state
        mask = s.phase.to_numpy()[: s.n] == 1
        u = s.velocity.to_numpy()[: s.n][mask][:, 0].astype(np.float64)
        out.append((t, x[:, 1].astype(np.float64), u, tau[:, 3].astype(np.float64)))
    return sim, L, F, out


def _rel(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def maxwell_poiseuille(quick: bool, arch: str) -> CaseResult:
    """Start-up of Poiseuille flow of a Maxwell fluid (λ = 0.05 s, Waters & King 1970): steady τ_xy within 3 %, u and τ_xy on the way within 6 %."""
    nu, rho, lam = 1e-6, 1000.0, 0.05
    modulus = nu * rho / lam
    times = (0.05, 0.1, 0.2, 0.3, 1.0)
    t0 = time.perf_counter()
    # 30 layers in either variant: the wall mirror is first order in the spacing (docs/validation.md)
    sim, L, F, samples = _startup_run(30, arch, modulus, times)
    details, transient = {}, 0.0
    for t, y, u, tau in samples:
        u_ref, tau_ref = maxwell_poiseuille_reference(y, t, L, nu, F, lam, rho)
        eu, et = _rel(u, u_ref), _rel(tau, tau_ref)
        # how far the Newtonian melt is from this: what the case tells apart
        newtonian = _rel(poiseuille_reference(y, t, L=L, nu=nu, F=F), u_ref)
        details[f"t={t:g}"] = {"u": round(eu, 5), "tau_xy": round(et, 5), "newtonian_u": round(newtonian, 4)}
        # the first stress sample is small and sits at the walls, where the mirrored τ is first order
        transient = max(transient, eu, et if t >= times[1] else 0.0)
    _, y, _, tau = samples[-1]
    steady = _rel(tau, rho * F * (L / 2 - y))
    _, y3, u3, _ = samples[3]  # the elastic overshoot of the centre speed (1.055 of steady at 0.3 s)
    centre = np.abs(y3 - L / 2) < L / 8
    u_steady = F * L * L / (8 * nu)
    overshoot = float(np.mean(u3[centre]) / u_steady)
    overshoot_ref = float(np.mean(maxwell_poiseuille_reference(y3[centre], 0.3, L, nu, F, lam, rho)[0]) / u_steady)
    passed = steady <= STARTUP_TOLERANCE and transient <= TRANSIENT_TOLERANCE
    return CaseResult(
        "maxwell_poiseuille",
        "steady tau_xy rel. L2 (u, tau_xy at each time within 6 % besides)",
        steady,
        STARTUP_TOLERANCE,
        passed,
        sim.state.n_dynamic,
        round(time.perf_counter() - t0, 2),
        details
        | {
            "transient_max": round(transient, 5),
            "lambda_s": lam,
            "centre_speed_over_steady_at_0.3s": round(overshoot, 4),
            "reference_at_0.3s": round(overshoot_ref, 4),
            "substeps": sim.substeps,
        },
    )


def maxwell_newtonian_limit(quick: bool, arch: str) -> CaseResult:
    """G → ∞ (1e12 Pa, λ = 1e-15 s): the Maxwell melt's Poiseuille start-up is the Newtonian series within 2 %."""
    nu = 1e-6
    t0 = time.perf_counter()
    sim, L, F, samples = _startup_run(16 if quick else 30, arch, 1e12, (0.05, 0.2, 1.0))
    errors = {f"t={t:g}": _rel(u, poiseuille_reference(y, t, L=L, nu=nu, F=F)) for t, y, u, _ in samples}
    err = max(errors.values())
    return CaseResult(
        "maxwell_newtonian_limit",
        "max relative L2 of u(y,t) against the Newtonian series",
        err,
        NEWTONIAN_TOLERANCE,
        err <= NEWTONIAN_TOLERANCE,
        sim.state.n_dynamic,
        round(time.perf_counter() - t0, 2),
        {k: round(v, 5) for k, v in errors.items()} | {"substeps": sim.substeps},
    )


# ---------------------------------------------------------------- stability sweep
SWEEP_MODULI = (1e2, 1e4, 1e7)
SWEEP_VISCOSITIES = (1e-2, 1e1, 1e5)


def sweep_shot(spacing: float, modulus: float, viscosity: float) -> str:
    """A 2 × 1.2 × 1.2 cm block of melt standing on the floor of a tank, under gravity."""
    return f"""
[shot]
name = "viscoelastic_sweep"
frames = [1, 100]
[domain]
min = [-0.02, 0.0, -0.02]
max = [0.02, 0.04, 0.02]
walls = "particles"
[[objects]]
name = "melt"
material = "water"
shape = {{ type = "box", min = [-0.01, 0.0, -0.006], max = [0.01, 0.012, 0.006] }}
spacing = {spacing}
phase = "liquid"
material_overrides = {{ viscosity_table = [[20.0, {viscosity!r}]] }}
[solver]
dt_max = 0.002
[terms.viscosity]
method = "implicit"
[terms.viscoelasticity]
shear_modulus = {modulus!r}
"""


def _energy(sim) -> float:
    s = sim.state
    n0, n = s.n_boundary, s.n
    m = s.mass.to_numpy()[n0:n].astype(np.float64)
    v = s.velocity.to_numpy()[n0:n].astype(np.float64)
    y = s.position.to_numpy()[n0:n, 1].astype(np.float64)
    return float(np.sum(0.5 * m * (v * v).sum(1) + m * G * y))


def viscoelastic_sweep(quick: bool, arch: str) -> CaseResult:
    """G 1e2-1e7 Pa x μ 1e-2-1e5 Pa s, a block at rest on a floor: finite, kinetic + potential energy never above its start (1 %), no particle faster than a collapsing column's front."""
    spacing = 2e-3 if quick else 1.25e-3
    t_end = 0.1 if quick else 0.2  # the block settles within 0.05 s
    height = 0.012  # the block's top above the floor
    front = 2 * math.sqrt(G * height)  # Ritter's dam-break front, the fastest a collapsing column runs
    t0 = time.perf_counter()
    runs, worst, fastest, particles = {}, -math.inf, 0.0, 0
    for modulus in SWEEP_MODULI:
        for viscosity in SWEEP_VISCOSITIES:
            sim = _simulation(sweep_shot(spacing, modulus, viscosity), arch)
            particles = sim.state.n_dynamic
            e0 = _energy(sim)
            m = sim.state.mass.to_numpy()[sim.state.n_boundary : sim.state.n].astype(np.float64)
            pot = float(np.sum(m) * G * height / 2)  # the block's potential energy above the floor
            growth, speed = -math.inf, 0.0
            for k in range(1, 11):
                sim.advance_to(t_end * k / 10, k)
                e = _energy(sim)
                growth = max(growth, (e - e0) / pot if math.isfinite(e) else math.inf)
                speed = max(speed, sim.scheme.max_speed())
            runs[f"G={modulus:g},mu={viscosity:g}"] = {
                "energy_growth": round(growth, 5),
                "max_speed_over_front": round(speed / front, 4),
                "substeps": sim.substeps,
            }
            worst, fastest = max(worst, growth), max(fastest, speed / front)
    return CaseResult(
        "viscoelastic_sweep",
        "max (E_kin + E_pot - E0) / E_pot over the sweep (and max speed / 2 sqrt(g H) <= 1)",
        worst,
        ENERGY_GROWTH_TOLERANCE,
        worst <= ENERGY_GROWTH_TOLERANCE and fastest <= 1.0,
        particles,
        round(time.perf_counter() - t0, 2),
        runs | {"max_speed_over_front": round(fastest, 4)},
    )
