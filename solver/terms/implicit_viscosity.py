"""Implicit viscosity for spatially varying μ(T), solved matrix-free by block-Jacobi preconditioned
conjugate gradients (Weiler, Koschier, Brand & Bender 2018, "A physically consistent implicit
viscosity solver for SPH fluids"), with Weiler's operator (default) or Morris et al. 1997's.

After the other forces (v*), backward Euler on the viscous force, mass-weighted so that the
system is symmetric positive definite:

    m_i v_i + Δt Σ_j B_ij (v_i − v_j) = m_i v*_i,     c_ij = m_i m_j / (ρ_i ρ_j) · (−r_ij·∇W̄_ij) / (|r_ij|² + 0.01 h̄²)
    weiler: B_ij = 2(d+2) μ̄_ij c_ij r̂ r̂ᵀ  (default; μ̄ = ½(μ_i + μ_j); only the strain part: rigid
            rotation is free and angular momentum is kept; on a cubic lattice at support 2 spacings
            the axis neighbours carry no shear and the steady Poiseuille flow comes out 33 % fast:
            the lattice-seeded flow validations name "morris")
    morris: B_ij = (μ_i + μ_j) c_ij I       (consistent Laplacian on a lattice; brakes rigid rotation)
    map walls and colliders: the Morris wall block from the maps' integral, b_i I for the walls and
            b_i ((1 − α)(I − n nᵀ) + n nᵀ) for a collider of friction α (viscosity.py, wall_map_drag)
    solid neighbours: the Morris block with either operator (the r̂r̂ᵀ projection of a half-empty
    kernel at a wall under-counts the tangential drag: the steady Poiseuille profile came out 40 %
    fast with it, 0.3 % with the Morris wall block)

A solid neighbour j (collider, wall, unmelted solid) carries m_i, ρ_i, μ_i and enters with its
velocity v_s known (moved to the right-hand side), through the explicit term's wall map M
(v_ij = M (v_i − v_s): Morris et al.'s no-slip extrapolation β = min(β_max, 1 + d_wall / d_i),
its tangential part scaled by 1 − α under the ghost term; viscosity.py). B_ij M stays symmetric
positive semi-definite because the wall block B_ij is isotropic.

CG starts from v*; its first residual is Δt m_i a_i(v*), the explicit viscous force. With
`warm_start = true` (WarmStartedImplicitViscosity) it starts from v₀ = v* + Δv_prev, the last
substep's viscous change Δv = v − v* of each particle (Weiler et al. 2018's warm start): a substep's
Δv changes little from the last where the viscous force balances gravity and pressure (a hanging
thread: 85-95 iterations a solve from v*, 42-54 warm; docs/benchmarks.md). Off by default: only the thread
gains, and on the lamp-lit block it blew up (frames 1022-1035) until DFSPH's factor was bounded,
and with the bound it still gives that shot a 1.4 m/s spike (docs/method.md). Its Δv per particle
is restart state. It stops at
|r| ≤ tolerance · |m v*| (plus an absolute floor) or max_iterations (then the run goes on with
the last iterate and the shortfall is counted in `cg_stats`).

method = "auto": a substep whose Δt is within the explicit diffusion limit (viscous_factor ρ h²/μ)
takes one forward-Euler step of the same operator instead of the CG solve. No dt limit either way.
Reads: position, velocity, mass, density, temperature, object, normal, depth. Writes: velocity, mu.
"""

import math

import numpy as np
import taichi as ti

from pipeline.cache import Attribute

from .. import loops
from ..state import LIQUID
from .base import Term
from .viscosity import ExplicitViscosity

_SUMS = RZ, PAP, ALPHA, BETA = range(4)  # slots of ImplicitViscosity.sums


