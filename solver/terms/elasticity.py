"""Elastic stress of solid particles: corotated linear SPH elasticity with a Lagrangian (rest-state)
kernel (Becker, Ihmsen & Teschner 2009; Peer, Gissler, Band & Teschner 2018), the deformation
gradient from a second-order (quadratic moving least squares) rest-state fit, and zero-energy-mode
control (Ganzenmüller 2015). The seed abstract's elastic stress term.

Phase-0 (solid) particles of the objects this term selects become dynamic: the term integrates
them (gravity, elastic force, damping; contact with colliders and walls), the pressure scheme still
sees them as solids (ghost boundary of the liquid, which they move with). Rest state, per solid
particle i with rest neighbours j (same object, within the support at seeding, kept by particle id so
that the cell-order sort does not disturb them), V = m / ρ0:

    F_i  = Σ_j (x_j − x_i) ⊗ g_ij        g_ij: the gradient weights of a weighted least-squares fit
                                          u(X) ≈ u_i + G (X − X_i) + ½ (X − X_i)ᵀ H (X − X_i) at rest
                                          (weights W(X_ij)); exact for quadratic displacement fields,
                                          so a beam's surface strain is right (the first-order
                                          corrected kernel L_i ∇W_ij is one-sided there: a 4-layer
                                          cantilever came out 49 % too soft with it)
    F_i = R_i S_i (polar),  ε_i = S_i − I,  P_i = R_i (2μ ε_i + λ tr(ε_i) I)   (corotated linear)
    f_i  = Σ_j ( V_i P_i g_ij − V_j P_j g_ji )                              (−∂/∂x_i of Σ_k V_k Ψ(F_k))
         + Σ_j k_ij (x_ij − ½(F_i + F_j) X_ij),  k_ij = c_hg E V_i V_j W(X_ij) / |X_ij|²
    a_i  = f_i / m_i + g − damping · v_i

E(T) = E0 min(1, max(0, (T_m − T) / softening_k)) vanishes at the melting point (E0, ν from the
material or the term), a melted (liquid) particle leaves the elastic sums. Particles inside `anchor`
are held fixed (a clamp). Stable step: dt ≤ cfl · spacing / √((λ + 2μ) / ρ0) at E0.
Reads: position, velocity, mass, temperature, phase, object, id. Writes: velocity, position of
its solid particles.
"""

import math

import numpy as np
import taichi as ti

from pipeline.constants import ZERO_CELSIUS
from pipeline.shot.terms.elasticity import ElasticityParams

from .. import loops
from ..contact import contact
from ..parts import Phase
from ..state import BOUNDARY, LIQUID, SOLID
from .base import Term

MAX_REST_NEIGHBOURS = 64


