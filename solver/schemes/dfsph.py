"""Divergence-free SPH (Bender & Koschier 2015, 2017), beside the seed's WCSPH.

With normalised density ρ̂_i = ρ_i / ρ0_i, volumes V_j = m_j / ρ0_j (a solid neighbour carries the
liquid particle's mass, V = m_i / ρ0_i: the ghost-mass boundary of the WCSPH scheme, Akinci-style
in the pressure: its κ is the liquid particle's, applied once), each substep is

    neighbours, ρ_i (eq. 2 with solid ghosts and the density terms) and, in the same walk, the factor
        α_i = 1 / ( |Σ_j V_j ∇W_ij|² + Σ_{j liquid} |V_j ∇W_ij|² )
    divergence solve: Dρ̂_i/Dt = Σ_j V_j (v_i − v_j)·∇W_ij → 0 (compression only) on v
    non-pressure accelerations (gravity, the terms' accel_pair), v* = v + a Δt, the terms'
        after_velocity hooks (ghost velocity, implicit viscosity, XSPH) — before the pressure solve
    constant-density solve: ρ̂*_i = ρ̂_i + Δt Σ_j V_j (v*_i − v*_j)·∇W_ij → 1 (compression only)
    x = x + v Δt (with the shared collider/wall contact)

Both solvers are Jacobi iterations on the stiffness κ (m²/s², p/ρ): κ_i = s_i α_i / Δt² (density,
s_i = ρ̂*_i − 1) or s_i α_i / Δt (divergence, s_i = Dρ̂_i/Dt), and
    v_i ← v_i − Δt [ Σ_{j liquid} V_j (κ_i + κ_j) ∇W_ij + Σ_{j solid} V_j κ_i ∇W_ij ],
until the mean s over the liquid is below `max_density_error` (resp. `max_divergence_error` / Δt).
When a term holds Δt below the scheme's own step Δt_s, the standing error ρ̂_i − 1 enters s_i
scaled by Δt / Δt_s (corrected over Δt_s, not within one tiny step). Δt_s is the CFL step, dt_max
and the force limit of the accelerations that no term limits itself: a term with its own step
limit (explicit viscosity) is integrated stably under it, and its acceleration in Δt_s made a
loop: a pressure kick raised the viscous acceleration, which shrank Δt_s, which raised the next
kick (the wax slope at μ = 1e3 with air ghosts, whose standing surface over-density the solve
cannot remove, ran away in five substeps).
Warm start: each solve starts from the previous substep's total κ (the density one in the
`pressure` field, p = κ ρ0; the divergence one ½ of the last, scaled by the step ratio).
Restart state (`attributes`, `restart_meta`): the κ totals per particle and the last
and own steps, so that a resumed run warm-starts as the uninterrupted one did. `pressure` is not
among them: every density solve rewrites it (warm start or reset) before anything reads it.
The factor is bounded: α_i ≤ `max_factor_ratio` × α of a particle inside a full lattice at its
kernel size (seeding.lattice_dfsph_factor). A liquid particle among solid particles at their kernel
tails has a tiny gradient sum; the solids' ghost mass gives it a standing over-density that moving
cannot remove, and the unbounded α turned it into a κ that threw its neighbours out of the lamp's
tank (docs/method.md, "Pressure: DFSPH").
Map walls (`[domain] walls = "map"`, solver/wall_map.py) are one more solid neighbour of every
particle: ∫_B ∇W from the density pass in α and both solves (v_b = 0, κ_i once), and their Φ share
of a full neighbourhood counts in the splash test of the divergence solve, as wall particles did.
Stable step: dt ≤ cfl · spacing / max |v| and the force limit; no sound speed.
"""

import math

import taichi as ti

from pipeline.cache import Attribute

from .. import loops, seeding
from ..parts import Part
from ..state import LIQUID
from .base import SchemeBase

FactorSums = ti.types.vector(5, ti.f32)  # ρ, Σ V_j ∇W_ij (3), Σ_liquid |V_j ∇W_ij|²

MIN_NEIGHBOURS_DIVERGENCE = 20  # fewer (3D): a splash or surface particle, left out of the divergence solve


