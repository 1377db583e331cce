"""Path control, seed section 3.5.1 (eqs. 30-35, figs. 16-17), with control particles after
Thürey, Keiser, Pauly & Rüde 2009.

Control particles: a share `control_fraction` of the particles, picked by a hash of their id and the
shot's seed (the same ones on every run and after a resume; a split child, with a new id, is drawn
anew). Per liquid control particle c and path p, with k the node of p nearest to c, d = |x_c − x_k|,
V_a = x_c − x_k, V̂_b the path's direction at k and θ the angle between V_a and V̂_b, when d < R:

    F_a = −(V_a / R) sin θ                              eq. 30 (the seed's −V_a sin θ, V_a over R:
                                                        |F_a| is the distance off the path over R)
    F_v = V̂_b W(d, R),  W = (1 − (d / R)²)³             eq. 31 (a smooth falloff, 1 on the path, 0 at R)
    F_path = W_a F_a + W_v F_v                           eq. 32
    F_c += W_p F_path,  W_p = k_p (1 − cos θ_p)          eqs. 33-35, cos θ_p between the fluid's own
                                                        acceleration this substep (gravity, pressure,
                                                        viscosity: `accel`) and F_path; k_p = 0: W_p = 1

Each liquid particle i then takes its control neighbours' forces, falling off with distance (so
that detail smaller than a control particle's reach survives):

    a_i = Σ_c (F_c + C_d r̂_ic) W(r_ic, h_c) / max(Σ_c W(r_ic, h_c), W(0, h_i))   (c over i and its neighbours)

with r̂_ic the direction from i to c and C_d `droplet_attraction` (the seed's "attraction force to
enhance small droplet formation": the control particles draw their neighbours in, and thin melt
beads up around them; 0 by default),

added to the velocity after the non-pressure forces (`after_velocity`): the pressure solve that
follows keeps the steered fluid incompressible.

Heat (fig. 17): with a path's `heat` table, the heat absorption coefficient δ of every particle is
raised around the path's first node x_0: δ' = δ (1 + gain exp(−|x − x_0|² / (2 σ²))), read by the
radiation term (`absorption_scale`), so melting begins there.

Stable step: dt ≤ force_factor √(spacing / max |a_i|) ("path_control").
Reads: position, velocity, accel, h, phase, id. Writes: velocity, control_accel.
"""

import numpy as np
import taichi as ti

from pipeline.shot.terms.control import PathControlParams

from .. import loops
from ..curves import build_curve
from ..parts import Phase
from ..state import LIQUID
from .base import Term, acceleration_step

HASH_BITS = 24  # the control draw compares this many bits of the id's hash with the fraction


@ti.func
def falloff(d: ti.f32, reach: ti.f32) -> ti.f32:
    """(1 − (d / reach)²)³ inside reach, 0 beyond: 1 on the curve, smooth to 0 at the edge."""
    out = 0.0
    if d < reach:
        q = 1.0 - (d / reach) ** 2
        out = q * q * q
    return out


@ti.func
def id_hash(pid: ti.i64, seed: ti.u32) -> ti.u32:
    """A well-mixed 32-bit hash of a particle id (murmur3's finaliser)."""
    x = ti.cast(pid & ti.i64(0xFFFFFFFF), ti.u32) ^ ti.cast((pid >> 32) & ti.i64(0xFFFFFFFF), ti.u32) ^ seed
    x ^= x >> 16
    x *= ti.u32(0x85EBCA6B)
    x ^= x >> 13
    x *= ti.u32(0xC2B2AE35)
    x ^= x >> 16
    return x


def path_ranges(params):
    return lambda spacing: {"influence": float(params.influence or 4.0 * spacing)}