@ti.data_oriented
class Elasticity(Term):
    name = "elasticity"
    Params = ElasticityParams
    phase = Phase.SOLID

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        from scipy.spatial import cKDTree

        rest = ctx.rest
        names = [o["name"] for o in ctx.objects]
        wanted = (
            set(params.objects)
            if params.objects is not None
            else {o["name"] for o in ctx.objects if o["kind"] == "object"}
        )
        unknown = wanted - set(names)
        if unknown:
            raise ValueError(f"terms.elasticity.objects: no object named {sorted(unknown)}")
        chosen = [k for k, o in enumerate(ctx.objects) if o["name"] in wanted and o["kind"] == "object"]
        nb = int(np.count_nonzero(rest["phase"] == BOUNDARY))
        sel = np.nonzero(
            (np.arange(len(rest["id"])) >= nb) & (rest["phase"] == SOLID) & np.isin(rest["object"], chosen)
        )[0]
        self.count = len(sel)
        k_obj = max(len(ctx.objects), 1)
        e0 = np.zeros(k_obj, np.float32)
        nu = np.zeros(k_obj, np.float32)
        tm = np.zeros(k_obj, np.float32)
        rho0 = np.ones(k_obj, np.float32)
        for k in chosen:
            mat = ctx.materials[k]
            e0[k] = params.youngs_modulus if params.youngs_modulus is not None else mat.youngs_modulus
            nu[k] = params.poisson_ratio if params.poisson_ratio is not None else mat.poisson_ratio
            tm[k] = mat.melting_point_c + ZERO_CELSIUS
            rho0[k] = mat.density
        self.e0_max = float(max((e0[k] for k in chosen), default=0.0))
        self.wave = 0.0
        for k in chosen:
            lam = e0[k] * nu[k] / ((1 + nu[k]) * (1 - 2 * nu[k]))
            mu = e0[k] / (2 * (1 + nu[k]))
            self.wave = max(self.wave, math.sqrt((lam + 2 * mu) / rho0[k]))
        self.cfl = float(params.cfl)
        self.damping = float(params.damping)
        self.softening = float(params.softening_k)
        self.c_hg = float(params.stabilization)
        self.gravity = ti.math.vec3(*ctx.gravity)
        n_ids = len(rest["id"])
        cap = max(self.count, 1)
        self.obj_e0, self.obj_nu, self.obj_tm, self.obj_rho0 = (ti.field(ti.f32, k_obj) for _ in range(4))
        for f, a in ((self.obj_e0, e0), (self.obj_nu, nu), (self.obj_tm, tm), (self.obj_rho0, rho0)):
            f.from_numpy(a)
        self.slot_of_id = ti.field(ti.i32, n_ids)
        self.index = ti.field(ti.i32, cap)  # slot -> current particle index
        self.rest_x = ti.Vector.field(3, ti.f32, cap)
        self.rest_h = ti.field(ti.f32, cap)
        self.volume = ti.field(ti.f32, cap)
        self.anchored = ti.field(ti.i32, cap)
        self.g = ti.Vector.field(3, ti.f32, (cap, MAX_REST_NEIGHBOURS))  # g_ij
        self.g_rev = ti.Vector.field(3, ti.f32, (cap, MAX_REST_NEIGHBOURS))  # g_ji
        self.nbr_count = ti.field(ti.i32, cap)
        self.nbr = ti.field(ti.i32, (cap, MAX_REST_NEIGHBOURS))
        self.F = ti.Matrix.field(3, 3, ti.f32, cap)
        self.P = ti.Matrix.field(3, 3, ti.f32, cap)
        self.accel = ti.Vector.field(3, ti.f32, cap)
        self.max_strain = ti.field(ti.f32, ())

        slot = np.full(n_ids, -1, np.int32)
        ids = rest["id"][sel].astype(np.int64)
        slot[ids] = np.arange(self.count, dtype=np.int32)
        self.slot_of_id.from_numpy(slot)
        if self.count == 0:
            return
        x = rest["position"][sel].astype(np.float64)
        h = rest["h"][sel].astype(np.float64)
        obj = rest["object"][sel]
        vol = (rest["mass"][sel] / rho0[obj]).astype(np.float64)
        anchored = np.zeros(self.count, np.int32)
        if params.anchor is not None:
            lo, hi = np.asarray(params.anchor.min), np.asarray(params.anchor.max)
            anchored = np.all((x >= lo) & (x <= hi), axis=1).astype(np.int32)
        tree = cKDTree(x)
        lists = tree.query_ball_point(x, r=float(h.max()) * (1 - 1e-9))
        nbr = np.full((self.count, MAX_REST_NEIGHBOURS), -1, np.int32)
        cnt = np.zeros(self.count, np.int32)
        for i, js in enumerate(lists):
            js = [j for j in js if j != i and obj[j] == obj[i] and np.linalg.norm(x[j] - x[i]) < h[i]]
            if len(js) > MAX_REST_NEIGHBOURS:
                raise ValueError(
                    f"elasticity: a solid particle has {len(js)} rest neighbours (at most {MAX_REST_NEIGHBOURS})"
                )
            cnt[i] = len(js)
            nbr[i, : len(js)] = js
        self.rest_x.from_numpy(x.astype(np.float32))
        self.rest_h.from_numpy(h.astype(np.float32))
        self.volume.from_numpy(vol.astype(np.float32))
        self.anchored.from_numpy(anchored)
        self.mirror = ti.field(ti.i32, cap)  # mirror clamp: the free partner slot of an anchored one, or -1
        self.mirror_scale = ti.Vector.field(3, ti.f32, ())
        partner = np.full(self.count, -1, np.int32)
        if params.anchor is not None and params.clamp == "mirror":
            partner = mirror_partners(x, anchored.astype(bool), lo, hi, float(h.max()), ctx.min_spacing)
        self.has_mirror = bool((partner >= 0).any())
        self.mirror.from_numpy(partner)
        self.nbr.from_numpy(nbr)
        self.nbr_count.from_numpy(cnt)
        self.anchored_count = int(anchored.sum())
        g, g_rev = quadratic_gradient_weights(x, nbr, cnt, h, ctx.solver.kernel)
        self.g.from_numpy(g.astype(np.float32))
        self.g_rev.from_numpy(g_rev.astype(np.float32))

    # ------------------------------------------------------------ rest state
    @ti.kernel
    def _locate(self):
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            sl = -1
            pid = s.id[i]
            if pid < self.slot_of_id.shape[0]:
                sl = self.slot_of_id[pid]
            if sl >= 0:
                self.index[sl] = i

    @ti.kernel
    def _mirror(self):
        """Mirror clamp: an anchored particle takes the negated displacement and velocity of its
        partner, the free particle at its reflection through the clamp face."""
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for a in range(self.count):
            b = self.mirror[a]
            if b >= 0:
                i, p = self.index[a], self.index[b]
                s.position[i] = self.rest_x[a] - (s.position[p] - self.rest_x[b])
                s.velocity[i] = -s.velocity[p]

    # ------------------------------------------------------------ the stress
    @ti.func
    def modulus(self, i: ti.i32) -> ti.f32:
        s = self.ctx.state
        o = s.object[i]
        e = self.obj_e0[o]
        if ti.static(self.softening > 0):
            e *= ti.math.clamp((self.obj_tm[o] - s.temperature[i]) / self.softening, 0.0, 1.0)
        else:
            if s.temperature[i] >= self.obj_tm[o]:
                e = 0.0
        if s.phase[i] == LIQUID:
            e = 0.0
        return e

    @ti.kernel
    def _stress(self):
        s = self.ctx.state
        self.max_strain[None] = 0.0
        ti.loop_config(serialize=loops.inline)
        for a in range(self.count):
            i = self.index[a]
            F = ti.Matrix.zero(ti.f32, 3, 3)
            for n in range(self.nbr_count[a]):
                j = self.index[self.nbr[a, n]]
                if s.phase[j] != LIQUID:
                    F += (s.position[j] - s.position[i]).outer_product(self.g[a, n])
            self.F[a] = F
            R, S = ti.polar_decompose(F)
            eps = S - ti.Matrix.identity(ti.f32, 3)
            e = self.modulus(i)
            nu = self.obj_nu[s.object[i]]
            lam = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
            mu = e / (2.0 * (1.0 + nu))
            self.P[a] = R @ (2.0 * mu * eps + lam * eps.trace() * ti.Matrix.identity(ti.f32, 3))
            ti.atomic_max(self.max_strain[None], ti.sqrt((eps * eps).sum()))

    @ti.kernel
    def _forces(self, dt: ti.f32):
        s, k = self.ctx.state, self.ctx.kernels
        ti.loop_config(serialize=loops.inline)
        for a in range(self.count):
            i = self.index[a]
            acc = ti.math.vec3(0.0)
            if s.phase[i] != LIQUID and self.anchored[a] == 0:
                h = self.rest_h[a]
                e = self.modulus(i)
                f = ti.math.vec3(0.0)
                for n in range(self.nbr_count[a]):
                    b = self.nbr[a, n]
                    j = self.index[b]
                    if s.phase[j] != LIQUID:
                        f += self.volume[a] * (self.P[a] @ self.g[a, n]) - self.volume[b] * (
                            self.P[b] @ self.g_rev[a, n]
                        )
                        if ti.static(self.c_hg > 0):
                            Xji = self.rest_x[b] - self.rest_x[a]
                            r0 = Xji.norm()
                            err = (s.position[j] - s.position[i]) - 0.5 * ((self.F[a] + self.F[b]) @ Xji)
                            kij = self.c_hg * e * self.volume[a] * self.volume[b] * k.w(r0, h) / (r0 * r0)
                            f += kij * err
                acc = f / s.mass[i] + self.gravity
            self.accel[a] = acc
        ti.loop_config(serialize=loops.inline)
        for a in range(self.count):
            i = self.index[a]
            if s.phase[i] != LIQUID:
                v = ti.math.vec3(0.0)
                if self.anchored[a] == 0:
                    v = (s.velocity[i] + dt * self.accel[a]) / (1.0 + self.damping * dt)
                s.velocity[i] = v

    @ti.kernel
    def _move(self, dt: ti.f32):
        s, g = self.ctx.state, self.ctx.grid
        ti.loop_config(serialize=loops.inline)
        for a in range(self.count):
            i = self.index[a]
            if s.phase[i] != LIQUID and self.anchored[a] == 0:
                x, v = contact(self.ctx, i, s.position[i] + s.velocity[i] * dt, s.velocity[i], True)
                s.position[i] = g.wrap(x)
                s.velocity[i] = v

    # ------------------------------------------------------------ hooks
    def begin_substep(self, dt: float):
        if self.count:
            self._locate()

    def after_velocity(self, dt: float):
        if self.count:
            if self.has_mirror:
                self._mirror()
            self._stress()
            self._forces(dt)

    def end_substep(self, dt: float):
        if self.count:
            self._move(dt)

    def dt_limit(self) -> tuple[float, str]:
        if self.count == 0 or self.wave <= 0:
            return float("inf"), self.name
        return self.cfl * self.ctx.min_spacing / self.wave, self.name


