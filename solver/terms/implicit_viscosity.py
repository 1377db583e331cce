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
    solid neighbours: the Morris block with either operator (the r̂r̂ᵀ projection of a half-empty
    kernel at a wall under-counts the tangential drag: the steady Poiseuille profile came out 40 %
    fast with it, 0.3 % with the Morris wall block)

A solid neighbour j (collider, wall, unmelted solid) carries m_i, ρ_i, μ_i and enters with its
velocity v_s known (moved to the right-hand side), through the explicit term's wall map M
(v_ij = M (v_i − v_s): Morris et al.'s no-slip extrapolation β = min(β_max, 1 + d_wall / d_i),
its tangential part scaled by 1 − α under the ghost term; viscosity.py). B_ij M stays symmetric
positive semi-definite because the wall block B_ij is isotropic.

CG starts from v*; its first residual is Δt m_i a_i(v*), the explicit viscous force. It stops at
|r| ≤ tolerance · |m v*| (plus an absolute floor) or max_iterations (then the run goes on with
the last iterate and the shortfall is counted in `cg_stats`).

method = "auto": a substep whose Δt is within the explicit diffusion limit (viscous_factor ρ h²/μ)
takes one forward-Euler step of the same operator instead of the CG solve. No dt limit either way.
Reads: position, velocity, mass, density, temperature, object, normal, depth. Writes: velocity, mu.
"""

import math

import numpy as np
import taichi as ti

from ..state import LIQUID
from .base import Term
from .viscosity import ExplicitViscosity


@ti.data_oriented
class ImplicitViscosity(ExplicitViscosity):
    name = "viscosity"
    fields = {"mu": (ti.f32, 0)}
    accel_pair = Term.accel_pair  # not a force-pass term: it solves after the velocity update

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
        self.sums = ti.field(ti.f64, 4)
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

    @ti.kernel
    def start(self, dt: ti.f32, forward: ti.template()) -> ti.f64:
        """r0 = Δt m_i a_i(v*) and the block-Jacobi preconditioner; returns |m v*|² (CG scale).
        `forward`: take the explicit step v = v* + Δt a(v*) instead (auto, small Δt)."""
        s, g = self.ctx.state, self.ctx.grid
        self.sums[3] = 0.0
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            res = ti.math.vec3(0.0)
            D = ti.Matrix.identity(ti.f32, 3) * s.mass[i]
            if s.phase[i] == LIQUID:
                vi = s.velocity[i]
                for p in range(g.first[i], g.end(i)):
                    j = g.neighbors[p]
                    B, vw, solid = self.pair(i, j)
                    if solid:
                        res += B @ (vw - vi)
                        D += dt * B
                    else:
                        res -= B @ (vi - s.velocity[j])
                        D += dt * B
                ti.atomic_add(self.sums[3], ti.cast((s.mass[i] * vi).norm_sqr(), ti.f64))
            self.r[i] = dt * res
            self.pre[i] = D.inverse()
        if ti.static(forward):
            for i in range(s.n_boundary, s.n):
                if s.phase[i] == LIQUID:
                    s.velocity[i] += self.r[i] / s.mass[i]
        return self.sums[3]

    @ti.kernel
    def precondition(self) -> ti.f64:
        s = self.ctx.state
        self.sums[0] = 0.0
        for i in range(s.n_boundary, s.n):
            z = ti.math.vec3(0.0)
            if s.phase[i] == LIQUID:
                z = self.pre[i] @ self.r[i]
            self.z[i] = z
            self.p[i] = ti.math.vec3(0.0)  # apply() makes p = z + 0 p on the first iteration
            ti.atomic_add(self.sums[0], ti.cast(self.r[i].dot(z), ti.f64))
        return self.sums[0]

    @ti.kernel
    def apply(self, dt: ti.f32, beta: ti.f32) -> ti.f64:
        """p = z + β p (the previous iteration's new direction; β = 0 on the first), then Ap and p·Ap."""
        s, g = self.ctx.state, self.ctx.grid
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID:
                self.p[i] = self.z[i] + beta * self.p[i]
        total = ti.cast(0.0, ti.f64)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            out = ti.math.vec3(0.0)
            if s.phase[i] == LIQUID:
                pi = self.p[i]
                out = s.mass[i] * pi
                for p in range(g.first[i], g.end(i)):
                    j = g.neighbors[p]
                    B, vw, solid = self.pair(i, j)
                    if solid:
                        out += dt * (B @ pi)
                    else:
                        out += dt * (B @ (pi - self.p[j]))
            self.ap[i] = out
            total += ti.cast(self.p[i].dot(out), ti.f64)
        return total

    @ti.kernel
    def update(self, alpha: ti.f32) -> ti.types.vector(2, ti.f64):
        """x += α p, r −= α Ap, z = P r; returns (r·z, r·r)."""
        s = self.ctx.state
        rz = ti.cast(0.0, ti.f64)
        rr = ti.cast(0.0, ti.f64)
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID:
                s.velocity[i] += alpha * self.p[i]
                r = self.r[i] - alpha * self.ap[i]
                self.r[i] = r
                z = self.pre[i] @ r
                self.z[i] = z
                rz += ti.cast(r.dot(z), ti.f64)
                rr += ti.cast(r.norm_sqr(), ti.f64)
        return ti.Vector([rz, rr])

    @ti.kernel
    def residual_norm(self) -> ti.f64:
        s = self.ctx.state
        self.sums[2] = 0.0
        for i in range(s.n_boundary, s.n):
            if s.phase[i] == LIQUID:
                ti.atomic_add(self.sums[2], ti.cast(self.r[i].norm_sqr(), ti.f64))
        return self.sums[2]

    # ------------------------------------------------------------ the hook
    def explicit_limit(self) -> float:
        nu = float(self.mu_max[None])
        return float("inf") if nu <= 0 else self.viscous_factor * self.ctx.min_spacing**2 / nu

    def after_velocity(self, dt: float):
        if self.auto and dt <= self.explicit_limit():
            self.start(dt, True)
            self.cg_stats["explicit_steps"] += 1
            return
        scale2 = float(self.start(dt, False))
        rr = float(self.residual_norm())
        # |r| <= tol |m v*|, with a floor for a fluid at rest (1e-9 m/s on the mean particle mass)
        n = max(self.ctx.state.n_dynamic, 1)
        target2 = max(self.tolerance**2 * scale2, n * (1e-9 * self._mean_mass()) ** 2)
        rz = float(self.precondition())
        it, beta = 0, 0.0
        while rr > target2 and it < self.max_iterations:
            pap = float(self.apply(dt, beta))
            if pap <= 0 or not math.isfinite(pap):
                break
            rz_new, rr = (float(v) for v in self.update(rz / pap))
            beta = rz_new / rz if rz > 0 else 0.0
            rz = rz_new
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
