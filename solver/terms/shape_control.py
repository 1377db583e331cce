"""Shape control, seed section 3.5.2 (eqs. 36-37, figs. 18-19): contours drawn on a surface that
the melt fills and sets in.

Every liquid particle i (not only control particles: a droplet must not cross the contour) feels
every node k of every contour within its ranges, d = |x_i − x_k|:

    d < h₁:        a_i += C_Sr V̂_Sr,k W(d, h₁) Δ / h₁                      eq. 37, repulsion
    h₁ ≤ d < h₂:   a_i += C_Sa (x_k − x_i) / d W(d − h₁, h₂ − h₁) Δ / (h₂ − h₁)   eq. 36, attraction

with V̂_Sr,k = n_k × t_k (the surface normal under the node × the direction to the next node, fig. 18;
a closed contour is turned to point it inwards, solver/curves.py), W(d, r) = (1 − (d / r)²)³ and
Δ the node spacing: the sum over nodes is a line integral along the contour, so resampling it finer
does not make it stronger. The acceleration is added after the non-pressure forces
(`after_velocity`), before the pressure solve.

Setting (the seed: "we slightly lower down the temperature per iteration until it is below the
melting point"): a dynamic particle within h₂ of a node of a contour with `cooling_rate` > 0 loses
m c `cooling_rate` watts through the heat budget while it is warmer than its melting point less
`set_margin_k`, so that the melt along the contour sets there (the phase_change term sets it).

Stable step: dt ≤ force_factor √(spacing / max |a_i|) ("shape_control").
Reads: position, phase, mass, object, temperature. Writes: velocity, heat_rate.
"""

import numpy as np
import taichi as ti

from pipeline.shot.terms.control import ShapeControlParams

from .. import loops
from ..curves import build_curve, repulsion_directions
from ..parts import Phase
from ..services.heat_budget import HeatBudget
from ..state import LIQUID, SOLID
from .base import Term, acceleration_step
from .path_control import falloff

INNER_DEFAULT = 2.0  # h₁ in node spacings when the contour leaves it unset
OUTER_DEFAULT = 3.0  # h₂ in h₁


def contour_ranges(params):
    def ranges(spacing: float) -> dict:
        inner = float(params.inner or INNER_DEFAULT * spacing)
        return {"inner": inner, "outer": float(params.outer or OUTER_DEFAULT * inner)}

    return ranges


@ti.data_oriented
class ShapeControl(Term):
    name = "shape_control"
    Params = ShapeControlParams
    phase = Phase.HEAT  # its cooling goes into the heat budget before the budget closes
    services = (HeatBudget,)

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        spacing = ctx.layout.min_spacing
        self.curves = [build_curve(ctx.shot, c, "contour", spacing, contour_ranges(c)) for c in params.contours]
        self.budget = ctx.require(HeatBudget)
        per_node = {
            "node": np.concatenate([c.nodes for c in self.curves]),
            "repulsion": np.concatenate([repulsion_directions(c) for c in self.curves]),
        }
        rows = []
        for c, spec in zip(self.curves, params.contours):
            row = [
                c.ranges["inner"],
                c.ranges["outer"],
                spec.repulsion * c.spacing / c.ranges["inner"],
                spec.attraction * c.spacing / (c.ranges["outer"] - c.ranges["inner"]),
                spec.cooling_rate,
                spec.set_margin_k,
            ]
            rows += [row] * len(c.nodes)
        self.n_nodes = len(rows)
        for name, values in per_node.items():
            f = ti.Vector.field(3, ti.f32, self.n_nodes)
            f.from_numpy(values.astype(np.float32))
            setattr(self, name, f)
        self.ranges = ti.Vector.field(6, ti.f32, self.n_nodes)  # h₁, h₂, C_Sr Δ/h₁, C_Sa Δ/(h₂−h₁), K/s, K
        self.ranges.from_numpy(np.asarray(rows, np.float32))
        self.cools = any(c.cooling_rate > 0 for c in params.contours)
        self.max_a2 = ti.field(ti.f32, ())

    def manifest_controls(self) -> list[dict]:
        return [c.manifest_entry() for c in self.curves]

    @ti.func
    def accel_at(self, x: ti.math.vec3) -> ti.math.vec3:
        a = ti.math.vec3(0.0)
        for k in range(self.n_nodes):
            r = self.ranges[k]
            to_node = self.node[k] - x
            d = to_node.norm()
            if d < r[0]:
                a += r[2] * falloff(d, r[0]) * self.repulsion[k]
            elif d < r[1]:
                a += r[3] * falloff(d - r[0], r[1] - r[0]) * to_node / d
        return a

    @ti.kernel
    def steer(self, dt: ti.f32):
        s = self.ctx.state
        self.max_a2[None] = 0.0
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            if s.phase[i] == LIQUID:
                a = self.accel_at(s.position[i])
                ti.atomic_max(self.max_a2[None], a.norm_sqr())
                s.velocity[i] += a * dt

    @ti.kernel
    def cool(self):
        s, t = self.ctx.state, self.budget.tables
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID or s.phase[i] == SOLID:
                obj = s.object[i]
                rate = 0.0
                for k in range(self.n_nodes):
                    r = self.ranges[k]
                    if (self.node[k] - s.position[i]).norm() < r[1] and s.temperature[i] > t.melting_k[obj] - r[5]:
                        rate = ti.max(rate, r[4])
                s.heat_rate[i] -= s.mass[i] * t.specific_heat[obj] * rate

    def begin_substep(self, dt: float):
        if self.cools:
            self.cool()

    def after_velocity(self, dt: float):
        self.steer(dt)

    def dt_limit(self) -> tuple[float, str]:
        return acceleration_step(self.ctx, self.max_a2[None], self.name)
