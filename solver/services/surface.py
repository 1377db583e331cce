"""The colour-field surface that radiation and emission read (Müller, Charypar & Gross 2003).

The colour c_i = Σ_j V_j W_ij (self and boundary particles included, V = m/ρ) marks surface
particles (c_i below a threshold: a particle on a collider is not exposed) and gives their
outward normal −∇c/|∇c| and the surface area each stands for,

    A_i = V_i^(2/3) (1 − c_i) / (1 − c_flat)

with c_flat the colour of a particle on a flat lattice face (one layer, V^(2/3) each; an edge
counts about twice, an isolated particle about 4.5 V^(2/3) with the cubic kernel, a sphere of
its volume 4.84), or A_i = 4π h_i² as the seed's eq. 21 writes it (`area = "seed"`). One pass
per substep, the first time a part asks for it after the neighbour build.

Reads: position, mass, density, h. Writes: colour, surface_normal, surface_area.
"""

import math

import numpy as np
import taichi as ti

from .. import loops
from ..parts import Phase, Service


def flat_face_colour(kernel: str, support_factor: float) -> float:
    """Colour c of a particle on a flat face of a cubic lattice (numpy twin of the surface pass)."""
    from ..seeding import kernel_w, unit_lattice

    h = support_factor
    g = unit_lattice(h)
    w = kernel_w(kernel, np.linalg.norm(g, axis=1), h)
    volume = 1.0 / w.sum()
    return float(volume * w[g[:, 2] <= 0].sum())


@ti.data_oriented
class SurfaceField(Service):
    name = "surface"
    phase = Phase.HEAT
    on_heat_clock = True
    fields = {"colour": (ti.f32, 0), "surface_normal": (ti.f32, 3), "surface_area": (ti.f32, 0)}

    def __init__(self, ctx):
        super().__init__(ctx)
        self.seed_area = False
        self.threshold = 0.95
        self.c_flat = flat_face_colour(ctx.kernels.family, ctx.solver.support_factor)
        self._fresh = False

    def configure(self, area_model: str, threshold: float) -> None:
        """The emission term's choice of area model and threshold (before any kernel compiles)."""
        self.seed_area = area_model == "seed"
        self.threshold = float(threshold)

    @ti.kernel
    def _surface(self):
        s, g, k = self.ctx.state, self.ctx.grid, self.ctx.kernels
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            hi = s.h[i]
            vi = s.mass[i] / s.density[i]
            c = vi * k.w(0.0, hi)
            grad = ti.math.vec3(0.0)
            for p in range(g.first[i], g.end(i)):
                j = g.neighbors[p]
                rij = g.offset(s.position[i], s.position[j])
                r = rij.norm()
                vj = s.mass[j] / s.density[j]
                c += vj * k.w_pair(r, hi, s.h[j])
                grad += vj * k.grad_pair(rij, r, hi, s.h[j])
            s.colour[i] = c
            area = 0.0
            if c < self.threshold:
                if ti.static(self.seed_area):
                    area = 4.0 * math.pi * hi * hi
                else:
                    area = ti.pow(vi, 2.0 / 3.0) * ti.max(1.0 - c, 0.0) / (1.0 - self.c_flat)
            s.surface_area[i] = area
            gn = grad.norm()
            nrm = ti.math.vec3(0.0)
            if gn * hi > 1e-3:  # an isolated particle has no direction (faces every way)
                nrm = -grad / gn
            s.surface_normal[i] = nrm

    def ensure(self) -> None:
        """The colour-field pass, once per substep whichever part asks first."""
        if not self._fresh:
            self._surface()
            self._fresh = True

    def end_substep(self, dt: float):
        self._fresh = False  # the particles have moved
