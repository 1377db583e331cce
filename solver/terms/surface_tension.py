"""Surface tension and adhesion (Akinci, Akinci & Teschner 2013, "Versatile surface tension and
adhesion for SPH fluids"), as two terms a shot switches on separately.

`[terms.surface_tension]`: between liquid particles i and j (any liquid object),

    a_i = Σ_j K_ij (a_coh + a_curv),   K_ij = 2 ρ0 / (ρ_i + ρ_j)
    a_coh  = −γ m_j C(r) r̂_ij                       (cohesion, a short-range pair attraction)
    a_curv = −γ (n_i − n_j),   n_i = h Σ_j (m_j/ρ_j) ∇W_ij over liquid j   (curvature minimisation)
    C(r) = 32 / (π h⁹) · { (h − r)³ r³                 h/2 < r ≤ h
                          { 2 (h − r)³ r³ − h⁶ / 64     0 < r ≤ h/2

`[terms.adhesion]`: between liquid i and a solid neighbour k (collider, wall, unmelted solid),
with the solid's mass Ψ_k the ghost mass (the liquid particle's; the layouts' spacings match),

    a_i = −β Ψ_k A(r) r̂_ik,   A(r) = 0.007 / h^3.25 · (−4 r²/h + 6 r − 2h)^¼   for h/2 < r ≤ h.

Map walls and colliders (solver/boundary_map.py) have no particles k: their sum is ρ0 ∫_B A r̂ dy
(the ghosts' number density ρ0 / m_i), a table of the distance to the face (`accel_wall_map`).

Departure: Akinci et al. tune γ and β by hand. tallow derives them from the material's surface
tension σ (N/m) and contact angle θ, through the Kirkwood–Buff integral (sharp interface, Fowler) of a pair force between
half-spaces at density ρ0. The work of cohesion 2σ and of adhesion σ (1 + cos θ) (Young–Dupré):

    σ = (π/8) ρ0² γ ∫₀^h r⁴ C(r) dr,        σ (1 + cos θ) = (π/4) ρ0² β ∫₀^h r⁴ A(r) dr.

n_i is Akinci et al.'s normal, h ∇c of the colour field: zero inside the liquid, pointing into it
at the surface. (Taken outward, the pair would pull the surface layer in on top of the cohesion,
and a cube of melt sheds particles from its corners instead of rounding.) The curvature term is not
part of the calibration: it acts where the surface is curved and
vanishes on a flat one. Both terms add to the liquid's acceleration in the force pass, so the
scheme's force limit bounds the step. Adhesion pulls a melt onto a wall; the ghost term's α
(seed eq. 16) still sets how freely it slides there. The two are independent.
Reads: position, mass, density, h, phase, object. Writes: cohesion_normal (surface_tension).
"""

import math

import numpy as np
import taichi as ti
from scipy.integrate import quad

from pipeline.shot.terms.surface_tension import AdhesionParams, SurfaceTensionParams

from .. import loops
from ..parts import Phase
from ..services.object_tables import ObjectTables
from ..state import LIQUID
from .base import Term


def cohesion_shape(x: float) -> float:
    """C(r) h³ π / 32 at x = r / h."""
    if x <= 0.0 or x > 1.0:
        return 0.0
    core = (1.0 - x) ** 3 * x**3
    return core if x > 0.5 else 2.0 * core - 1.0 / 64.0


def adhesion_shape(x):
    """A(r) h³ at x = r / h (a number or an array: the map walls' table takes it per cell)."""
    x = np.asarray(x, float)
    inside = (x > 0.5) & (x <= 1.0)
    out = np.where(inside, 0.007 * np.maximum(-4.0 * x * x + 6.0 * x - 2.0, 0.0) ** 0.25, 0.0)
    return float(out) if out.ndim == 0 else out


# ∫₀^h r⁴ C(r) dr = (32/π) h² COHESION_MOMENT;  ∫₀^h r⁴ A(r) dr = h² ADHESION_MOMENT
COHESION_MOMENT = quad(lambda x: x**4 * cohesion_shape(x), 0.0, 1.0, points=[0.5])[0]
ADHESION_MOMENT = quad(lambda x: x**4 * adhesion_shape(x), 0.5, 1.0)[0]


def cohesion_coefficient(sigma: float, rho0: float) -> float:
    """γ h² from σ: σ = (π/8) ρ0² γ (32/π) h² COHESION_MOMENT."""
    return sigma / (4.0 * rho0 * rho0 * COHESION_MOMENT)


def adhesion_coefficient(sigma: float, contact_angle_deg: float, rho0: float) -> float:
    """β h² from σ (1 + cos θ) = (π/4) ρ0² β h² ADHESION_MOMENT."""
    work = sigma * (1.0 + math.cos(math.radians(contact_angle_deg)))
    return work / (math.pi / 4.0 * rho0 * rho0 * ADHESION_MOMENT)


