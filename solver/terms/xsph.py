"""XSPH velocity smoothing, seed eq. 14 (Monaghan 1989; Schechter & Bridson 2012):

    v_i ← v_i* + ε Σ_j (m_j/ρ_j) (v_j* − v_i*) W(r_ij, h_i)

over liquid and solid neighbours when the ghost term is on, a solid neighbour contributing its
ghost velocity (eq. 16, the seed's stickiness control); without ghost velocities the sum runs over
liquid neighbours only (a static wall's zero velocity would act as a no-slip drag every substep).
Map boundaries (the domain's map walls, map colliders: solver/boundary_map.py) enter as their
integral, (ρ0/ρ_i) Σ_c Φ_c (v_ghost − v_i) with v_ghost = α v_T,i.
Reads: velocity, mass, density. Writes: velocity.
"""

import taichi as ti

from pipeline.shot.terms.xsph import XsphParams

from .. import loops
from ..parts import Phase, Role
from ..services.object_tables import ObjectTables
from ..state import LIQUID
from .base import Term


@ti.data_oriented
class Xsph(Term):
    name = "xsph"
    Params = XsphParams
    phase = Phase.SMOOTHING
    roles = frozenset({Role.READS_KERNEL_VALUES})
    fields = {"xsph_velocity": (ti.f32, 3)}
    services = (ObjectTables,)

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        self.tables = ctx.require(ObjectTables)
        ghost_velocity = ctx.ghost_velocity
        self.epsilon = float(params.epsilon)
        self.ghost_velocity = ghost_velocity
        self.has_ghost = ghost_velocity is not None
        self.has_map_share = self.has_ghost and ctx.has_wall_map

    @ti.kernel
    def smooth(self):
        s, g = self.ctx.state, self.ctx.grid
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            vi = s.velocity[i]
            dv = ti.math.vec3(0.0)
            if s.phase[i] == LIQUID:
                for p in range(g.first[i], g.end(i)):
                    j = g.neighbors[p]
                    w = g.kernel_value[p]  # W(r_ij, h_i) of this substep's density pass
                    if s.phase[j] == LIQUID:
                        dv += s.mass[j] / s.density[j] * (s.velocity[j] - vi) * w
                    elif ti.static(self.has_ghost):
                        dv += self.tables.ghost_mass(i) / s.density[i] * (self.ghost_velocity[j] - vi) * w
                if ti.static(self.has_map_share):
                    rho0 = self.tables.rest_density[s.object[i]]
                    dv -= rho0 / s.density[i] * (self.ctx.walls.ghost_share(s.position[i], s.h[i]) @ vi)
            s.xsph_velocity[i] = vi + self.epsilon * dv
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID:
                s.velocity[i] = s.xsph_velocity[i]

    def after_velocity(self, dt: float):
        self.smooth()
