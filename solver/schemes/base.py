"""What every pressure scheme shares: the SPH density sum with solid ghosts and density terms,
the diagnosis of one force contribution, the position update with collider/wall contact, and
the per-substep statistics (max |v|, max |a|, first non-finite particle).

A scheme subclasses `SchemeBase` and adds its pressure (`pressure_pair` for diagnosis, `prime`,
`substep`, `dt_limits`). Non-pressure physics stays in the terms, as SPlisHSPlasH keeps it.
"""

import math
from typing import NamedTuple

import taichi as ti

from .. import loops
from ..contact import contact
from ..parts import Part
from ..services.object_tables import ObjectTables
from ..state import LIQUID


class StepStats(NamedTuple):
    max_speed: float  # m/s over dynamic particles
    max_accel: float  # m/s²
    bad_particle: int  # index of a particle with a non-finite or huge value, -1 when none
    outside: int = 0  # dynamic particles outside the neighbour grid's box
    outside_particle: int = -1  # the highest index among them


@ti.func
def not_finite(x: ti.f32) -> ti.i32:
    """1 for NaN or ±inf, read from the exponent bits (all ones): no floating-point comparison that a
    fast-math flag could fold away."""
    return (ti.bit_cast(x, ti.u32) & ti.u32(0x7F800000)) == ti.u32(0x7F800000)


@ti.data_oriented
class DensitySum:
    """ρ_i = m_i W(0, h_i) + Σ_j m_j W_ij + the density terms (W_ij = W(r_ij, h_i), with mixed sizes
    ½ (W(h_i) + W(h_j))) (eq. 2; a solid neighbour is a
    ghost with the liquid particle's mass, Schechter & Bridson 2012). A visitor of the neighbour build (begin, pair,
    end), so the sum is taken while each list is found; it also keeps W_ij per list entry when the
    grid holds kernel values (XSPH reads them: the positions do not move before it)."""

    def __init__(self, ctx, density_terms: list):
        self.ctx = ctx
        self.tables = ctx.require(ObjectTables)
        self.density_terms = density_terms

    @ti.func
    def begin(self, i: ti.i32) -> ti.f32:
        s = self.ctx.state
        return s.mass[i] * self.ctx.kernels.w(0.0, s.h[i])

    @ti.func
    def pair(self, i: ti.i32, j: ti.i32, slot: ti.i32, rij: ti.math.vec3, hi: ti.f32, acc: ti.f32) -> ti.f32:
        s, g = self.ctx.state, self.ctx.grid
        w = self.ctx.kernels.w_pair(rij.norm(), hi, s.h[j])
        if ti.static(g.has_kernel_values):
            g.kernel_value[slot] = w
        mj = s.mass[j]
        if s.phase[j] != LIQUID:
            mj = self.tables.ghost_mass(i)  # solid ghosts carry the liquid particle's mass
        return acc + mj * w

    @ti.func
    def end(self, i: ti.i32, count: ti.i32, acc: ti.f32):
        s = self.ctx.state
        if s.phase[i] == LIQUID:
            if ti.static(self.ctx.has_wall_map):  # the maps' share ρ0 ∫_B W, and ∫_B ∇W for the pressure
                phi, grad = self.ctx.walls.sample(s.position[i], s.h[i])
                acc += self.tables.rest_density[s.object[i]] * phi
                self.ctx.walls.grad[i] = grad
                self.ctx.walls.phi[i] = phi
            rho = acc
            for t in ti.static(self.density_terms):
                rho += t.density_extra(i, acc)  # given the particles' and the maps' sum
            s.density[i] = rho