def _by_step_limit(terms: list) -> tuple[list, list]:
    """(the terms without a step limit of their own, those with one)."""
    own = [t for t in terms if type(t).dt_limit is Part.dt_limit]
    return own, [t for t in terms if t not in own]


@ti.data_oriented
class Dfsph(SchemeBase):
    name = "dfsph"
    fields = {
        "dfsph_alpha": (ti.f32, 0),
        "dfsph_kappa": (ti.f32, 0),
        "dfsph_kappa_v": (ti.f32, 0),
        "dfsph_step": (ti.f32, 0),
        "dfsph_dv": (ti.f32, 3),
    }
    # what the next substep's warm start reads: the frame carries it (bit-identical resume)
    attributes = (
        Attribute(
            "dfsph_kappa",
            "float32",
            (),
            "m^2/s^2",
            "DFSPH density-solve stiffness kappa = p/rho0 summed over the last substep (warm start)",
        ),
        Attribute(
            "dfsph_kappa_v",
            "float32",
            (),
            "m^2/s",
            "DFSPH divergence-solve stiffness times the step, summed over the last substep (warm start)",
        ),
    )

    def __init__(
        self, params, ctx, parts: list, *, sound_speed: float = 0.0, cfl: float = 0.4, force_factor: float = 0.25
    ):
        super().__init__(ctx, parts)
        self.params = params
        self.cfl = float(params.cfl)
        self.force_factor = force_factor
        self.sound_speed = 0.0
        self.err = ti.field(ti.f64, ())
        self.count = ti.field(ti.i32, ())
        self.last: dict = {
            "density_iterations": 0,
            "divergence_iterations": 0,
            "density_error": 0.0,
            "divergence_error": 0.0,
        }
        self.totals = {"density_iterations": 0, "divergence_iterations": 0, "substeps": 0}
        self._last_dt = None
        self._own_dt = None  # the scheme's own stable step (its dt_limits), last asked
        # force terms that set no step limit of their own (their accelerations bound the scheme's step)
        self.own_force_terms, self.limited_force_terms = _by_step_limit(self.force_terms)
        self.own_wall_terms, self.limited_wall_terms = _by_step_limit(self.wall_map_terms)
        self._own_a2 = ti.field(ti.f32, ())  # max |a|² of gravity and the own force terms
        # V_j ∇W_ij per pair slot, from the build (DensityAndFactor): every solver iteration reads it
        # instead of re-evaluating the kernel (positions do not move until the solves are done)
        self.volume_grad = ti.Vector.field(3, ti.f32, ctx.grid.pair_capacity)
        # α's bound as the least denominator times h_i²: 1 / (ratio × α of a full lattice per h²)
        support = float(ctx.solver.support_factor)
        full_factor = seeding.lattice_dfsph_factor(ctx.kernels.family, support) / support**2
        self.least_denominator_h2 = 1.0 / (float(params.max_factor_ratio) * full_factor)
        ctx.grid.attach(DensityAndFactor(self.density_sum, self))  # α needs no density: one walk for both

    # ------------------------------------------------------------ restart
    def restart_meta(self) -> dict:
        """The Python side of the warm start: whether there was a last substep (and its dt), the own
        stable step the density solve's ω compares dt with, and the solver counters."""
        return {"dfsph": {"last_dt": self._last_dt, "own_dt": self._own_dt, "totals": dict(self.totals)}}

    def restore(self, meta: dict) -> None:
        st = meta.get("dfsph")
        if st is None:  # a fresh run: a cold start
            return
        self._last_dt, self._own_dt = st["last_dt"], st["own_dt"]
        self.totals.update({k: int(v) for k, v in st["totals"].items()})

    # ------------------------------------------------------------ helpers
    @ti.func
    def volume(self, i: ti.i32, j: ti.i32) -> ti.f32:
        s, t = self.ctx.state, self.tables
        v = 0.0
        if s.phase[j] == LIQUID:
            v = s.mass[j] / t.rest_density[s.object[j]]
        else:
            v = t.ghost_mass(i) / t.rest_density[s.object[i]]
        return v

    @ti.func
    def kappa(self, i: ti.i32) -> ti.f32:
        s, t = self.ctx.state, self.tables
        return s.pressure[i] / t.rest_density[s.object[i]]

    # ------------------------------------------------------------ one Jacobi solver for both constraints
    @ti.kernel
    def residual(self, dt: ti.f32, density: ti.template(), omega: ti.f32) -> ti.f64:
        return self._residual(dt, density, omega)

    @ti.kernel
    def iterate(self, dt: ti.f32, density: ti.template(), omega: ti.f32, scale: ti.f32, warm: ti.template()) -> ti.f64:
        """One Jacobi iteration in one launch: the correction, then the new residual."""
        self._correct(dt, density, scale, warm)
        return self._residual(dt, density, omega)

    @ti.func
    def _residual(self, dt: ti.f32, density: ti.template(), omega: ti.f32) -> ti.f64:
        """s_i (predicted compression, or compression rate) and this iteration's κ step; returns the
        mean s over the liquid (the density solve: dimensionless; the divergence solve: × dt)."""
        s, g, t = self.ctx.state, self.ctx.grid, self.tables
        self.err[None] = 0.0
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            step = 0.0  # solids keep a zero step: correct() then needs no phase test per pair
            if s.phase[i] == LIQUID:
                div = 0.0
                vi = s.velocity[i]
                for p in range(g.first[i], g.end(i)):
                    div += (vi - s.velocity[g.neighbors[p]]).dot(self.volume_grad[p])
                if ti.static(self.ctx.has_wall_map):  # static map walls: v_b = 0
                    div += vi.dot(self.ctx.walls.grad[i])
                if ti.static(density):
                    res = ti.max(omega * (s.density[i] / t.rest_density[s.object[i]] - 1.0) + dt * div, 0.0)
                    step = res * s.dfsph_alpha[i] / (dt * dt)
                    ti.atomic_add(self.err[None], ti.cast(res, ti.f64))
                else:
                    res = ti.max(div, 0.0)
                    neighbours = ti.cast(g.neighbor_count[i], ti.f32)
                    if ti.static(self.ctx.has_wall_map):  # the walls' share, as wall particles counted
                        neighbours += self.ctx.walls.phi[i] * self.ctx.walls.full_neighbours
                    if neighbours < MIN_NEIGHBOURS_DIVERGENCE:
                        res = 0.0
                    step = res * s.dfsph_alpha[i] / dt
                    ti.atomic_add(self.err[None], ti.cast(res * dt, ti.f64))
            s.dfsph_step[i] = step
        return self.err[None] / ti.max(ti.cast(self.count[None], ti.f64), 1.0)

    @ti.func
    def _correct(self, dt: ti.f32, density: ti.template(), scale: ti.f32, warm: ti.template()):
        """v_i −= Δt Σ V_j (κ_i + κ_j) ∇W_ij with κ this iteration's step, or (warm) the last substep's
        increments scaled, for particles that the last residual found compressed (step > 0)."""
        s, g, t = self.ctx.state, self.ctx.grid, self.tables
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            if s.phase[i] == LIQUID:
                ki = self.kval(i, density, warm) * scale
                dv = ti.math.vec3(0.0)
                for p in range(g.first[i], g.end(i)):  # a solid j has κ_j = 0 (zero step, see residual)
                    dv += (ki + self.kval(g.neighbors[p], density, warm) * scale) * self.volume_grad[p]
                if ti.static(self.ctx.has_wall_map):  # map walls take κ_i once, as solid particles
                    dv += ki * self.ctx.walls.grad[i]
                s.dfsph_dv[i] = -dt * dv
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID:
                s.velocity[i] += s.dfsph_dv[i]
                rho0 = t.rest_density[s.object[i]]
                if ti.static(warm):  # the applied warm start opens this substep's totals
                    k = self.kval(i, density, warm) * scale
                    if ti.static(density):
                        s.pressure[i] = k * rho0
                        s.dfsph_kappa[i] = 0.0
                    else:
                        s.dfsph_kappa_v[i] = 0.0
                else:
                    if ti.static(density):
                        s.pressure[i] += s.dfsph_step[i] * rho0
                        s.dfsph_kappa[i] += s.dfsph_step[i]
                    else:
                        s.dfsph_kappa_v[i] += s.dfsph_step[i] * dt

    @ti.func
    def kval(self, i: ti.i32, density: ti.template(), warm: ti.template()) -> ti.f32:
        s = self.ctx.state
        out = s.dfsph_step[i]
        if ti.static(warm):
            out = 0.0
            if s.dfsph_step[i] > 0.0:
                if ti.static(density):
                    out = s.dfsph_kappa[i]
                else:
                    out = s.dfsph_kappa_v[i]  # κ_v Δt of the last substep; the caller scales by ½ / Δt
        return out

    @ti.kernel
    def reset(self, density: ti.template()):
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            if ti.static(density):
                s.pressure[i] = 0.0
                s.dfsph_kappa[i] = 0.0
            else:
                s.dfsph_kappa_v[i] = 0.0

    def solve(self, dt: float, density: bool) -> tuple[int, float]:
        """Warm start (SPlisHSPlasH's scheme: the last substep's increments where compressed, then
        the increments restart from zero), then Jacobi iterations to the tolerance."""
        p = self.params
        tol = p.max_density_error if density else p.max_divergence_error
        min_iterations = p.min_iterations if density else p.min_divergence_iterations
        # a term may hold dt far below the scheme's own step (stiff explicit viscosity or elasticity):
        # the standing density error is then removed over the scheme's step, not within one tiny dt
        # (whose velocity kick, error · h / dt, would blow the fluid apart)
        omega = min(1.0, dt / self._own_dt) if self._own_dt else 1.0
        err = float(self.residual(dt, density, omega))
        if p.warm_start and self._last_dt is not None:
            err = float(self.iterate(dt, density, omega, 1.0 if density else 0.5 / dt, True))
        else:
            self.reset(density)
        it = 0
        while it < p.max_iterations and (err > tol or it < min_iterations):
            err = float(self.iterate(dt, density, omega, 1.0, False))
            it += 1
        return it, err

    # ------------------------------------------------------------ forces (non-pressure)
    @ti.func
    def pressure_pair(self, i: ti.i32, j: ti.i32, rij: ti.math.vec3, r: ti.f32, grad: ti.math.vec3) -> ti.math.vec3:
        """The last density solve's pressure acceleration from neighbour j (for diagnosis)."""
        s = self.ctx.state
        ki = self.kappa(i)
        kj = 0.0
        if s.phase[j] == LIQUID:
            kj = self.kappa(j)
        return -self.volume(i, j) * (ki + kj) * grad

    @ti.kernel
    def forces(self):
        s, g = self.ctx.state, self.ctx.grid
        self._own_a2[None] = 0.0
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            a = ti.math.vec3(0.0)
            if s.phase[i] == LIQUID:
                own = self.gravity
                limited = ti.math.vec3(0.0)
                for p in range(g.first[i], g.end(i)):  # one walk of the list for every term
                    j = g.neighbors[p]
                    rij = g.offset(s.position[i], s.position[j])
                    r = rij.norm()
                    grad = self.pair_grad(i, j, rij, r)
                    for t in ti.static(self.own_force_terms):
                        own += t.accel_pair(i, j, rij, r, grad)
                    for t in ti.static(self.limited_force_terms):
                        limited += t.accel_pair(i, j, rij, r, grad)
                for t in ti.static(self.own_wall_terms):
                    own += t.accel_wall_map(i)
                for t in ti.static(self.limited_wall_terms):
                    limited += t.accel_wall_map(i)
                ti.atomic_max(self._own_a2[None], own.norm_sqr())
                a = own + limited
            s.accel[i] = a

    # ------------------------------------------------------------ the step
    def prime(self) -> None:
        self.build_and_density()
        for t in self.parts:
            t.after_density()
        self.forces()
        self.measure()

    def build_and_density(self) -> None:
        """Neighbour lists, density and the DFSPH factor α with V_j ∇W_ij per pair, in one pass."""
        self.count[None] = 0  # the visitor counts the liquid particles
        super().build_and_density()

    def density(self) -> None:
        self.count[None] = 0
        super().density()

    def substep(self, dt: float) -> None:
        p = self.params
        self.build_and_density()
        self.run_hook("begin_substep", dt)
        for t in self.parts:
            t.after_density()
        liquid = int(self.count[None]) > 0  # nothing to solve without liquid (an elastic solid alone)
        if p.divergence_solve and liquid:
            it, err = self.solve(dt, False)
            self.last["divergence_iterations"], self.last["divergence_error"] = it, err
            self.totals["divergence_iterations"] += it
        self.forces()
        self.integrate_velocity(dt)
        for t in self.parts:
            t.after_velocity(dt)
        if liquid:
            it, err = self.solve(dt, True)
            self.last["density_iterations"], self.last["density_error"] = it, err
            self.totals["density_iterations"] += it
        self.totals["substeps"] += 1
        self.integrate_position(dt)
        self.run_hook("end_substep", dt)
        self._last_dt = dt

    def dt_limits(self) -> list[tuple[float, str]]:
        vmax, amax = self.max_speed(), self.max_accel()  # measured after the last substep (or prime)
        dx = self.ctx.min_spacing
        out = []
        if vmax > 0:
            out.append((self.cfl * dx / vmax, "cfl"))
        if amax > 0:
            out.append((self.force_factor * math.sqrt(dx / amax), "force"))
        own = [d for d, r in out if r == "cfl"]
        own_a = math.sqrt(max(float(self._own_a2[None]), 0.0))  # from the last force pass, as amax
        if own_a > 0:
            own.append(self.force_factor * math.sqrt(dx / own_a))
        self._own_dt = min(min(own, default=float("inf")), self.ctx.solver.dt_max)
        return out