def quadratic_gradient_weights(x, nbr, cnt, h, kernel: str, ridge: float = 1e-4):
    """Per rest pair (i, j): g_ij with ∇u(X_i) ≈ Σ_j (u_j − u_i) g_ij exact for quadratic u (weighted
    least squares over the rest neighbours, weights W(|X_ij|, h); a small ridge on the curvature
    terms keeps corners, with fewer than nine neighbours, well posed). Returns (g, g_rev) with
    g_rev[i, n] = g_ji for j = nbr[i, n]."""
    from ..seeding import kernel_w

    n, K = nbr.shape
    valid = np.arange(K)[None, :] < cnt[:, None]
    j = np.where(valid, nbr, 0)
    d = (x[j] - x[:, None, :]) / h[:, None, None]  # (n, K, 3), scaled by the support
    r = np.linalg.norm(d, axis=2)
    w = np.where(valid, kernel_w(kernel, r, 1.0), 0.0)
    phi = np.concatenate(
        [d, d**2, d[..., [0]] * d[..., [1]], d[..., [1]] * d[..., [2]], d[..., [0]] * d[..., [2]]], axis=2
    )  # (n, K, 9)
    M = np.einsum("nk,nka,nkb->nab", w, phi, phi)
    scale = np.trace(M[:, :3, :3], axis1=1, axis2=2)[:, None] / 3.0
    reg = np.zeros((n, 9, 9))
    idx = np.arange(3, 9)
    reg[:, idx, idx] = ridge * scale
    coef = np.linalg.solve(M + reg, np.transpose(w[:, :, None] * phi, (0, 2, 1)))  # (n, 9, K)
    g = np.transpose(coef[:, :3, :], (0, 2, 1)) / h[:, None, None]  # (n, K, 3)
    g = np.where(valid[..., None], g, 0.0)
    g_rev = np.zeros_like(g)
    pos = {}
    for a in range(n):
        for m in range(cnt[a]):
            pos[(a, int(nbr[a, m]))] = m
    for a in range(n):
        for m in range(cnt[a]):
            b = int(nbr[a, m])
            g_rev[a, m] = g[b, pos[(b, a)]]
    return g, g_rev


def mirror_partners(x, anchored, lo, hi, support: float, spacing: float):
    """For a mirror clamp: the anchor face the solid leaves through (the face with the most free
    particles within one support outside it), and for each anchored particle the free particle
    nearest its reflection through that face (within a quarter spacing), else -1."""
    from scipy.spatial import cKDTree

    free = np.nonzero(~anchored)[0]
    best, face = -1, None
    for a in range(3):
        others = [b for b in range(3) if b != a]
        inside = np.all((x[free][:, others] >= lo[others]) & (x[free][:, others] <= hi[others]), axis=1)
        for plane, sign in ((lo[a], -1.0), (hi[a], 1.0)):
            d = (x[free, a] - plane) * sign
            count = int(np.count_nonzero(inside & (d > 0) & (d < support)))
            if count > best:
                best, face = count, (a, plane)
    partner = np.full(len(x), -1, np.int32)
    if face is None or best <= 0:
        return partner
    a, plane = face
    tree = cKDTree(x[free])
    idx = np.nonzero(anchored)[0]
    refl = x[idx].copy()
    refl[:, a] = 2 * plane - refl[:, a]
    dist, near = tree.query(refl)
    ok = dist < spacing / 4
    partner[idx[ok]] = free[near[ok]]
    return partner