def per_object(ctx, value) -> np.ndarray:
    """value(material) per object index (0 for colliders and walls)."""
    return np.asarray([value(m) if m is not None else 0.0 for m in ctx.materials], np.float32)


@ti.data_oriented
class SurfaceTension(Term):
    name = "surface_tension"
    Params = SurfaceTensionParams
    phase = Phase.VISCOSITY
    fields = {"cohesion_normal": (ti.f32, 3)}
    services = (ObjectTables,)

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        self.tables = ctx.require(ObjectTables)
        self.gamma_h2 = ti.field(ti.f32, len(ctx.objects))  # γ h² per object
        self.gamma_h2.from_numpy(
            per_object(
                ctx,
                lambda m: cohesion_coefficient(
                    params.surface_tension if params.surface_tension is not None else m.surface_tension, m.density
                ),
            )
        )

    @ti.kernel
    def _normals(self):
        s, g, k = self.ctx.state, self.ctx.grid, self.ctx.kernels
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            n = ti.math.vec3(0.0)
            if s.phase[i] == LIQUID:
                for p in range(g.first[i], g.end(i)):
                    j = g.neighbors[p]
                    if s.phase[j] == LIQUID:
                        rij = g.offset(s.position[i], s.position[j])
                        n += s.mass[j] / s.density[j] * k.grad_sym(rij, rij.norm(), s.h[i], s.h[j])
                n *= s.h[i]
            s.cohesion_normal[i] = n

    def after_density(self):
        self._normals()

    @ti.func
    def accel_pair(self, i: ti.i32, j: ti.i32, rij: ti.math.vec3, r: ti.f32, grad: ti.math.vec3) -> ti.math.vec3:
        s = self.ctx.state
        a = ti.math.vec3(0.0)
        if s.phase[j] == LIQUID and r > 0.0:
            h = 0.5 * (s.h[i] + s.h[j])
            gamma = 0.5 * (self.gamma_h2[s.object[i]] + self.gamma_h2[s.object[j]]) / (h * h)
            x = r / h
            c = 0.0
            if x <= 1.0:
                core = (1.0 - x) ** 3 * x**3
                c = core
                if x <= 0.5:
                    c = 2.0 * core - 1.0 / 64.0
            c *= 32.0 / (math.pi * h**3)  # C(r) = 32/(π h⁹) (...) h⁶, in x = r/h
            rho0 = self.tables.rest_density[s.object[i]]
            k_ij = 2.0 * rho0 / (s.density[i] + s.density[j])
            a = -gamma * k_ij * (s.mass[j] * c * rij / r + (s.cohesion_normal[i] - s.cohesion_normal[j]))
        return a


@ti.data_oriented
class Adhesion(Term):
    name = "adhesion"
    Params = AdhesionParams
    phase = Phase.VISCOSITY
    services = (ObjectTables,)

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        self.tables = ctx.require(ObjectTables)
        angle = params.contact_angle_deg
        self.beta_h2 = ti.field(ti.f32, len(ctx.objects))  # β h² per liquid object
        if ctx.has_wall_map:  # map walls and colliders (solver/boundary_map.py): accel_wall_map
            ctx.walls.enable_adhesion()
        self.beta_h2.from_numpy(
            per_object(
                ctx,
                lambda m: adhesion_coefficient(
                    m.surface_tension, angle if angle is not None else m.contact_angle_deg, m.density
                ),
            )
        )

    @ti.func
    def accel_wall_map(self, i: ti.i32) -> ti.math.vec3:
        """The map boundaries' adhesion: Σ_k Ψ_k A r̂_ik with Ψ_k = m_i at the number density ρ0/m_i
        of the ghosts is ρ0 ∫_B A r̂ dy (wall_map.adhesion_table)."""
        s = self.ctx.state
        h = s.h[i]
        beta = self.beta_h2[s.object[i]] / (h * h)
        return -beta * self.tables.rest_density[s.object[i]] * self.ctx.walls.adhesion(s.position[i], h)

    @ti.func
    def accel_pair(self, i: ti.i32, j: ti.i32, rij: ti.math.vec3, r: ti.f32, grad: ti.math.vec3) -> ti.math.vec3:
        s = self.ctx.state
        a = ti.math.vec3(0.0)
        if s.phase[j] != LIQUID and r > 0.0:
            h = s.h[i]
            x = r / h
            if x > 0.5 and x <= 1.0:
                shape = 0.007 * ti.max(-4.0 * x * x + 6.0 * x - 2.0, 0.0) ** 0.25 / h**3
                beta = self.beta_h2[s.object[i]] / (h * h)
                a = -beta * self.tables.ghost_mass(i) * shape * rij / r
        return a
