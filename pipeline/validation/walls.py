"""Wall and viscosity validation cases (docs/validation.md): the Nusselt film down an inclined
plate (no-slip at the plate, a free surface on top) and a viscous blob spinning in zero gravity
(the viscosity operator keeps its angular momentum). Each is built as a shot and run through the
normal solver path.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .common import CaseResult, G, _liquid, _simulation

FILM_TOLERANCE = 0.03
SPIN_TOLERANCE = 0.01
# the plate is no-slip through the ghost term at α = 0; β_max 4 lets the extrapolation reach the
# second wall layer (d_s = 1.5 spacings under a particle half a spacing above the plate)
FILM_TERMS = """[terms.ghost]
friction = 0.0
[terms.viscosity]
laplacian = "morris"
wall_beta_max = 4.0
"""


# ---------------------------------------------------------------- Nusselt film
def film_reference(y, delta: float, nu: float, theta_deg: float):
    """Steady film of thickness δ on a plate inclined at θ: u(y) = g sinθ (δ y − y²/2) / ν."""
    return G * math.sin(math.radians(theta_deg)) * (delta * y - y * y / 2.0) / nu


def film_shot(layers: int, terms: str, delta: float, nu: float, theta_deg: float, scheme: str) -> str:
    s = delta / layers
    lx, lz = 8 * s, 6 * s
    gx, gy = G * math.sin(math.radians(theta_deg)), -G * math.cos(math.radians(theta_deg))
    u_max = gx * delta**2 / (2 * nu)
    # Morris et al. 1997: c² ≥ max(U², ν U / δ, g δ) / 0.01 keeps the density within about 1 %
    sound_speed = math.sqrt(max(u_max**2, nu * u_max / delta, abs(gy) * delta) / 0.01)
    return f"""
[shot]
name = "film_flow"
frames = [1, 100]
[domain]
min = [0.0, 0.0, 0.0]
max = [{lx}, {3 * delta}, {lz}]
periodic = [true, false, true]
open_top = true
[[objects]]
name = "film"
material = "water"
shape = {{ type = "box", min = [0.0, 0.0, 0.0], max = [{lx}, {delta}, {lz}] }}
spacing = {s}
phase = "liquid"
material_overrides = {{ viscosity_table = [[20.0, {nu * 1000.0}]] }}
[solver]
scheme = "{scheme}"
kernel = "cubic"
gravity = [{gx}, {gy}, 0.0]
dt_max = 1.0
[solver.wcsph]
sound_speed = {sound_speed}
{terms}"""


def film_flow(
    quick: bool,
    arch: str,
    terms: str = FILM_TERMS,
    scheme: str = "wcsph",
    layers: tuple[int, ...] | None = None,
    nu: float = 1e-4,
) -> CaseResult:
    """Nusselt film, δ = 1 mm, θ = 30°, ν = 1e-4 m²/s (a warm wax), periodic along the flow: the steady
    profile (after 3 δ²/ν) within 3 % relative L2 at the finest resolution, the error falling with refinement."""
    delta, theta = 1e-3, 30.0
    layers = layers or ((8, 12) if quick else (8, 12, 16, 24))
    t0 = time.perf_counter()
    errors, particles = {}, 0
    for n in layers:
        sim = _simulation(film_shot(n, terms, delta, nu, theta, scheme), arch)
        sim.advance_to(3.0 * delta**2 / nu, 1)
        liq = _liquid(sim)
        y, u = liq["position"][:, 1].astype(np.float64), liq["velocity"][:, 0].astype(np.float64)
        ref = film_reference(y, delta, nu, theta)
        errors[n] = float(np.linalg.norm(u - ref) / np.linalg.norm(ref))
        particles = sim.state.n_dynamic
    finest = errors[layers[-1]]
    falling = all(errors[a] > errors[b] for a, b in zip(layers, layers[1:]))
    return CaseResult(
        "film_flow",
        "relative L2 of the steady u(y) at the finest resolution (and falling with refinement)",
        finest,
        FILM_TOLERANCE,
        finest <= FILM_TOLERANCE and falling,
        particles,
        round(time.perf_counter() - t0, 2),
        {
            "error_by_layers": {str(k): round(v, 5) for k, v in errors.items()},
            "falling": falling,
            "scheme": scheme,
            "nu": nu,
        },
    )


# ---------------------------------------------------------------- spinning blob
def spin_shot(spacing: float, viscosity: str, omega: float) -> str:
    return f"""
