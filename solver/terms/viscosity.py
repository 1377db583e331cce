"""Explicit viscosity. The default (`laplacian = "weiler"`, the explicit step of Weiler et al. 2018's
operator) puts the pair force along r_ij, which conserves linear and angular momentum (a rigid
rotation feels no viscosity):

    a_i = 2(d+2) Σ_j m_j μ̄_ij / (ρ_i ρ_j) · ((v_i − v_j) · r_ij) / (|r_ij|² + 0.01 h²) · ∇W_ij.

It assumes an isotropic neighbourhood: on a cubic lattice at support 2 spacings it is 30 % weak in
shear, on a relaxed seeding 5-9 % (docs/validation.md). The two pairwise forms act along
v_i − v_j and brake a rigid spin pair by pair: `laplacian = "morris"` (Morris, Fox & Zhu 1997),
exact in shear on a lattice (the flow validations' choice),

    a_i = Σ_j m_j (μ_i + μ_j) / (ρ_i ρ_j) · (r_ij · ∇W_ij) / (|r_ij|² + 0.01 h²) · (v_i − v_j),

and `laplacian = "mcg03"`, seed eq. 9 / eq. 29 (Müller et al. 2003; Adams et al. 2007), the seed's look:

    a_i = (1/ρ_i) Σ_j (m_j/ρ_j) μ_ij (v_j − v_i) ½ (∇²W(r, h_i) + ∇²W(r, h_j)),   μ_ij = ½ (μ_i + μ_j)

μ_i comes from the material's μ(T) table (seed fig. 11) or the term's `viscosity` override.
Solid neighbours (colliders, walls, unmelted solid) are no-slip at the solid's surface by Morris
et al.'s extrapolation: the pair's relative velocity is v_ij = β (v_i − v_s), β = min(β_max, 1 +
d_s / d_i), with d the distances of the solid particle and of i from the solid's surface (a wall
velocity imposed at the solid particles themselves would put the no-slip plane half a spacing
inside the wall, and the wall slips). Map walls ([domain] walls = "map") take the same Morris
wall form as an integral over the wall region with β from the depth below the face (no-slip at
the face; no α: map walls have no ghost friction), `accel_wall_map`. With the ghost term on, the wall's friction α of seed
eq. 16 (α = 0 no-slip, α = 1 free slip) scales the tangential part and the normal part is the
solid's own, so that α = 0 is exact no-slip at the surface and α = 1 exerts no shear:

    v_ij = (1 − α) β (I − n nᵀ)(v_i − v_s) + n nᵀ (v_i − v_s).

The per-solid ghost velocity of eq. 16 itself (from the nearest liquid particle) enters XSPH only,
as in the seed; in viscosity the pair's own liquid particle stands in for the nearest one.
Reads: position, velocity, mass, density, temperature, object, normal, depth. Writes: mu (per particle).
Stable step: dt ≤ f ρ h² / μ (explicit diffusion limit).
"""

import numpy as np
import taichi as ti

from pipeline.shot.terms.viscosity import ViscosityParams

from .. import loops
from ..parts import Phase
from ..services.object_tables import ObjectTables
from ..state import LIQUID
from .base import Term


