"""Phase state from the enthalpy (seed section 3.3 and fig. 10, with latent heat; see
solver/services/heat_budget.py for h(T)):

    solid  → liquid   when h ≥ L      (the particle has absorbed its latent heat L·m at T_m)
    liquid → solid    when h < −c ΔT_set  (it has released it and cooled `set_below` = ΔT_set kelvin
                      under T_m: a hysteresis band, so a particle held at T_m does not flip phase
                      every step, with or without latent heat)
    liquid → vapour   when T ≥ T_flash: the particle leaves the simulation (state.compact keeps
                      the arrays dense and the survivors' ids); its mass and enthalpy are counted

A particle that melts starts to move (the schemes move liquid particles only); one that sets
stops (velocity 0) and takes the colour-field normal of the solid around it, as the
layout's solids have, so that contact and ghost velocities see it as a wall. μ(T) of the
liquid comes from the material table (services/object_tables.py, seed fig. 11).
With `latent_heat = false` L is 0: the seed's model, phase switched at T_m.

Reads: enthalpy, temperature, phase, object, mass. Writes: phase, velocity, normal (set
particles), and removes evaporated particles.
"""

import numpy as np
import taichi as ti

from pipeline.shot.terms.phase_change import PhaseChangeParams

from .. import loops
from ..parts import Phase, Role
from ..services.heat_budget import HeatBudget
from ..state import LIQUID, SOLID
from .base import Term


@ti.data_oriented
class PhaseChange(Term):
    name = "phase_change"
    Params = PhaseChangeParams
    phase = Phase.HEAT
    roles = frozenset({Role.CHANGES_COUNT, Role.RESTART_STATE})
    fields = {"keep": (ti.i32, 0)}
    services = (HeatBudget,)

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        self.budget = ctx.require(HeatBudget)
        self.budget.count_latent_heat(params.latent_heat)
        self.evaporate = bool(params.evaporate)
        self.changed = ti.field(ti.i32, ())
        self.changed_count = 0  # particles that changed phase in the last substep
        self.vapour = ti.field(ti.i32, ())
        self.vapour_mass = ti.field(ti.f64, ())  # of this substep
        self.vapour_energy = ti.field(ti.f64, ())
        self.counts = {"melted": 0, "set": 0, "evaporated": 0}
        self.removed_mass = 0.0  # kg, since the start of the run (restored on resume)
        self.removed_energy = 0.0  # J of enthalpy the vapour took away
        self.melted = ti.field(ti.i32, ())
        self.solidified = ti.field(ti.i32, ())
        self.set_below = float(params.set_below)
        gravity = np.asarray(ctx.gravity, np.float64)
        up = -gravity / np.linalg.norm(gravity) if np.linalg.norm(gravity) > 0 else np.array([0.0, 1.0, 0.0])
        self.up = ti.math.vec3(*up.tolist())

    @ti.kernel
    def transitions(self):
        s, t, b = self.ctx.state, self.budget.tables, self.budget
        self.changed[None] = 0
        self.vapour[None] = 0
        self.vapour_mass[None] = 0.0
        self.vapour_energy[None] = 0.0
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            o = s.object[i]
            h = s.enthalpy[i]
            s.keep[i] = 1
            if s.phase[i] == SOLID:
                if h >= b.latent_of(o):
                    s.phase[i] = LIQUID
                    s.velocity[i] = ti.math.vec3(0.0)
                    ti.atomic_add(self.changed[None], 1)
                    ti.atomic_add(self.melted[None], 1)
            elif s.phase[i] == LIQUID:
                if h < -self.set_below * ti.cast(t.specific_heat[o], ti.f64):
                    s.phase[i] = SOLID
                    s.velocity[i] = ti.math.vec3(0.0)
                    ti.atomic_add(self.changed[None], 1)
                    ti.atomic_add(self.solidified[None], 1)
                elif ti.static(self.evaporate):
                    if s.temperature[i] >= t.flash_k[o]:
                        s.keep[i] = 0
                        ti.atomic_add(self.vapour[None], 1)
                        ti.atomic_add(self.vapour_mass[None], ti.cast(s.mass[i], ti.f64))
                        ti.atomic_add(self.vapour_energy[None], ti.cast(s.mass[i], ti.f64) * h)

    @ti.func
    def colour_gradient(self, i: ti.i32, which: ti.template()) -> ti.math.vec3:
        """Σ (h − r)² r̂ over the neighbours of i that `which` admits: 0 own object's solids,
        1 any solid or collider, 2 any particle."""
        s, g = self.ctx.state, self.ctx.grid
        acc = ti.math.vec3(0.0)
        hi = s.h[i]
        for p in range(g.first[i], g.end(i)):
            j = g.neighbors[p]
            admit = True
            if ti.static(which == 0):
                admit = s.phase[j] == SOLID and s.object[j] == s.object[i]
            elif ti.static(which == 1):
                admit = s.phase[j] != LIQUID
            if admit:
                rij = g.offset(s.position[i], s.position[j])
                r = rij.norm()
                if r > 0.0 and r < hi:
                    acc += (hi - r) ** 2 * rij / r
        return acc

    @ti.kernel
    def solid_normals(self):
        """Outward colour-field normal of each solid particle from its own object's solids (the
        device twin of layout.solid_normals). A particle that set with none of those around it
        takes the normal of the solids or colliders it touches, else of whatever particles are
        near, else points against gravity: every solid particle has a normal for the contact and
        ghost-velocity terms."""
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            if s.phase[i] == SOLID:
                tiny = 1e-12 * s.h[i] * s.h[i]
                acc = self.colour_gradient(i, 0)
                if acc.norm() <= tiny:
                    acc = self.colour_gradient(i, 1)
                if acc.norm() <= tiny:
                    acc = self.colour_gradient(i, 2)
                nrm = self.up
                if acc.norm() > tiny:
                    nrm = acc / acc.norm()
                s.normal[i] = nrm

    def end_substep(self, dt: float):
        self.transitions()
        self.changed_count = int(self.changed[None])  # read once: rigid remnants re-cluster on it
        if self.changed_count:
            self.solid_normals()
        vapour = int(self.vapour[None])
        if vapour:
            self.removed_mass += float(self.vapour_mass[None])
            self.removed_energy += float(self.vapour_energy[None])
            self.counts["evaporated"] += self.ctx.state.compact(self.ctx.state.keep)

    def summary(self) -> dict:
        """Counts since the start of the run, and what the vapour took away."""
        return {
            "melted": int(self.melted[None]),
            "solidified": int(self.solidified[None]),
            "evaporated": self.counts["evaporated"],
            "removed_mass_kg": self.removed_mass,
            "removed_enthalpy_j": self.removed_energy,
        }

    def stats(self) -> dict:
        return {"phase_change": self.summary()}

    def restart_meta(self) -> dict:
        return self.stats()

    def restore(self, meta: dict) -> None:
        st = meta.get("phase_change", {})
        self.melted[None] = int(st.get("melted", 0))
        self.solidified[None] = int(st.get("solidified", 0))
        self.counts["evaporated"] = int(st.get("evaporated", 0))
        self.removed_mass = float(st.get("removed_mass_kg", 0.0))
        self.removed_energy = float(st.get("removed_enthalpy_j", 0.0))