@ti.data_oriented
class DensityAndFactor:
    """The neighbour build's visitor for DFSPH: the scheme's density sum and, in the same walk of each
    new list, the factor α_i = 1 / (|Σ_j V_j ∇W_ij|² + Σ_{j liquid} |V_j ∇W_ij|²), bounded by
    `max_factor_ratio` × a full lattice neighbourhood's, keeping V_j ∇W_ij at
    every pair slot for the solver iterations (positions do not move until the solves are done).
    Counts the liquid particles (the mean errors' denominator)."""

    def __init__(self, density_sum, scheme):
        self.density_sum = density_sum
        self.scheme = scheme

    @ti.func
    def begin(self, i: ti.i32) -> FactorSums:
        return FactorSums(self.density_sum.begin(i), 0.0, 0.0, 0.0, 0.0)

    @ti.func
    def pair(self, i: ti.i32, j: ti.i32, slot: ti.i32, rij: ti.math.vec3, hi: ti.f32, acc: FactorSums) -> FactorSums:
        sc = self.scheme
        rho = self.density_sum.pair(i, j, slot, rij, hi, acc[0])
        gv = sc.volume(i, j) * sc.pair_grad(i, j, rij, rij.norm())
        sc.volume_grad[slot] = gv
        sq = 0.0
        if sc.ctx.state.phase[j] == LIQUID:
            sq = gv.norm_sqr()
        return FactorSums(rho, acc[1] + gv[0], acc[2] + gv[1], acc[3] + gv[2], acc[4] + sq)

    @ti.func
    def end(self, i: ti.i32, count: ti.i32, acc: FactorSums):
        s = self.scheme.ctx.state
        self.density_sum.end(i, count, acc[0])
        if s.phase[i] == LIQUID:
            ti.atomic_add(self.scheme.count[None], 1)
            gv = ti.math.vec3(acc[1], acc[2], acc[3])
            if ti.static(self.scheme.ctx.has_wall_map):  # the map walls' Σ_b V_b ∇W_ib (density pass)
                gv += self.scheme.ctx.walls.grad[i]
            h = s.h[i]
            s.dfsph_alpha[i] = 1.0 / ti.max(gv.norm_sqr() + acc[4], self.scheme.least_denominator_h2 / (h * h))
