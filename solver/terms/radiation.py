"""Radiation from the shot's [[heat_sources]], seed eq. 19, only to particles each source sees.

Visibility: a cube depth map around each source rasterised from the particles every substep
(solver/visibility.py); the shadowed side of a body, and anything behind another body or a
collider, receives nothing. Absorbed power of a visible particle i from source s:

    falloff "inverse_square":  Q_i = a_i P_s max(cos θ, 0) A_i / (4π max(d, r_s)²)
        (irradiance E = P cos θ / (4π d²) on the surface share A_i of the
        particle, cos θ between its colour-field normal and the direction to the source)
    falloff "kernel":          Q_i = a_i P_s W_spiky(d, r_s) V_i     (eq. 19 as the seed writes
        it, Q_s Δt W per step, made a power density over the particle's volume)

a_i is the material's absorption (the seed's δ), times the `absorption_scale` of the parts that have
one (path control's fig. 17). Reads: position, radius, mass, density, object, surface_area,
surface_normal. Writes: heat_rate.
"""

import math

import numpy as np
import taichi as ti

from pipeline.shot.terms.radiation import RadiationParams

from .. import loops
from ..parts import Phase, Role
from ..services.heat_budget import HeatBudget
from ..services.surface import SurfaceField
from ..visibility import CubeDepthMap
from .base import Term


@ti.func
def spiky(r: ti.f32, h: ti.f32) -> ti.f32:
    """Spiky kernel W = 15 / (π h⁶) (h − r)³ [MCG03], the seed's weighting in eq. 19."""
    w = 0.0
    if r < h:
        w = 15.0 / (math.pi * h**6) * (h - r) ** 3
    return w


@ti.data_oriented
class Radiation(Term):
    name = "radiation"
    Params = RadiationParams
    phase = Phase.HEAT
    on_heat_clock = True
    roles = frozenset({Role.HEAT_SOURCE, Role.SURFACE})
    services = (HeatBudget, SurfaceField)

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        self.budget = ctx.require(HeatBudget)
        self.surface = ctx.require(SurfaceField)
        src = ctx.shot.spec.heat_sources
        self.count = len(src)
        self.map = CubeDepthMap(
            ctx.state,
            [h.position for h in src],
            params.resolution,
            params.splat,
            params.bias,
            params.max_splat_texels,
            occluders=map_collider_occluders(ctx),
        )
        self.power = ti.field(ti.f32, self.count)
        self.radius = ti.field(ti.f32, self.count)
        self.kernel_falloff = ti.field(ti.i32, self.count)
        self.power.from_numpy(np.asarray([h.power_w for h in src], np.float32))
        self.radius.from_numpy(np.asarray([h.radius for h in src], np.float32))
        self.kernel_falloff.from_numpy(np.asarray([h.falloff == "kernel" for h in src], np.int32))

    def absorption_parts(self) -> list:
        """Parts that modulate δ per particle (path control's fig. 17), read when the kernel compiles,
        after the scheme is built."""
        return [p for p in self.ctx.scheme.parts if p.has("absorption_scale")]

    @ti.kernel
    def irradiate(self):
        s, t, m = self.ctx.state, self.budget.tables, self.map
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            q = 0.0
            absorb = t.absorption[s.object[i]]
            for part in ti.static(self.absorption_parts()):
                absorb *= part.absorption_scale(i)
            for k in range(self.count):
                if m.visible(k, s.position[i], s.radius[i]):
                    to_src = m.source[k] - s.position[i]
                    d = to_src.norm()
                    if self.kernel_falloff[k]:
                        q += absorb * self.power[k] * spiky(d, self.radius[k]) * s.mass[i] / s.density[i]
                    else:
                        a = s.surface_area[i]
                        if a > 0.0:
                            nrm = s.surface_normal[i]
                            cos = 1.0  # an isolated particle faces every way
                            if nrm.norm_sqr() > 0.25:
                                cos = ti.max(nrm.dot(to_src) / ti.max(d, 1e-12), 0.0)
                            dd = ti.max(d, self.radius[k])
                            q += absorb * self.power[k] * cos * a / (4.0 * math.pi * dd * dd)
            s.heat_rate[i] += q

    def begin_substep(self, dt: float):
        self.surface.ensure()
        self.map.update()
        self.irradiate()


def map_collider_occluders(ctx):
    """(points, radii) of the map colliders' surfaces, which have no particles to cast their shadow;
    None without map colliders."""
    from ..collider_map import surface_samples

    spec, layout = ctx.shot.spec, ctx.layout
    points, radii = [], []
    for k, col in enumerate(spec.colliders):
        if col.boundary == "map":
            s = col.spacing or layout.min_spacing
            pts = surface_samples(col.shape, layout.collider_meshes.get(k), s)
            points.append(pts)
            radii.append(np.full(len(pts), s / 2))
    return (np.concatenate(points), np.concatenate(radii)) if points else None