@ti.data_oriented
class SchemeBase(Part):
    """A pressure scheme: the last part of the substep, which calls the Python hooks of every
    other part (`parts`, in hook order) and compiles their pair hooks into its own loops."""

    name = "scheme"
    services = (ObjectTables,)

    def __init__(self, ctx, parts: list):
        self.ctx = ctx
        self.parts = parts
        self.tables = ctx.require(ObjectTables)
        self.ghost = next((t for t in parts if t.name == "ghost"), None)
        self.has_ghost = self.ghost is not None
        self.density_terms = [t for t in parts if t.has("density_extra")]
        self.force_terms = [t for t in parts if t.has("accel_pair")]
        self.wall_map_terms = [t for t in parts if t.has("accel_wall_map")] if ctx.has_wall_map else []
        self.density_sum = DensitySum(ctx, self.density_terms)
        ctx.grid.attach(self.density_sum)
        self.gravity = ti.math.vec3(*ctx.gravity)
        self._v2, self._a2, self._bad = ti.field(ti.f32, ()), ti.field(ti.f32, ()), ti.field(ti.i32, ())
        self._outside, self._outside_particle = ti.field(ti.i32, ()), ti.field(ti.i32, ())
        self.last_stats = StepStats(0.0, 0.0, -1)
        # heat parts on their own step ([solver] heat_step = "own"): the Simulation sets heat_dt to
        # the heat step's length on the substep that starts one, None on the others
        self.heat_clocked = ctx.solver.heat_step == "own"
        self.heat_dt: float | None = None

    def run_hook(self, hook: str, dt: float) -> None:
        """`hook` of every part in order; a heat part on the heat clock only on a heat step, with its dt."""
        for t in self.parts:
            if self.heat_clocked and t.on_heat_clock:
                if self.heat_dt is not None:
                    getattr(t, hook)(self.heat_dt)
            else:
                getattr(t, hook)(dt)

    @classmethod
    def sound_speed_for(cls, shot, layout) -> float:
        """The speed of sound the scheme's equation of state uses (incompressible schemes: none)."""
        return 0.0

    # ------------------------------------------------------------ density (eq. 2, solid ghosts carry m_i)
    def build_and_density(self) -> None:
        """Neighbour lists with the density summed as each neighbour is found (one pass)."""
        self.ctx.grid.build(visit=True)

    def density(self) -> None:
        """The same sum over the existing lists (positions unchanged since the build)."""
        self.ctx.grid.revisit()

    @ti.func
    def pair_grad(self, i: ti.i32, j: ti.i32, rij: ti.math.vec3, r: ti.f32) -> ti.math.vec3:
        """∇W_ij, symmetrised over the two kernel sizes (eq. 28): the one gradient that the pressure
        and every force term of a pair share."""
        s = self.ctx.state
        return self.ctx.kernels.grad_sym(rij, r, s.h[i], s.h[j])

    # ------------------------------------------------------------ diagnosis
    @ti.kernel
    def term_accel_at(self, i: ti.i32, which: ti.template()) -> ti.math.vec3:
        """One force contribution at one particle (diagnosis after a blow-up)."""
        s, g = self.ctx.state, self.ctx.grid
        a = ti.math.vec3(0.0)
        ti.loop_config(serialize=loops.inline)
        for p in range(g.first[i], g.end(i)):
            j = g.neighbors[p]
            rij = g.offset(s.position[i], s.position[j])
            r = rij.norm()
            a += which(i, j, rij, r, self.pair_grad(i, j, rij, r))
        return a

    # ------------------------------------------------------------ integration
    @ti.kernel
    def integrate_velocity(self, dt: ti.f32):
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID:
                s.velocity[i] += s.accel[i] * dt

    @ti.kernel
    def integrate_position(self, dt: ti.f32):
        s, g = self.ctx.state, self.ctx.grid
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            if s.phase[i] == LIQUID:
                x, v = contact(self.ctx, i, s.position[i] + s.velocity[i] * dt, s.velocity[i], False)
                s.position[i] = g.wrap(x)
                s.velocity[i] = v

    @ti.kernel
    def _measure(self) -> ti.math.vec4:
        s, g = self.ctx.state, self.ctx.grid
        self._v2[None] = 0.0
        self._a2[None] = 0.0
        self._bad[None] = -1
        self._outside[None] = 0
        self._outside_particle[None] = -1
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):  # 0-D targets: Taichi reduces these per thread, no contention
            v2 = s.velocity[i].norm_sqr()
            a2 = s.accel[i].norm_sqr()
            ti.atomic_max(self._v2[None], v2)
            ti.atomic_max(self._a2[None], a2)
            rho = s.density[i]
            x2 = s.position[i].norm_sqr()
            bad = (
                not_finite(v2)
                or not_finite(a2)
                or not_finite(rho)
                or not_finite(x2)
                or (v2 > 1e30)
                or (a2 > 1e30)
                or (x2 > 1e30)
            )
            if bad:
                ti.atomic_max(self._bad[None], i)
            elif not g.inside(s.position[i]):
                ti.atomic_add(self._outside[None], 1)
                ti.atomic_max(self._outside_particle[None], i)
        return ti.math.vec4(
            self._v2[None], self._a2[None], ti.cast(self._outside[None], ti.f32), ti.cast(self._bad[None], ti.f32)
        )

    def measure(self) -> StepStats:
        """max |v|, max |a|, a non-finite particle (or -1) and the particles outside the grid's box,
        for dt and for diagnosis; kept as `last_stats` (one kernel and one transfer per substep)."""
        v2, a2, outside, bad = self._measure()
        outside = int(outside)
        self.last_stats = StepStats(
            math.sqrt(max(float(v2), 0.0)),
            math.sqrt(max(float(a2), 0.0)),
            int(bad),
            outside,
            int(self._outside_particle[None]) if outside else -1,
        )
        return self.last_stats

    def max_speed(self) -> float:
        return self.last_stats.max_speed

    def max_accel(self) -> float:
        return self.last_stats.max_accel