@ti.data_oriented
class PathControl(Term):
    name = "path_control"
    Params = PathControlParams
    phase = Phase.HEAT  # its absorption modulation is read by radiation; its force after the velocity update
    fields = {"control_accel": (ti.f32, 3)}  # F_c of the control particles (zero for the others)

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        spacing = ctx.layout.min_spacing
        self.curves = [build_curve(ctx.shot, p, "path", spacing, path_ranges(p)) for p in params.paths]
        counts = [len(c.nodes) for c in self.curves]
        self.n_paths = len(self.curves)
        self.node = ti.Vector.field(3, ti.f32, sum(counts))
        self.tangent = ti.Vector.field(3, ti.f32, sum(counts))
        self.node.from_numpy(np.concatenate([c.nodes for c in self.curves]).astype(np.float32))
        self.tangent.from_numpy(np.concatenate([c.tangents for c in self.curves]).astype(np.float32))
        starts = np.concatenate([[0], np.cumsum(counts)])
        per_path = {
            "first": (ti.i32, starts[:-1]),
            "last": (ti.i32, starts[1:]),
            "reach": (ti.f32, [c.ranges["influence"] for c in self.curves]),
            "w_a": (ti.f32, [p.attraction for p in params.paths]),
            "w_v": (ti.f32, [p.velocity for p in params.paths]),
            "k_p": (ti.f32, [p.feedback for p in params.paths]),
        }
        heated = [(c, p.heat) for c, p in zip(self.curves, params.paths) if p.heat is not None]
        self.n_heated = len(heated)
        per_heat = {
            "heat_origin": (ti.f32, [c.nodes[0] for c, _ in heated]),
            "heat_sigma": (ti.f32, [h.sigma or c.ranges["influence"] for c, h in heated]),
            "heat_gain": (ti.f32, [h.gain for _, h in heated]),
        }
        for name, (dtype, values) in {**per_path, **per_heat}.items():
            values = np.asarray(values, dtype=np.int32 if dtype == ti.i32 else np.float32)
            shape = max(len(values), 1)
            f = ti.Vector.field(3, dtype, shape) if values.ndim == 2 else ti.field(dtype, shape)
            if len(values):
                f.from_numpy(values)
            setattr(self, name, f)
        self.threshold = min(int(round(params.control_fraction * (1 << HASH_BITS))), 1 << HASH_BITS)
        self.seed = int(ctx.shot.spec.shot.seed) & 0x7FFFFFFF
        self.droplet = float(params.droplet_attraction)
        self.max_a2 = ti.field(ti.f32, ())

    def manifest_controls(self) -> list[dict]:
        return [c.manifest_entry() for c in self.curves]

    # ------------------------------------------------------------ heat (fig. 17)
    @ti.func
    def absorption_scale(self, i: ti.i32) -> ti.f32:
        """δ'/δ at particle i: 1 + Σ gain exp(−d² / 2σ²) over the heated paths' first nodes."""
        x = self.ctx.state.position[i]
        scale = 1.0
        for k in range(self.n_heated):
            d2 = (x - self.heat_origin[k]).norm_sqr()
            scale += self.heat_gain[k] * ti.exp(-d2 / (2.0 * self.heat_sigma[k] ** 2))
        return scale

    # ------------------------------------------------------------ forces (eqs. 30-35)
    @ti.func
    def is_control(self, i: ti.i32) -> ti.i32:
        return (id_hash(self.ctx.state.id[i], ti.u32(self.seed)) >> (32 - HASH_BITS)) < ti.u32(self.threshold)

    @ti.func
    def path_force(self, p: ti.i32, x: ti.math.vec3) -> ti.math.vec3:
        """W_a F_a + W_v F_v of path p at x (eq. 32); zero beyond its reach."""
        best, k_best = 1e30, -1
        for k in range(self.first[p], self.last[p]):
            d2 = (x - self.node[k]).norm_sqr()
            if d2 < best:
                best, k_best = d2, k
        f = ti.math.vec3(0.0)
        reach = self.reach[p]
        d = ti.sqrt(best)
        if d < reach:
            va = x - self.node[k_best]
            vb = self.tangent[k_best]
            sin_t = 0.0
            if d > 0.0:
                sin_t = va.cross(vb).norm() / d
            f = self.w_a[p] * (-va / reach) * sin_t + self.w_v[p] * vb * falloff(d, reach)
        return f

    @ti.kernel
    def control_forces(self):
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            fc = ti.math.vec3(0.0)
            if s.phase[i] == LIQUID and self.is_control(i):
                fluid = s.accel[i]
                for p in range(self.n_paths):
                    fp = self.path_force(p, s.position[i])
                    wp = 1.0
                    if self.k_p[p] > 0.0:
                        cos_p = 0.0
                        den = fluid.norm() * fp.norm()
                        if den > 0.0:
                            cos_p = fluid.dot(fp) / den
                        wp = self.k_p[p] * (1.0 - cos_p)
                    fc += wp * fp
            s.control_accel[i] = fc

    @ti.kernel
    def steer(self, dt: ti.f32):
        s, g, k = self.ctx.state, self.ctx.grid, self.ctx.kernels
        self.max_a2[None] = 0.0
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            if s.phase[i] == LIQUID:
                wsum = 0.0
                a = ti.math.vec3(0.0)
                if self.is_control(i):
                    w0 = k.w(0.0, s.h[i])
                    wsum += w0
                    a += s.control_accel[i] * w0
                for q in range(g.first[i], g.end(i)):
                    j = g.neighbors[q]
                    if s.phase[j] == LIQUID and self.is_control(j):
                        rij = g.offset(s.position[i], s.position[j])  # from j to i
                        r = rij.norm()
                        w = k.w(r, s.h[j])
                        wsum += w
                        a += s.control_accel[j] * w
                        if ti.static(self.droplet > 0.0):
                            if r > 0.0:
                                a -= self.droplet * w / r * rij
                a /= ti.max(wsum, k.w(0.0, s.h[i]))
                ti.atomic_max(self.max_a2[None], a.norm_sqr())
                s.velocity[i] += a * dt

    def after_velocity(self, dt: float):
        self.control_forces()
        self.steer(dt)

    def dt_limit(self) -> tuple[float, str]:
        return acceleration_step(self.ctx, self.max_a2[None], self.name)
