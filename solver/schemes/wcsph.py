"""Weakly compressible SPH, as the seed (section 3.2.1, fig. 9).

    ρ_i = Σ_j m_j W(r_ij, h_i)                         eq. 2 (solid ghosts carry m_i, [SB12])
    p_i = k (ρ_i − ρ0),  k = c²                         eq. 10 (negative p clamped if asked)
    a_i = −(1/ρ_i) Σ_j (m_j/ρ_j)(p_i + p_j) ½(∇W(h_i) + ∇W(h_j)) + g + Σ terms     eqs. 11, 28
    v* = v + a Δt,  x* = x + v* Δt                     eqs. 12, 13

Eq. 28 (Adams et al. 2007) is used for every shot: with equal masses and kernel sizes it is
eq. 8 without the factor ½ of [MCG03] — Σ_j V_j (p_i + p_j) ∇W_ij estimates ∇p, so the ½ would
halve the effective stiffness. Without the ghost term, solid neighbours mirror the liquid
particle's pressure and density (a pressure-mirroring boundary); with it they carry the
nearest liquid's (section 3.2.2). Map walls (solver/wall_map.py) mirror the pressure the same
way through ∫_B ∇W: a_i −= 2 ρ0 p_i / ρ_i² ∫_B ∇W.
"""

import math

import numpy as np
import taichi as ti

from pipeline.shot import ShotError, ShotProblem

from .. import loops
from ..state import LIQUID
from .base import SchemeBase


@ti.data_oriented
class Wcsph(SchemeBase):
    name = "wcsph"

    def __init__(self, params, ctx, parts: list, *, sound_speed: float, cfl: float, force_factor: float):
        super().__init__(ctx, parts)
        self.sound_speed = float(sound_speed)
        self.stiffness = self.sound_speed**2
        self.clamp_negative = bool(params.clamp_negative)
        self.cfl, self.force_factor = cfl, force_factor

    @classmethod
    def sound_speed_for(cls, shot, layout) -> float:
        """solver.wcsph.sound_speed, else 10 × the fastest speed the shot can reach: √(2 g H) of
        its highest liquid (any object particle when it may melt) or its fastest initial speed."""
        spec = shot.spec
        if spec.solver.wcsph.sound_speed is not None:
            return spec.solver.wcsph.sound_speed
        g = float(np.linalg.norm(spec.solver.gravity))
        liquid = layout.arrays["phase"] == 1
        if spec.terms.phase_change is not None:  # any object particle may melt and fall
            liquid = layout.arrays["phase"] != 2
        pos = layout.arrays["position"]
        height = float(pos[liquid, 1].max() - spec.domain.min[1]) if liquid.any() else 0.0
        speed = max(
            math.sqrt(2 * g * max(height, 0.0)),
            float(np.linalg.norm(layout.arrays["velocity"], axis=1).max(initial=0.0)),
        )
        if speed <= 0:
            raise ShotError(
                [
                    ShotProblem(
                        shot.path,
                        "solver.wcsph.sound_speed",
                        "a sound speed in m/s (no gravity or initial speed to derive it from)",
                    )
                ]
            )
        return 10.0 * speed

    # ------------------------------------------------------------ pressure (density: SchemeBase)
    @ti.func
    def eos(self, rho: ti.f32, rho0: ti.f32) -> ti.f32:
        p = self.stiffness * (rho - rho0)
        if ti.static(self.clamp_negative):
            p = ti.max(p, 0.0)
        return p

    @ti.kernel
    def pressure(self):
        s, tables = self.ctx.state, self.tables
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID:
                s.pressure[i] = self.eos(s.density[i], tables.rest_density[s.object[i]])
        if ti.static(self.has_ghost):
            ti.loop_config(serialize=loops.inline)
            for j in range(s.n):
                if s.phase[j] != LIQUID:
                    l = self.ghost.nearest_liquid(j)
                    if l >= 0:
                        s.pressure[j] = s.pressure[l]

    # ------------------------------------------------------------ forces
    @ti.func
    def pressure_pair(self, i: ti.i32, j: ti.i32, rij: ti.math.vec3, r: ti.f32, grad: ti.math.vec3) -> ti.math.vec3:
        s = self.ctx.state
        pi, rhoi = s.pressure[i], s.density[i]
        pj, rhoj, mj = s.pressure[j], s.density[j], s.mass[j]
        if s.phase[j] != LIQUID:
            mj = self.tables.ghost_mass(i)
            if ti.static(not self.has_ghost):
                pj, rhoj = pi, rhoi
        return -(1.0 / rhoi) * (mj / rhoj) * (pi + pj) * grad

    @ti.func
    def wall_pressure(self, i: ti.i32) -> ti.math.vec3:
        """The map walls' pressure-mirroring force: Σ_b −(m_b/ρ_i²) 2 p_i ∇W_ib with the wall's mass
        density ρ0 (m_b = ρ0 V_b): −2 ρ0 p_i / ρ_i² ∫_B ∇W (the density pass left ∫_B ∇W per particle)."""
        s = self.ctx.state
        rho = s.density[i]
        return -2.0 * self.tables.rest_density[s.object[i]] * s.pressure[i] / (rho * rho) * self.ctx.walls.grad[i]

    @ti.kernel
    def accelerations(self):
        s, g = self.ctx.state, self.ctx.grid
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            a = ti.math.vec3(0.0)
            if s.phase[i] == LIQUID:
                a = self.gravity
                for p in range(g.first[i], g.end(i)):
                    j = g.neighbors[p]
                    rij = g.offset(s.position[i], s.position[j])
                    r = rij.norm()
                    grad = self.pair_grad(i, j, rij, r)  # once for the pressure and every term
                    a += self.pressure_pair(i, j, rij, r, grad)
                    for t in ti.static(self.force_terms):
                        a += t.accel_pair(i, j, rij, r, grad)
                if ti.static(self.ctx.has_wall_map):
                    a += self.wall_pressure(i)
                for t in ti.static(self.wall_map_terms):
                    a += t.accel_wall_map(i)
            s.accel[i] = a

    def prime(self) -> None:
        """Density, term state and pressure of the current positions, so that the first dt knows
        every limit (the viscous one needs μ and ρ)."""
        self.build_and_density()
        for t in self.parts:
            t.after_density()
        self.pressure()
        self.accelerations()
        self.measure()

    def substep(self, dt: float) -> None:
        self.build_and_density()
        self.run_hook("begin_substep", dt)
        for t in self.parts:
            t.after_density()
        self.pressure()
        self.accelerations()
        self.integrate_velocity(dt)
        for t in self.parts:
            t.after_velocity(dt)
        self.integrate_position(dt)
        self.run_hook("end_substep", dt)

    def dt_limits(self) -> list[tuple[float, str]]:
        vmax, amax = self.max_speed(), self.max_accel()  # measured after the last substep (or prime)
        dx = self.ctx.min_spacing
        out = [(self.cfl * dx / (self.sound_speed + vmax), "cfl")]
        if amax > 0:
            out.append((self.force_factor * math.sqrt(dx / amax), "force"))
        return out
