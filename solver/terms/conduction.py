"""Heat conduction, seed eqs. 22-25, in the form of Cleary & Monaghan 1999:

    dT_i/dt = 1/(ρ_i c_i) Σ_j (m_j/ρ_j) · 4 k_i k_j/(k_i + k_j) · (T_i − T_j) · (r_ij·∇_i W_ij) / (|r_ij|² + η² h²)

with ∇W the scheme's kernel gradient averaged over h_i and h_j and η = 0.1 (the 0.01 h² of the
reference), times a lattice calibration C: on a cubic lattice of the particles' spacing the sum
gives ∇²(x²) = 2/C instead of 2 (C = 0.992 for the cubic spline at h = 2 s, 0.921 for the spiky
gradient) — a constant error of the effective conductivity that would not fall with h at a fixed
h/s — so the operator is divided by it, as the seeding calibrates masses so that the lattice's
density is exact. The harmonic mean carries the flux across materials of different conductivity, and
the pair power V_i V_j K_ij (T_i − T_j) F_ij is antisymmetric, so Σ m c T is conserved to
rounding (the enthalpy accumulates in float64). The seed's eq. 24 is the same operator with
the viscosity Laplacian; this first-derivative form is the one that converges on disordered
particles (Brookshaw 1985). Colliders with a `conductivity` exchange heat at their fixed
temperature (a hot plate, a cold table); the others are insulated. A map collider
(solver/collider_map.py) enters as the integral of F over it, Σ_j V_j F_ij = ∫_C F dy, from the
table of the walls' drag without β (η = 0.1, the tables' softening), scaled to a lattice's first
layer as the drag is.

Reads: position, mass, density, h, temperature, object. Writes: heat_rate.
Stable step: dt ≤ f ρ c h² / k (f = solver.thermal_factor, h the finest spacing).
"""

import numpy as np
import taichi as ti

from pipeline.shot.terms.conduction import ConductionParams

from .. import loops
from ..parts import Phase, Role
from ..seeding import kernel_derivative, kernel_w, unit_lattice
from ..services.heat_budget import HeatBudget
from .base import Term


def lattice_laplacian_factor(kernel: str, support_factor: float, eta: float) -> float:
    """(1/2) Σ_j V_j 2 (0 − x_j²) (r_j·∇W)/(r_j² + η² h²) on a unit cubic lattice: 1 if exact."""
    h = support_factor
    g = unit_lattice(h)
    r = np.linalg.norm(g, axis=1)
    volume = 1.0 / kernel_w(kernel, r, h).sum()
    m = r > 0
    f = r[m] * kernel_derivative(kernel, r[m], h) / (r[m] ** 2 + (eta * h) ** 2)
    return float(np.sum(volume * 2.0 * (-(g[m, 0] ** 2)) * f) / 2.0)


def conduction_limit(rows: list[dict], factor: float, spacing: float) -> float:
    """dt <= f rho c dx^2 / k over every pair that exchanges heat: a particle of an object (its rho c)
    and an object or collider, at the pair's harmonic-mean conductivity (what the pair sum uses), so a
    conductive collider binds only as far as the wax it touches lets it. A collider's side is fixed."""
    limit = float("inf")
    for a in rows:
        if a["rho_c"] <= 0 or a["conductivity"] <= 0:
            continue
        for b in rows:
            if b["conductivity"] > 0:
                k = 2.0 * a["conductivity"] * b["conductivity"] / (a["conductivity"] + b["conductivity"])
                limit = min(limit, factor * a["rho_c"] * spacing**2 / k)
    return limit


@ti.data_oriented
class Conduction(Term):
    name = "conduction"
    Params = ConductionParams
    phase = Phase.HEAT
    on_heat_clock = True
    roles = frozenset({Role.HEAT_SOURCE})
    services = (HeatBudget,)

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        self.budget = ctx.require(HeatBudget)
        self.eta2 = float(params.eta) ** 2
        self.calibration = 1.0 / lattice_laplacian_factor(ctx.kernels.family, ctx.solver.support_factor, params.eta)
        rows = self.budget.tables.rows
        self.limit = conduction_limit(rows, ctx.solver.thermal_factor, ctx.min_spacing)
        # map colliders with a conductivity (solver/collider_map.py): their share of the pair sum
        self.map_heat = ()
        if ctx.has_wall_map and ctx.walls.has_colliders and ctx.walls.colliders.heat:
            ctx.walls.enable_conduction()
            self.map_heat = tuple(ctx.walls.colliders.heat)

    @ti.kernel
    def conduct(self):
        s, g, k, t = self.ctx.state, self.ctx.grid, self.ctx.kernels, self.budget.tables
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            ki = t.conductivity[s.object[i]]
            vi = s.mass[i] / s.density[i]
            ti_ = s.temperature[i]
            q = 0.0
            for p in range(g.first[i], g.end(i)):
                j = g.neighbors[p]
                kj = t.conductivity[s.object[j]]
                if ki > 0.0 and kj > 0.0:
                    rij = g.offset(s.position[i], s.position[j])
                    r = rij.norm()
                    hij = 0.5 * (s.h[i] + s.h[j])
                    grad = k.grad_sym(rij, r, s.h[i], s.h[j])
                    f = rij.dot(grad) / (r * r + self.eta2 * hij * hij)
                    kij = 4.0 * ki * kj / (ki + kj) * self.calibration
                    vj = s.mass[j] / s.density[j]
                    q += (vi * vj) * kij * (ti_ - s.temperature[j]) * f
            for c in ti.static(self.map_heat):  # Σ_j V_j F_ij over a map collider: its integral
                if ki > 0.0:
                    f = self.ctx.walls.colliders.heat_integral(c[0], s.position[i], s.h[i])
                    kij = 4.0 * ki * c[1] / (ki + c[1]) * self.calibration
                    q += vi * kij * (ti_ - c[2]) * f
            s.heat_rate[i] += q

    def begin_substep(self, dt: float):
        self.conduct()

    def dt_limit(self) -> tuple[float, str]:
        return self.limit, self.name