@ti.func
def _symmetric_times(b: ti.types.vector(6, ti.f32), v: ti.math.vec3) -> ti.math.vec3:
    """B v for a symmetric B stored as (xx, yy, zz, xy, xz, yz)."""
    return ti.math.vec3(
        b[0] * v[0] + b[3] * v[1] + b[4] * v[2],
        b[3] * v[0] + b[1] * v[1] + b[5] * v[2],
        b[4] * v[0] + b[5] * v[1] + b[2] * v[2],
    )


@ti.data_oriented
class ImplicitViscosity(ExplicitViscosity):
    name = "viscosity"
    fields = {"mu": (ti.f32, 0)}
    warm = False  # WarmStartedImplicitViscosity: the solve starts from v* + the last substep's Δv
    accel_pair = Term.accel_pair  # not a force-pass term: it solves after the velocity update
    accel_wall_map = Term.accel_wall_map

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        self.weiler = params.operator == "weiler"
        self.auto = params.method == "auto"
        self.tolerance = float(params.tolerance)
        self.max_iterations = int(params.max_iterations)
        cap = ctx.state.capacity
        self.r = ti.Vector.field(3, ti.f32, cap)
        self.p = ti.Vector.field(3, ti.f32, cap)
        self.z = ti.Vector.field(3, ti.f32, cap)
        self.ap = ti.Vector.field(3, ti.f32, cap)
        self.pre = ti.Matrix.field(3, 3, ti.f32, cap)
        # B_ij per pair slot (symmetric: xx yy zz xy xz yz), built by start() and read by every CG
        # iteration of the solve, which then need not recompute kernel gradients, μ and wall maps
        self.block = ti.Vector.field(6, ti.f32, ctx.grid.pair_capacity)
        self.sums = ti.field(ti.f64, len(_SUMS))  # the CG scalars kept on the device between launches
        # the map walls' isotropic block b_i (B = b_i I, v_s = 0 on the right-hand side), from start()
        self.wall_block = ti.Vector.field(6, ti.f32, cap if ctx.has_wall_map else 1)  # symmetric, as `block`
        self.cg_stats = {
            "solves": 0,
            "explicit_steps": 0,
            "iterations": 0,
            "max_iterations": 0,
            "unconverged": 0,
            "last_residual": 0.0,
        }

    # ------------------------------------------------------------ the operator
    @ti.func
    def pair(self, i: ti.i32, j: ti.i32):
        """(B_ij, the solid's velocity, is_solid) of one neighbour pair; a solid's B_ij holds the wall map."""
        s, g, k = self.ctx.state, self.ctx.grid, self.ctx.kernels
        rij = g.offset(s.position[i], s.position[j])
        r = rij.norm()
        solid = s.phase[j] != LIQUID
        mu_i = s.mu[i]
        mu_j = mu_i
        m_j, rho_j = self.tables.ghost_mass(i), s.density[i]
        if not solid:
            mu_j, m_j, rho_j = s.mu[j], s.mass[j], s.density[j]
        h = 0.5 * (s.h[i] + s.h[j])
        gw = k.grad_sym(rij, r, s.h[i], s.h[j])
        c = s.mass[i] * m_j / (s.density[i] * rho_j) * (-rij.dot(gw)) / (r * r + 0.01 * h * h)
        B = ti.Matrix.identity(ti.f32, 3) * ((mu_i + mu_j) * c)
        if ti.static(self.weiler):
            if not solid:
                n = rij / ti.max(r, 1e-12)
                B = (5.0 * (mu_i + mu_j) * c) * n.outer_product(n)  # 2(d+2) μ̄ c r̂r̂ᵀ, d = 3
        vw = ti.math.vec3(0.0)
        if solid:
            vw = s.velocity[j]
            B = B @ self.wall_map(i, j, rij)  # B is isotropic here: the product stays symmetric
        return B, vw, solid

    @ti.func
    def shift(self, i: ti.i32, forward: ti.template()) -> ti.math.vec3:
        """v₀ − v* of particle i: the warm start's Δv_prev (zero from v*, and in an explicit step)."""
        out = ti.math.vec3(0.0)
        if ti.static(self.warm and not forward):
            out = self.ctx.state.viscous_dv[i]
        return out

    @ti.kernel
    def start(self, dt: ti.f32, forward: ti.template()) -> ti.types.vector(3, ti.f64):
        """v₀ (v*, or warm-started: v* + Δv_prev), r0 = m v* − A v₀ (from v*: Δt m_i a_i(v*)), the
        block-Jacobi preconditioner P and z0 = P r0, in one pass; returns (|m v*|² (the CG scale), r·r,
        r·z). `forward`: take the explicit step v = v* + Δt a(v*) instead (auto, small Δt)."""
        s, g = self.ctx.state, self.ctx.grid
        scale2 = ti.cast(0.0, ti.f64)
        rr = ti.cast(0.0, ti.f64)
        rz = ti.cast(0.0, ti.f64)
        if ti.static(self.warm and not forward):
            ti.loop_config(serialize=loops.inline)
            for i in range(s.n_boundary, s.n):
                if s.phase[i] == LIQUID:
                    s.velocity[i] += s.viscous_dv[i]
                else:  # a solid's velocity is known; a particle that melts starts from its v*
                    s.viscous_dv[i] = ti.math.vec3(0.0)
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            shift = self.shift(i, forward)
            res = ti.math.vec3(0.0)
            D = ti.Matrix.identity(ti.f32, 3) * s.mass[i]
            z = ti.math.vec3(0.0)
            if s.phase[i] == LIQUID:
                vi = s.velocity[i]
                for p in range(g.first[i], g.end(i)):
                    j = g.neighbors[p]
                    B, vw, solid = self.pair(i, j)
                    self.block[p] = ti.Vector([B[0, 0], B[1, 1], B[2, 2], B[0, 1], B[0, 2], B[1, 2]])
                    if solid:
                        res += B @ (vw - vi)
                        D += dt * B
                    else:
                        res -= B @ (vi - s.velocity[j])
                        D += dt * B
                if ti.static(self.ctx.has_wall_map):
                    b = self.wall_map_drag(i)
                    self.wall_block[i] = ti.Vector([b[0, 0], b[1, 1], b[2, 2], b[0, 1], b[0, 2], b[1, 2]])
                    res -= b @ vi
                    D += dt * b
                scale2 += ti.cast((s.mass[i] * (vi - shift)).norm_sqr(), ti.f64)
            pre = D.inverse()
            res = res * dt - s.mass[i] * shift  # m v* − m v₀
            if s.phase[i] == LIQUID:
                z = pre @ res
                rr += ti.cast(res.norm_sqr(), ti.f64)
                rz += ti.cast(res.dot(z), ti.f64)
            self.r[i] = res
            self.pre[i] = pre
            self.z[i] = z
            self.p[i] = ti.math.vec3(0.0)  # iterate() makes p = z + 0 p on the first iteration
        if ti.static(forward):
            ti.loop_config(serialize=loops.inline)
            for i in range(s.n_boundary, s.n):
                if s.phase[i] == LIQUID:
                    s.velocity[i] += self.r[i] / s.mass[i]
                    if ti.static(self.warm):
                        s.viscous_dv[i] = self.r[i] / s.mass[i]
        self.sums[RZ] = rz
        self.sums[BETA] = 0.0
        return ti.Vector([scale2, rr, rz])

    @ti.kernel
    def iterate(self, dt: ti.f32) -> ti.types.vector(2, ti.f64):
        """One PCG iteration in one launch (the scalars stay in `sums` between launches):
        p = z + β p, Ap and p·Ap, α = r·z / p·Ap, v += α p, r −= α Ap, z = P r, then β = r·z new / old.
        Returns (r·r, p·Ap); a p·Ap that is not positive leaves v and r as they were (α = 0)."""
        s, g = self.ctx.state, self.ctx.grid
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID:
                self.p[i] = self.z[i] + ti.cast(self.sums[BETA], ti.f32) * self.p[i]
        pap = ti.cast(0.0, ti.f64)
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            out = ti.math.vec3(0.0)
            if s.phase[i] == LIQUID:
                pi = self.p[i]
                out = s.mass[i] * pi
                for p in range(g.first[i], g.end(i)):
                    j = g.neighbors[p]
                    d = pi  # a solid neighbour's velocity is known: it is on the right-hand side
                    if s.phase[j] == LIQUID:
                        d = pi - self.p[j]
                    out += dt * _symmetric_times(self.block[p], d)
                if ti.static(self.ctx.has_wall_map):
                    out += dt * _symmetric_times(self.wall_block[i], pi)
            self.ap[i] = out
            pap += ti.cast(self.p[i].dot(out), ti.f64)
        self.sums[PAP] = pap
        self.sums[ALPHA] = 0.0
        if pap > 0.0:
            self.sums[ALPHA] = self.sums[RZ] / pap
        rz = ti.cast(0.0, ti.f64)
        rr = ti.cast(0.0, ti.f64)
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID:
                alpha = ti.cast(self.sums[ALPHA], ti.f32)
                s.velocity[i] += alpha * self.p[i]
                if ti.static(self.warm):
                    s.viscous_dv[i] += alpha * self.p[i]
                r = self.r[i] - alpha * self.ap[i]
                self.r[i] = r
                z = self.pre[i] @ r
                self.z[i] = z
                rz += ti.cast(r.dot(z), ti.f64)
                rr += ti.cast(r.norm_sqr(), ti.f64)
        if self.sums[ALPHA] != 0.0:
            self.sums[BETA] = 0.0
            if self.sums[RZ] > 0.0:
                self.sums[BETA] = rz / self.sums[RZ]
            self.sums[RZ] = rz
        return ti.Vector([rr, pap])

    # ------------------------------------------------------------ the hook
    def explicit_limit(self) -> float:
        nu = float(self.mu_max[None])
        return float("inf") if nu <= 0 else self.viscous_factor * self.ctx.min_spacing**2 / nu

    def after_velocity(self, dt: float):
        if self.auto and dt <= self.explicit_limit():
            self.start(dt, True)
            self.cg_stats["explicit_steps"] += 1
            return
        scale2, rr, _ = (float(v) for v in self.start(dt, False))
        # |r| <= tol |m v*|, with a floor for a fluid at rest (1e-9 m/s on the mean particle mass)
        n = max(self.ctx.state.n_dynamic, 1)
        target2 = max(self.tolerance**2 * scale2, n * (1e-9 * self._mean_mass()) ** 2)
        it = 0
        while rr > target2 and it < self.max_iterations:
            rr_new, pap = (float(v) for v in self.iterate(dt))
            if pap <= 0 or not math.isfinite(pap):
                break
            rr = rr_new
            it += 1
        st = self.cg_stats
        st["solves"] += 1
        st["iterations"] += it
        st["max_iterations"] = max(st["max_iterations"], it)
        st["last_residual"] = math.sqrt(rr / scale2) if scale2 > 0 else 0.0
        if rr > target2:
            st["unconverged"] += 1

    def _mean_mass(self) -> float:
        if not hasattr(self, "_mass"):
            s = self.ctx.state
            m = s.mass.to_numpy()[s.n_boundary : s.n]
            self._mass = float(np.mean(m)) if len(m) else 1.0
        return self._mass

    def dt_limit(self) -> tuple[float, str]:
        return float("inf"), self.name


@ti.data_oriented
class WarmStartedImplicitViscosity(ImplicitViscosity):
    """The implicit solve started from v* + each particle's last viscous change (`warm_start = true`)."""

    fields = {"mu": (ti.f32, 0), "viscous_dv": (ti.f32, 3)}
    # the warm start of the next substep's solve: the frame carries it (bit-identical resume)
    attributes = (
        Attribute(
            "viscous_dv", "float32", (3,), "m/s", "implicit viscosity's velocity change v - v* of the last substep"
        ),
    )
    warm = True
