"""Stability validation cases: hydrostatic_dfsph, poiseuille_implicit, cantilever,
viscosity_sweep. The incompressible scheme, implicit viscosity, elastic solids and the viscosity
sweep, each built as a shot and run through the normal solver path.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .common import WAX_SLOPE_CASE, CaseResult, G, _liquid, _shot, _simulation
from .flow import hydrostatic_shot, poiseuille


def _fresh_density(sim) -> np.ndarray:
    """ρ of the liquid at the current positions (the scheme's last density is one move behind)."""
    sim.scheme.build_and_density()
    s = sim.state
    phase = s.phase.to_numpy()[: s.n]
    return s.density.to_numpy()[: s.n][phase == 1]


# ---------------------------------------------------------------- DFSPH hydrostatic column
DFSPH_HYDROSTATIC_TOLERANCE = 0.001  # mean compression after settling


def hydrostatic_dfsph(quick: bool, arch: str, spacing: float | None = None, walls: str = "particles") -> CaseResult:
    """DFSPH water column at rest: mean compression |ρ/ρ0 − 1|⁺ after settling ≤ 0.1 %, nothing leaks."""
    s = spacing or (0.025 if quick else 0.0125)
    t_end = 0.8 if quick else 1.5
    text = hydrostatic_shot(
        s,
        "hydrostatic_dfsph",
        solver="""[solver]
scheme = "dfsph"
kernel = "cubic"
[solver.dfsph]
max_density_error = 0.0005""",
        walls=walls,
    )
    t0 = time.perf_counter()
    sim = _simulation(text, arch)
    rho0, comp, interior, leaks, drift = 1000.0, [], [], 0, []
    n_windows = 10
    for k in range(1, n_windows + 1):
        sim.advance_to(t_end * k / n_windows, k)
        liq = _liquid(sim)
        rho = _fresh_density(sim) / rho0
        if k > n_windows // 2:
            comp.append(float(np.mean(np.maximum(rho - 1, 0))))
            y = liq["position"][:, 1]
            inner = y < 0.4 - 2 * s  # below the surface layers, whose kernels stick out
            interior.append(float(np.mean(np.abs(rho[inner] - 1))))
            drift.append(float(np.max(np.linalg.norm(liq["velocity"], axis=1))))
        x = liq["position"]
        leaks = max(
            leaks,
            int(
                np.count_nonzero(
                    (x[:, 0] < -0.1) | (x[:, 0] > 0.1) | (x[:, 2] < -0.1) | (x[:, 2] > 0.1) | (x[:, 1] < 0.0)
                )
            ),
        )
    err = float(np.mean(comp))
    sch = sim.scheme
    steps = max(sch.totals["substeps"], 1)
    return CaseResult(
        "hydrostatic_dfsph_map" if walls == "map" else "hydrostatic_dfsph",
        "mean compression after settling (DFSPH)",
        err,
        DFSPH_HYDROSTATIC_TOLERANCE,
        err <= DFSPH_HYDROSTATIC_TOLERANCE and leaks == 0,
        sim.state.n_dynamic,
        round(time.perf_counter() - t0, 2),
        {
            "leaked_particles": leaks,
            "interior_mean_abs_error": round(float(np.mean(interior)), 6),
            "max_speed_settled": round(max(drift), 5),
            "substeps": sim.substeps,
            "density_iterations_per_step": round(sch.totals["density_iterations"] / steps, 2),
            "divergence_iterations_per_step": round(sch.totals["divergence_iterations"] / steps, 2),
            "spacing": s,
        },
    )


def hydrostatic_dfsph_map(quick: bool, arch: str) -> CaseResult:
    """The DFSPH water column at rest in a tank whose walls are a map: mean compression ≤ 0.1 %, nothing leaks."""
    return hydrostatic_dfsph(quick, arch, walls="map")


# ---------------------------------------------------------------- implicit Poiseuille
def poiseuille_implicit(quick: bool, arch: str) -> CaseResult:
    """Implicit viscosity, Poiseuille at ν = 1e-6 and 1e-2 m²/s: steady u(y) within 2 % (relative L2)."""
    t0 = time.perf_counter()
    runs = {}
    # ν = 1e-6: the start-up curve and the steady profile (t = L²/ν); dt is the sound-speed CFL one,
    # 14× the explicit limit. ν = 1e-2: steady only (t = 3, 5 L²/ν), dt ~ 1000× the explicit limit
    # (backward Euler is not accurate on the start-up transient at that step; it is not asked to be).
    for nu, times in ((1e-6, (0.2, 1.0)), (1e-2, (3e-4, 5e-4))):
        r = poiseuille(quick, arch, laplacian="morris", nu=nu, method="implicit", times=times)
        runs[f"nu={nu:g}"] = r
    err = max(r.error for r in runs.values())
    return CaseResult(
        "poiseuille_implicit",
        "max relative L2 of u(y) (implicit, both ν)",
        err,
        0.02,
        err <= 0.02,
        max(r.particles for r in runs.values()),
        round(time.perf_counter() - t0, 2),
        {
            k: {
                "error": round(r.error, 5),
                **{
                    d: v
                    for d, v in r.details.items()
                    if d in ("cg", "substeps", "dt_over_explicit_limit") or d.startswith("t=")
                },
            }
            for k, r in runs.items()
        },
    )


# ---------------------------------------------------------------- cantilever
def cantilever_shot(
    spacing: float,
    layers: int,
    slender: int,
    youngs: float,
    poisson: float = 0.0,
    damping: float = 0.0,
    frames: int = 48,
) -> tuple[str, dict]:
    """A square beam `layers` particles thick and `slender` thicknesses long along +x, clamped over
    three particle layers behind x = 0 (the clamp face); gravity −y."""
    t = layers * spacing
    L = slender * t
    a = 3 * spacing
    geo = {"L": L, "t": t, "clamp": a}
    text = f"""
[shot]
name = "cantilever"
frames = [1, {frames}]
fps = 24
[domain]
min = [{-a}, {-0.5 * L - t}, {-t}]
max = [{L + t}, {t}, {t}]
walls = "none"
[[objects]]
name = "beam"
material = "paraffin"
shape = {{ type = "box", min = [{-a}, {-t / 2}, {-t / 2}], max = [{L}, {t / 2}, {t / 2}] }}
spacing = {spacing}
phase = "solid"
material_overrides = {{ youngs_modulus = {youngs}, poisson_ratio = {poisson} }}
[solver]
scheme = "dfsph"
kernel = "cubic"
dt_max = 1.0e-3
[terms.elasticity]
cfl = 0.8
damping = {damping}
clamp = "mirror"
anchor = {{ type = "box", min = [{-a - spacing}, {-t}, {-t}], max = [0.0, {t}, {t}] }}
"""
    return text, geo


def cantilever(quick: bool, arch: str, layers: int | None = None) -> CaseResult:
    """Elastic cantilever under its own weight: tip deflection within 5 % of ρgAL⁴/(8EI)."""
    s = 0.01
    # discretisation error: nodal quadrature of ∫y² dA is (1 − 1/layers²) low (4 layers: δ +6.7 %,
    # 6: +2.9 %), and the beam's shear adds (E/G)(t/L)²/(3κ) to Euler-Bernoulli (L/t = 8: +1.25 %)
    slender = 8 if quick else 10
    layers = layers or (6 if quick else 8)
    rho = 900.0  # paraffin
    t = layers * s
    L = slender * t
    # E for a tip deflection of 2 % of L (small-deflection theory): δ = 12 ρ g L⁴ / (8 E t²)
    E = 12 * rho * G * L**4 / (8 * 0.02 * L * t**2)
    I = t**4 / 12
    A = t * t
    omega = 1.875**2 / L**2 * math.sqrt(E * I / (rho * A))  # first mode (docs/validation.md)
    damping = 2.0 * omega  # ~critical for the first mode: settles in about one period
    period = 2 * math.pi / omega
    t_end = (1.75 if quick else 2.5) * period
    text, geo = cantilever_shot(s, layers, slender, E, 0.0, damping)
    t0 = time.perf_counter()
    sim = _simulation(text, arch)
    x0 = sim.state.position.to_numpy()[sim.state.n_boundary : sim.state.n].copy()
    ids0 = sim.state.id.to_numpy()[sim.state.n_boundary : sim.state.n].copy()
    tip_rest = x0[:, 0] > L - s
    tip_ids = set(ids0[tip_rest].tolist())
    samples = []
    for k in range(1, 9):
        sim.advance_to(t_end * k / 8, k)
        x = sim.state.position.to_numpy()[sim.state.n_boundary : sim.state.n]
        ids = sim.state.id.to_numpy()[sim.state.n_boundary : sim.state.n]
        order = np.argsort(ids)
        rest = x0[np.argsort(ids0)]
        disp = x[order] - rest
        tip = np.isin(np.sort(ids), list(tip_ids))
        samples.append(float(-disp[tip, 1].mean()))
    x_tip = float(L - s / 2)
    q = rho * G * A
    expected_end = q * L**4 / (8 * E * I)
    expected = q * x_tip**2 * (6 * L**2 - 4 * L * x_tip + x_tip**2) / (24 * E * I)  # at the tip particles
    measured = float(np.mean(samples[-2:]))
    err = abs(measured - expected) / expected
    settled = abs(samples[-1] - samples[-2]) / expected
    elastic = next(t for t in sim.terms if t.name == "elasticity")
    return CaseResult(
        "cantilever",
        "|δ − ρgAL⁴/(8EI)| / δ (tip)",
        err,
        0.05,
        err <= 0.05 and settled < 0.01,
        sim.state.n_dynamic,
        round(time.perf_counter() - t0, 2),
        {
            "tip_deflection_m": round(measured, 6),
            "expected_m": round(expected, 6),
            "expected_at_x=L_m": round(expected_end, 6),
            "E_Pa": round(E),
            "L_m": L,
            "t_m": t,
            "layers": layers,
            "history_m": [round(v, 6) for v in samples],
            "settled_change": round(settled, 5),
            "substeps": sim.substeps,
            "anchored": elastic.anchored_count,
            "max_strain": round(float(elastic.max_strain[None]), 5),
        },
    )


# ---------------------------------------------------------------- viscosity sweep (hard cases)
SWEEP_MU = (1e-3, 1e-1, 10.0, 1e3, 1e5)


def _wax_slope_text(mu: float, method: str, scheme: str | None = None) -> str:
    src = WAX_SLOPE_CASE.read_text()
    old = "material_overrides = { viscosity_table = [[20.0, 0.5]] }"
    assert old in src, f"{WAX_SLOPE_CASE} changed: update the sweep's override"
    text = src.replace(old, f"material_overrides = {{ viscosity_table = [[20.0, {mu!r}]] }}")
    text = text.replace('[terms.viscosity]\nmethod = "explicit"', f'[terms.viscosity]\nmethod = "{method}"')
    if scheme is not None:
        text = text.replace('scheme = "wcsph"', f'scheme = "{scheme}"')
    return text


def _front(x: np.ndarray) -> float:
    """The blob's downhill front: the 90th percentile of x over the liquid (a few splashed particles
    ahead of the blob are not its front; the leading particle is reported apart)."""
    return float(np.quantile(x[:, 0], 0.9))


def sweep_run(
    mu: float, method: str, duration: float, arch: str, step_budget: int | None = None, scheme: str | None = None
) -> dict:
    """One wax-slope run; returns front and centroid travel along x (down the slope), wall time per
    simulated second, substeps; or, for an explicit run whose viscous limit would need more than
    `step_budget` substeps, the first step's verdict without running it."""
    from solver.simulate import Simulation, SimulationDiverged, TimeStepTooSmall

    sim = Simulation(_shot(_wax_slope_text(mu, method, scheme)), arch)
    liq = _liquid(sim)
    spacing = 0.004
    front0 = _front(liq["position"])
    centre0 = liq["position"].mean(0)
    liq0_max = liq["position"][:, 0].max()
    out = {"mu": mu, "method": method, "particles": sim.state.n_dynamic}
    if step_budget is not None:
        sim.scheme.prime()
        sim._primed = True
        dt, reason = min(sim.dt_limits())
        out["dt_first"] = dt
        out["dt_reason"] = reason
        if duration / dt > step_budget:
            try:
                sim.advance_to(min(duration, 50 * dt), 1)  # a few substeps: the verdict
                out.update(status="not run", note=f"needs ~{duration / dt:.3g} substeps (dt {dt:.3g} s, '{reason}')")
            except (TimeStepTooSmall, SimulationDiverged) as exc:
                out.update(status=type(exc).__name__, note=str(exc))
            return out
    t0 = time.perf_counter()
    frames = 8
    try:
        for k in range(1, frames + 1):
            sim.advance_to(duration * k / frames, k)
    except (SimulationDiverged, TimeStepTooSmall) as exc:
        out.update(status=type(exc).__name__, note=str(exc))
        return out
    wall = time.perf_counter() - t0
    liq = _liquid(sim)
    x = liq["position"]
    finite = bool(np.isfinite(x).all() and np.isfinite(liq["velocity"]).all())
    visc = next(t for t in sim.terms if t.name == "viscosity")
    out.update(
        status="ok" if finite else "nan",
        front_travel=_front(x) - front0,
        centroid_travel=float(np.linalg.norm(x.mean(0) - centre0)),
        front_speed=(_front(x) - front0) / duration,
        substeps=sim.substeps,
        leading_particle_travel=float(x[:, 0].max()) - float(liq0_max),
        wall_per_sim_s=wall / duration,
        spacing=spacing,
    )
    if hasattr(visc, "cg_stats"):
        st = visc.cg_stats
        out["cg_iterations_per_solve"] = round(st["iterations"] / max(st["solves"], 1), 1)
        out["cg_unconverged"] = st["unconverged"]
    return out


def viscosity_sweep(quick: bool, arch: str) -> CaseResult:
    """Wax slope at μ = 1e-3 … 1e5 Pa·s (implicit): no NaN, front speed falls with μ, 1e5 barely moves."""
    # the shot's own WCSPH (sound-speed CFL, ~1e-4 s steps) and DFSPH (dt_max 1e-3 s); quick: DFSPH
    schemes = ("dfsph",) if quick else ("wcsph", "dfsph")
    # the domain has no walls: past ~0.5 s the runny blobs slide off the plate's end (x = 0.16) and
    # fall, so the front stops meaning the blob's (a 1 s DFSPH run had 1e-1 "ahead" of 1e-3 that way)
    duration = 0.25 if quick else 0.4
    budget = 2000 if quick else 40000  # explicit runs needing more substeps: first steps only, reported
    t0 = time.perf_counter()
    details, passed, ratio, particles = {"duration_s": duration}, True, 0.0, 0
    for scheme in schemes:
        implicit = [sweep_run(mu, "implicit", duration, arch, scheme=scheme) for mu in SWEEP_MU]
        explicit = [
            sweep_run(mu, "explicit", duration, arch, step_budget=budget, scheme=scheme)
            for mu in (SWEEP_MU if not quick else (SWEEP_MU[0], *SWEEP_MU[-2:]))
        ]
        ok = all(r["status"] == "ok" for r in implicit)
        speeds = [r.get("front_speed", float("nan")) for r in implicit]
        falling = ok and all(a > b for a, b in zip(speeds, speeds[1:]))
        stiff = implicit[-1]
        barely = ok and stiff["centroid_travel"] < stiff["spacing"] and stiff["front_travel"] < stiff["spacing"]
        r_s = (stiff.get("front_speed", 1.0) / speeds[0]) if ok and speeds[0] > 0 else 1.0
        passed = passed and ok and falling and barely and r_s < 0.05
        ratio = max(ratio, r_s)
        particles = implicit[0]["particles"]

        def row(r):
            keep = (
                "status",
                "front_speed",
                "front_travel",
                "centroid_travel",
                "leading_particle_travel",
                "substeps",
                "wall_per_sim_s",
                "cg_iterations_per_solve",
                "cg_unconverged",
                "note",
            )
            return {k: (round(v, 5) if isinstance(v, float) else v) for k, v in r.items() if k in keep}

        details[scheme] = {
            "monotone": falling,
            "barely_moves_at_1e5": barely,
            "implicit": {f"{r['mu']:g}": row(r) for r in implicit},
            "explicit": {f"{r['mu']:g}": row(r) for r in explicit},
        }
    return CaseResult(
        "viscosity_sweep",
        "front speed(1e5) / front speed(1e-3) (implicit)",
        ratio,
        0.05,
        passed,
        particles,
        round(time.perf_counter() - t0, 2),
        details,
    )