@ti.data_oriented
class ExplicitViscosity(Term):
    name = "viscosity"
    Params = ViscosityParams
    phase = Phase.VISCOSITY
    fields = {"mu": (ti.f32, 0)}
    services = (ObjectTables,)

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        self.tables = ctx.require(ObjectTables)
        self.has_override = params.viscosity is not None
        self.override = float(params.viscosity) if self.has_override else 0.0
        self.morris = params.operator == "morris"
        self.weiler = params.operator == "weiler"
        self.viscous_factor = ctx.solver.viscous_factor
        self.has_ghost = "ghost" in ctx.selected  # the ghost term is on: walls take its friction α
        if self.has_ghost:
            from .ghost import friction_by_object

            self.friction = ti.field(ti.f32, len(ctx.objects))
            self.friction.from_numpy(
                np.asarray(friction_by_object(ctx, ctx.shot.spec.terms.ghost.friction), np.float32)
            )
        self.mu_max = ti.field(ti.f32, ())
        self.beta_max = float(params.wall_beta_max)
        if ctx.has_wall_map:  # the map walls' no-slip drag (solver/wall_map.py)
            ctx.walls.enable_drag(self.beta_max)

    @ti.kernel
    def update_mu(self):
        s = self.ctx.state
        self.mu_max[None] = 0.0
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            mu = 0.0
            if ti.static(self.has_override):
                mu = self.override
            else:
                mu = self.tables.viscosity(s.object[i], s.temperature[i])
            s.mu[i] = mu
            if s.phase[i] == LIQUID:
                ti.atomic_max(self.mu_max[None], mu / s.density[i])

    def after_density(self):
        self.update_mu()

    @ti.func
    def wall_map(self, i: ti.i32, j: ti.i32, rij: ti.math.vec3) -> ti.math.mat3:
        """M with v_ij = M (v_i − v_s) for liquid i and solid neighbour j: Morris et al.'s no-slip
        extrapolation β, its tangential part scaled by 1 − α under the ghost term (docstring)."""
        s = self.ctx.state
        d_i = rij.dot(s.normal[j]) - s.depth[j]
        beta = self.beta_max
        if d_i > 0.0:
            beta = ti.min(self.beta_max, 1.0 + s.depth[j] / d_i)
        eye = ti.Matrix.identity(ti.f32, 3)
        m = beta * eye
        if ti.static(self.has_ghost):
            normal_part = s.normal[j].outer_product(s.normal[j])
            m = (1.0 - self.friction[s.object[j]]) * beta * (eye - normal_part) + normal_part
        return m

    @ti.func
    def accel_pair(self, i: ti.i32, j: ti.i32, rij: ti.math.vec3, r: ti.f32, grad: ti.math.vec3) -> ti.math.vec3:
        return self.viscous_accel(i, j, rij, r, grad)

    @ti.func
    def viscous_accel(self, i: ti.i32, j: ti.i32, rij: ti.math.vec3, r: ti.f32, grad: ti.math.vec3) -> ti.math.vec3:
        """The explicit viscous acceleration of liquid i from neighbour j (the force pass's, and what
        the splitting criterion counts as internal force, whichever method integrates it)."""
        s, k = self.ctx.state, self.ctx.kernels
        mu_i = s.mu[i]
        mu_j = mu_i
        if s.phase[j] == LIQUID:
            mu_j = s.mu[j]
        rho_i = s.density[i]
        rho_j = s.density[j]
        m_j = s.mass[j]
        if s.phase[j] != LIQUID:  # ghost solids carry the liquid particle's mass and density
            m_j = self.tables.ghost_mass(i)
            rho_j = rho_i
        vij = s.velocity[i] - s.velocity[j]
        if s.phase[j] != LIQUID:
            vij = self.wall_map(i, j, rij) @ vij
        a = ti.math.vec3(0.0)
        if ti.static(self.morris or self.weiler):
            h = 0.5 * (s.h[i] + s.h[j])
            c = m_j * (mu_i + mu_j) / (rho_i * rho_j) / (r * r + 0.01 * h * h)
            a = c * rij.dot(grad) * vij
            if ti.static(self.weiler):
                if s.phase[j] == LIQUID:  # walls keep the Morris form (see implicit_viscosity.py)
                    a = 5.0 * c * vij.dot(rij) * grad  # 2(d+2) μ̄ = 5 (μ_i + μ_j), d = 3
        else:
            lap = k.laplacian_sym(r, s.h[i], s.h[j])
            a = -(0.5 * (mu_i + mu_j)) / rho_i * (m_j / rho_j) * vij * lap
        return a

    @ti.func
    def wall_map_drag(self, i: ti.i32) -> ti.math.mat3:
        """B_i (symmetric, ≥ 0) with the map boundaries' viscous force −B_i (v_i − v_s), v_s = 0:
        the Morris wall form of every operator, Σ_b m_i 2μ_i / ρ_i² F_ib β_b taken as
        ρ0 ∫_B β r·∇W / (r² + 0.01 h²) dy, a collider's tangential part scaled by (1 − α)."""
        s = self.ctx.state
        rho = s.density[i]
        k = self.ctx.walls.drag(s.position[i], s.h[i])
        return -s.mass[i] * self.tables.rest_density[s.object[i]] * 2.0 * s.mu[i] / (rho * rho) * k

    @ti.func
    def accel_wall_map(self, i: ti.i32) -> ti.math.vec3:
        s = self.ctx.state
        return -(self.wall_map_drag(i) @ s.velocity[i]) / s.mass[i]

    def dt_limit(self) -> tuple[float, str]:
        nu = float(self.mu_max[None])
        if nu <= 0:
            return float("inf"), self.name
        return self.viscous_factor * self.ctx.min_spacing**2 / nu, self.name


class Viscosity(ExplicitViscosity):
    """The shot's viscosity term: explicit (a force in the scheme's force pass) or implicit/auto
    (a CG solve after the velocity update, implicit_viscosity.py)."""

    def __new__(cls, params, ctx):
        return cls.variant(params)(params, ctx)

    @classmethod
    def variant(cls, params) -> type:
        if params.method == "explicit":
            return ExplicitViscosity
        from .implicit_viscosity import ImplicitViscosity, WarmStartedImplicitViscosity

        return WarmStartedImplicitViscosity if params.warm_start else ImplicitViscosity