[shot]
name = "spinning_blob"
frames = [1, 100]
[domain]
min = [-0.02, -0.02, -0.02]
max = [0.02, 0.02, 0.02]
walls = "none"
[[objects]]
name = "blob"
material = "water"
shape = {{ type = "sphere", center = [0.0, 0.0, 0.0], radius = 0.004 }}
spacing = {spacing}
phase = "liquid"
angular_velocity = [0.0, {omega}, 0.0]
material_overrides = {{ viscosity_table = [[20.0, 0.16]] }}
[solver]
gravity = [0.0, 0.0, 0.0]
dt_max = 1.0
[solver.wcsph]
sound_speed = 0.2
clamp_negative = false
[terms.viscosity]
{viscosity}
"""


def angular_momentum(liq: dict, mass: float) -> np.ndarray:
    x = liq["position"].astype(np.float64)
    v = liq["velocity"].astype(np.float64)
    return mass * np.cross(x - x.mean(0), v - v.mean(0)).sum(0)


def spinning_blob(quick: bool, arch: str, viscosity: str = "") -> CaseResult:
    """A viscous sphere (R = 4 mm, ν = 1.6e-4 m²/s: R²/ν = 0.1 s) spinning rigidly at 2 rad/s in zero
    gravity, held by the tension of unclamped pressure: |L(1 s) − L(0)| / |L(0)| ≤ 1 %."""
    spacing = 8e-4 if quick else 5e-4
    t0 = time.perf_counter()
    sim = _simulation(spin_shot(spacing, viscosity, omega=2.0), arch)
    mass = float(sim.state.mass.to_numpy()[sim.state.n_boundary])
    l0 = angular_momentum(_liquid(sim), mass)
    kept = {}
    for t in (0.25, 0.5, 1.0):
        sim.advance_to(t, 1)
        kept[t] = float(angular_momentum(_liquid(sim), mass) @ l0 / (l0 @ l0))
    err = abs(kept[1.0] - 1.0)
    return CaseResult(
        "spinning_blob",
        "|L(1 s) - L(0)| / |L(0)|",
        err,
        SPIN_TOLERANCE,
        err <= SPIN_TOLERANCE,
        sim.state.n_dynamic,
        round(time.perf_counter() - t0, 2),
        {"kept": {f"t={k:g}": round(v, 5) for k, v in kept.items()}, "viscosity": viscosity.strip()},
    )


# ---------------------------------------------------------------- a remnant whose support melts
REMNANT_SHOT = """
[shot]
name = "falling_remnant"
frames = [1, 100]
[domain]
min = [-0.04, 0.0, -0.04]
max = [0.04, 0.08, 0.04]
[[objects]]
name = "block"
material = "paraffin"
shape = {{ type = "box", min = [-0.01, 0.02, -0.01], max = [0.01, 0.035, 0.01] }}
spacing = {spacing}
temperature_c = 20.0
phase = "solid"
[[objects]]
name = "support"
material = "butter"
shape = {{ type = "box", min = [-0.01, 0.01, -0.01], max = [0.01, 0.02, 0.01] }}
spacing = {spacing}
temperature_c = 30.0
phase = "solid"
# time-lapse: a little heat melts it, and fast
material_overrides = {{ specific_heat = 50.0, latent_heat = 200.0, conductivity = 10.0 }}
[[colliders]]
name = "plate"
# its top 1.5 mm into the support's box: the support's first particle layer (seeded on the domain's
# lattice) then lies within the plate particles' kernel support, for the heat
shape = {{ type = "box", min = [-0.04, 0.0, -0.04], max = [0.04, 0.0115, 0.04] }}
temperature_c = 80.0
conductivity = 10.0
[solver]
dt_max = 1.0e-3
[solver.wcsph]
sound_speed = 3.0
[terms.conduction]
[terms.phase_change]
[terms.ghost]
friction = 0.5
[terms.viscosity]
[terms.rigid_remnants]
objects = ["block"]
"""
PLATE_TOP = 0.0115
BLOCK_SIZE = 0.02


def _block(sim) -> np.ndarray:
    """The block's particle positions, in id order."""
    s = sim.state
    sl = slice(s.n_boundary, s.n)
    ids, obj, x = s.id.to_numpy()[sl], s.object.to_numpy()[sl], s.position.to_numpy()[sl]
    block = obj == [o["name"] for o in sim.ctx.objects].index("block")
    return x[block][np.argsort(ids[block])].astype(np.float64)


