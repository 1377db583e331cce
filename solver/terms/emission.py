"""Surface emission, seed eqs. 20-21 (Stefan-Boltzmann, after Müller et al.):

    Q_i^emission = ε σ A_i (T_i⁴ − T_ambient⁴)

on the surface particles that the colour field marks (Müller, Charypar & Gross 2003) (exposed to air: a particle on a
collider or inside the body emits nothing). A_i is the share of the surface the particle stands
for (`area = "particle"`, see solver/services/surface.py), or 4π h_i² as eq. 21 writes it
(`area = "seed"`; with h the kernel support that counts each surface particle ~50 times its
share of a flat face). A particle colder than the ambient absorbs.

Reads: temperature, object, surface_area. Writes: heat_rate.
"""

import taichi as ti

from pipeline.constants import STEFAN_BOLTZMANN, ZERO_CELSIUS
from pipeline.shot.terms.emission import EmissionParams

from .. import loops
from ..parts import Phase, Role
from ..services.heat_budget import HeatBudget
from ..services.surface import SurfaceField
from .base import Term


@ti.data_oriented
class Emission(Term):
    name = "emission"
    Params = EmissionParams
    phase = Phase.HEAT
    on_heat_clock = True
    roles = frozenset({Role.HEAT_SOURCE, Role.SURFACE})
    services = (HeatBudget, SurfaceField)

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        self.budget = ctx.require(HeatBudget)
        self.surface = ctx.require(SurfaceField)
        self.surface.configure(params.area, params.surface_threshold)
        self.ambient = float(params.ambient_c) + ZERO_CELSIUS

    @ti.kernel
    def emit(self):
        s, t = self.ctx.state, self.budget.tables
        ta4 = self.ambient**4
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            a = s.surface_area[i]
            if a > 0.0:
                temp = s.temperature[i]
                s.heat_rate[i] -= t.emissivity[s.object[i]] * STEFAN_BOLTZMANN * a * (temp * temp * temp * temp - ta4)

    def begin_substep(self, dt: float):
        self.surface.ensure()
        self.emit()
