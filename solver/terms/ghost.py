"""Ghost SPH, seed section 3.2.2 (Schechter & Bridson 2012).

1. Solid ghosts: solid particles (colliders, walls, unmelted solid) enter a liquid particle's
   density sum with the liquid particle's mass (done by the scheme for every shot).
2. Air ghosts: above the free surface, within the kernel support, the reflection of a neighbour
   through the liquid particle, x_g = 2 x_i − x_j, is an air ghost when no particle sits within
   half a spacing of it (seed fig. 8); it adds m_i W(|x_i − x_g|, h_i) to ρ_i, so free-surface
   particles are not under-dense and do not cluster into a shell (seed fig. 7). Only particles
   whose liquid + solid sum is below `air_below` ρ0 are near enough the surface to have air in
   their support (Schechter & Bridson samples air ghosts outside the liquid only); interior particles, whose
   reflections all land in the liquid, skip the test. A reflection inside a map boundary (the
   domain's map walls, a map collider) is solid, not air; the map's share counts in that sum.
3. Each solid particle takes the density (hence pressure) of its nearest liquid particle, making
   the pressure continuous across the boundary (no penetration, no separation).
4. Ghost velocity of solid particles, seed eq. 16:  v_ghost = v_N^solid + α v_T^liquid, with the
   normal from the solid's colour field and α the collider's friction (or the term's default),
   after the velocity update, for XSPH (as in the seed). Viscosity applies the same α per pair
   (viscosity.py wall_map), which makes α = 0 exact no-slip at the solid's surface.

Reads: position, velocity, mass, density, phase, object, normal. Writes: density and
pressure of solid particles, ghost_velocity, nearest_liquid.
"""

import numpy as np
import taichi as ti

from pipeline.shot.terms.ghost import GhostParams

from .. import loops
from ..parts import Phase
from ..services.object_tables import ObjectTables
from ..state import LIQUID
from .base import Term

NO_LIQUID = 1 << 62
KEY_BITS = 32


@ti.data_oriented
class GhostSph(Term):
    name = "ghost"
    Params = GhostParams
    phase = Phase.BOUNDARY
    fields = {"nearest_key": (ti.i64, 0), "ghost_velocity": (ti.f32, 3)}
    services = (ObjectTables,)

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        self.tables = ctx.require(ObjectTables)
        self.friction = ti.field(ti.f32, len(ctx.objects))  # eq. 16 α per object index
        self.friction.from_numpy(np.asarray(friction_by_object(ctx, params.friction), np.float32))
        self.air = bool(params.air)
        self.air_below = float(params.air_below)

    # ------------------------------------------------------------ air ghosts (density hook)
    @ti.func
    def density_extra(self, i: ti.i32, rho: ti.f32) -> ti.f32:
        """Air-ghost density of particle i, given its liquid + solid sum `rho`. Only particles near
        the free surface (rho below `air_below` of the rest density: part of the support is air)
        are tested, each reflection by a grid query for any particle within half a spacing."""
        extra = 0.0
        if ti.static(self.air):
            s, g, k = self.ctx.state, self.ctx.grid, self.ctx.kernels
            rho0 = self.tables.rest_density[s.object[i]]
            if rho < self.air_below * rho0:
                xi, hi = s.position[i], s.h[i]
                half = s.radius[i]  # half a spacing (radius = spacing / 2)
                for p in range(g.first[i], g.end(i)):
                    rij = g.offset(xi, s.position[g.neighbors[p]])
                    xg = g.wrap(xi + rij)
                    air = g.occupied(xg, half, i) == 0  # the reflection of j through i is air
                    if ti.static(self.ctx.has_wall_map):
                        air = air and self.ctx.walls.solid(xg) == 0  # a map's solid is not air
                    if air:
                        extra += s.mass[i] * k.w(rij.norm(), hi)
                # the air fills the support's deficit, never more: on a lattice a drift of a quarter
                # spacing moves every reflection off its site at once, and uncapped that reads as a
                # sudden compression (a pressure kick that threw corner particles out of the tank)
                extra = ti.min(extra, ti.max(rho0 - rho, 0.0))
        return extra

    # ------------------------------------------------------------ solid density from nearest liquid
    @ti.kernel
    def _nearest(self):
        s, g = self.ctx.state, self.ctx.grid
        ti.loop_config(serialize=loops.inline)
        for j in range(s.n):
            if s.phase[j] != LIQUID:
                s.nearest_key[j] = ti.i64(NO_LIQUID)
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            if s.phase[i] == LIQUID:
                for p in range(g.first[i], g.end(i)):
                    j = g.neighbors[p]
                    if s.phase[j] != LIQUID:
                        r = g.offset(s.position[i], s.position[j]).norm()
                        q = ti.cast(r / s.h[i] * 16777216.0, ti.i64)
                        ti.atomic_min(s.nearest_key[j], (q << ti.i64(KEY_BITS)) | ti.cast(i, ti.i64))
        ti.loop_config(serialize=loops.inline)
        for j in range(s.n):
            if s.phase[j] != LIQUID and s.nearest_key[j] != ti.i64(NO_LIQUID):
                l = ti.cast(s.nearest_key[j] & ti.i64(0xFFFFFFFF), ti.i32)
                s.density[j] = s.density[l]

    def after_density(self):
        self._nearest()

    @ti.func
    def nearest_liquid(self, j: ti.i32) -> ti.i32:
        key = self.ctx.state.nearest_key[j]
        out = -1
        if key != ti.i64(NO_LIQUID):
            out = ti.cast(key & ti.i64(0xFFFFFFFF), ti.i32)
        return out

    # ------------------------------------------------------------ ghost velocity (eq. 16)
    @ti.kernel
    def _ghost_velocity(self):
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for j in range(s.n):
            if s.phase[j] != LIQUID:
                l = self.nearest_liquid(j)
                vs = s.velocity[j]
                n = s.normal[j]
                vg = vs
                if l >= 0:
                    vl = s.velocity[l]
                    v_normal = vs.dot(n) * n
                    v_tangent = vl - vl.dot(n) * n
                    vg = v_normal + self.friction[s.object[j]] * v_tangent
                s.ghost_velocity[j] = vg

    def after_velocity(self, dt: float):
        self._ghost_velocity()


def collider_friction(col, default: float) -> float:
    """Eq. 16's α of a collider: its own `friction`, else the term's default."""
    return col.friction if col is not None and col.friction is not None else default


def friction_by_object(ctx, default: float) -> list[float]:
    """Eq. 16's α per object index (walls and objects: the default)."""
    colliders = {c.name: c for c in ctx.shot.spec.colliders}
    return [
        collider_friction(colliders.get(o["name"]) if o["kind"] == "collider" else None, default) for o in ctx.objects
    ]