def falling_remnant(quick: bool, arch: str) -> CaseResult:
    """A cold paraffin block on a butter support over an 80 °C plate. The support melts and runs off,
    and the block, a rigid remnant, falls. It must rest within 2 spacings of the plate, having kept
    its particles' relative positions within 1e-4 of its size all the way down."""
    spacing = 0.0025
    t_end = 1.5 if quick else 3.0
    t0 = time.perf_counter()
    sim = _simulation(REMNANT_SHOT.format(spacing=spacing), arch)
    x0 = _block(sim)
    d0 = np.linalg.norm(x0[:, None] - x0[None], axis=2)
    distortion, low = 0.0, []
    steps = 15
    for k in range(1, steps + 1):
        sim.advance_to(t_end * k / steps, k)
        x = _block(sim)
        distortion = max(
            distortion, float(np.abs(np.linalg.norm(x[:, None] - x[None], axis=2) - d0).max()) / BLOCK_SIZE
        )
        low.append(float(x[:, 1].min()))
    gap = low[-1] - PLATE_TOP
    fell = x0[:, 1].min() - low[-1]
    passed = bool(gap <= 2 * spacing and distortion <= 1e-4 and fell > 0.01 - 2 * spacing)
    return CaseResult(
        "falling_remnant",
        "the block's lowest particle over the plate at the end, in spacings (rigid within 1e-4 and fallen)",
        gap / spacing,
        2.0,
        passed,
        sim.state.n_dynamic,
        round(time.perf_counter() - t0, 2),
        {
            "distortion_over_size": distortion,
            "fell_m": round(float(fell), 5),
            "lowest_by_time_m": [round(v, 5) for v in low],
            "phase_change": sim.stats().get("phase_change"),
        },
    )


# ---------------------------------------------------------------- a mesh bowl as a volume map
BOWL_RADIUS = 0.05  # outer radius of the hemispherical bowl (m)
BOWL_WALL = 0.012  # its wall's thickness: 1.5 kernel supports at the quick size (h = 8 mm), 3 at the full
BOWL_CENTRE = (0.0, 0.07, 0.0)  # the hemisphere's centre: the rim's height
BOWL_COMPRESSION = 0.0025  # mean compression at the end (the particle bowl's: 0.12 % quick, 0.18 % full)
BOWL_SHOT = """
[shot]
name = "bowl_map"
frames = [1, 100]
[domain]
min = [-0.08, 0.0, -0.08]
max = [0.08, 0.16, 0.08]
walls = "none"
[[objects]]
name = "water"
material = "water"
shape = {{ type = "box", min = [{lo}, {bottom}, {lo}], max = [{hi}, {top}, {hi}] }}
spacing = {spacing}
phase = "liquid"
[[colliders]]
name = "bowl"
shape = {{ type = "mesh", path = "bowl.obj", translate = [0.0, {bowl_y}, 0.0] }}
boundary = "{boundary}"
[solver]
scheme = "dfsph"
[terms.viscosity]
method = "implicit"
"""


def bowl_mesh(sections: int = 64):
    """A watertight hemispherical bowl, opening up (+y): a closed (r, y) profile of the wall
    revolved by trimesh, its rim at y = 0 in its own frame."""
    from trimesh.creation import revolve

    a = np.linspace(0.0, math.pi / 2, 32)
    outer = np.c_[BOWL_RADIUS * np.sin(a), -BOWL_RADIUS * np.cos(a)]
    inner = (BOWL_RADIUS - BOWL_WALL) * np.c_[np.sin(a[::-1]), -np.cos(a[::-1])]
    profile = np.vstack([outer, inner, outer[:1]])
    mesh = revolve(profile, sections=sections)  # about z, heights along z
    mesh.apply_transform(np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], float))  # z up -> y up
    return mesh


def bowl_map(quick: bool, arch: str, boundary: str = "map") -> CaseResult:
    """Water at rest in a mesh bowl (trimesh) that is a volume map: no particle gets into or through the bowl's wall."""
    spacing = 0.004 if quick else 0.002
    t_end = 0.6 if quick else 1.2
    mesh = bowl_mesh()
    bowl_y = BOWL_CENTRE[1]  # `translate` moves the mesh from its own frame, where the rim is at y = 0
    # water at rest in the bowl's bottom: a block whose particles in the wall are carved away
    # (load: nothing seeded within half a spacing of a collider), whose corners stay inside the
    # bowl's outer sphere, and whose top is low enough that its slump cannot reach the rim
    floor = BOWL_CENTRE[1] - (BOWL_RADIUS - BOWL_WALL)
    half = 0.023
    text = BOWL_SHOT.format(
        spacing=spacing, lo=-half, hi=half, bottom=floor, top=floor + 0.015, bowl_y=bowl_y, boundary=boundary
    )
    t0 = time.perf_counter()
    sim = _simulation(text, arch, assets={"bowl.obj": mesh.export})
    centre = np.asarray(BOWL_CENTRE)
    inner = BOWL_RADIUS - BOWL_WALL
    leaks, steps = 0, 6
    for k in range(1, steps + 1):
        sim.advance_to(t_end * k / steps, k)
        x = _liquid(sim)["position"]
        r = np.linalg.norm(x - centre, axis=1)
        # in the wall or through it: beyond the inner surface (by more than the contact's half
        # spacing) below the rim, or anywhere below the bowl
        leaks = max(
            leaks, int(np.count_nonzero(((r > inner + spacing / 2) & (x[:, 1] < centre[1])) | (x[:, 1] < 0.02)))
        )
    liq = _liquid(sim)
    # the map's pressure holds the water, not the contact alone: without the map's ∫∇W in the
    # pressure solve nothing leaks either, but the pool sits 0.42 % compressed (0.12 % with it)
    compression = float(np.mean(np.maximum(liq["density"] / 1000.0 - 1.0, 0.0)))
    return CaseResult(
        "bowl_map" if boundary == "map" else "bowl",
        f"particles in or through the bowl's wall (most over the run; and mean compression ≤ {BOWL_COMPRESSION:.2%})",
        float(leaks),
        0.0,
        leaks == 0 and compression <= BOWL_COMPRESSION,
        sim.state.n_dynamic,
        round(time.perf_counter() - t0, 2),
        {
            "mean_compression": round(compression, 5),
            "map_bytes": sim.ctx.walls.map_bytes if sim.ctx.walls is not None else 0,
            "bowl_area_m2": round(float(mesh.area), 6),
            "max_speed_end": round(float(np.linalg.norm(liq["velocity"], axis=1).max()), 4),
            "lowest_y": round(float(liq["position"][:, 1].min()), 5),
            "bowl_bottom_inside_y": round(float(centre[1] - inner), 5),
            "boundary_particles": sim.state.n_boundary,
        },
    )
