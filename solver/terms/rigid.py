"""Solid remnants as rigid bodies: each connected cluster of an object's solid particles moves as one
body (two-way coupled with the liquid after Akinci, Ihmsen, Akinci, Solenthaler & Teschner 2012,
"Versatile rigid-fluid coupling for incompressible SPH").

Clusters: solid particles of one object closer than `link` spacings are joined (connected
components, on the host). The clusters are found again at the start of every frame and after any
substep in which a particle melted or set, so a particle that melts leaves its cluster and one that
sets joins the cluster it touches. Each cluster keeps its particles' offsets in its body frame at
that moment, so its particles keep their relative positions exactly (to float rounding) while it
moves. Linear and angular momentum carry over from the particles' velocities at each relabelling.

Per substep, for a cluster of mass M, centre c, orientation q, velocity V, angular velocity ω:

    F = M g + Σ_k f_k,   τ = Σ_k (x_k − c) × f_k,   f_k = −Σ_i m_i (a_p(i←k) + a_visc(i←k))

with a_p and a_visc the pressure scheme's and the viscosity term's accelerations of liquid
particle i from solid particle k: the liquid's reaction on the solid, pair by pair. Then
V += Δt F / M and ω += Δt I⁻¹ (τ − ω × I ω) (I the world inertia tensor, each particle a cube of
its spacing), and the particles take v_k = V + ω × (x_k − c). After the position update, contact
with the nearest solid that is not the body itself (colliders, walls, another object's solid,
another cluster): each particle's penetration and normal as the liquid's contact rule finds them. The cluster moves out by the deepest penetration along the mean normal. Each
contact's inward relative velocity is removed by an impulse on the body, contact after contact
(projected Gauss-Seidel on each contact's total impulse, `contact_iterations` passes, no
restitution). A resting block therefore
neither sinks nor bounces.

Reductions over a cluster's particles run serially per cluster, in order of particle id, so the
same shot gives the same cache on any number of threads.
Reads: position, velocity, mass, radius, normal, phase, object, id, and the liquid's pressure
and viscosity. Writes: position, velocity and normal (turned with the body) of the clusters'
particles.
"""

import numpy as np
import taichi as ti

from pipeline.shot.terms.rigid import RigidRemnantsParams

from .. import loops, transfer
from ..parts import Phase
from ..state import LIQUID, SOLID
from .base import Term

NO_SLOT = -1


@ti.func
def quat_matrix(q: ti.math.vec4) -> ti.math.mat3:
    """Rotation matrix of the unit quaternion q = (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ti.Matrix(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def clusters_of(x: np.ndarray, obj: np.ndarray, ids: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """Cluster number of each particle (by object, connected within `reach`), numbered by each
    cluster's smallest id so that the numbering does not depend on the particles' order."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    label = np.full(len(x), -1, np.int64)
    base = 0
    for o in np.unique(obj):
        idx = np.nonzero(obj == o)[0]
        pairs = cKDTree(x[idx]).query_pairs(float(reach[idx].max()), output_type="ndarray")
        n = len(idx)
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
        count, comp = connected_components(graph, directed=False)
        label[idx] = comp + base
        base += count
    smallest = np.full(base, np.iinfo(np.int64).max)
    np.minimum.at(smallest, label, ids.astype(np.int64))
    rank = np.empty(base, np.int64)
    rank[np.argsort(smallest)] = np.arange(base)
    return rank[label]


@ti.data_oriented
class RigidRemnants(Term):
    name = "rigid_remnants"
    Params = RigidRemnantsParams
    phase = Phase.SOLID
    fields = {
        "rigid_slot": (ti.i32, 0),  # its place in the cluster arrays, −1 outside every cluster
        "rigid_body": (ti.i32, 0),  # its cluster, −1 outside every cluster
        "rigid_force": (ti.f32, 3),
        "rigid_push": (ti.f32, 3),
    }

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        names = [o["name"] for o in ctx.objects]
        wanted = set(params.objects) if params.objects is not None else {o["name"] for o in ctx.objects}
        unknown = wanted - set(names)
        if unknown:
            raise ValueError(f"terms.rigid_remnants.objects: no object named {sorted(unknown)}")
        elastic = ctx.shot.spec.terms.elasticity
        if elastic is not None:
            both = wanted & (set(elastic.objects) if elastic.objects is not None else set(names))
            if both:
                raise ValueError(f"terms.rigid_remnants.objects: {sorted(both)} are under [terms.elasticity] too")
        self.objects = np.asarray(
            [k for k, o in enumerate(ctx.objects) if o["name"] in wanted and o["kind"] == "object"]
        )
        self.link = float(params.link)
        self.contact_iterations = int(params.contact_iterations)
        self.gravity = ti.math.vec3(*ctx.gravity)
        cap = ctx.state.capacity
        self.count = 0  # clusters
        self.members = 0
        self.member = ti.field(ti.i32, cap)  # slot -> particle index (located every substep)
        self.offset = ti.Vector.field(3, ti.f32, cap)  # slot -> offset in its body frame
        self.normal0 = ti.Vector.field(3, ti.f32, cap)  # slot -> its solid normal in the body frame
        self.impulse = ti.field(ti.f32, cap)  # slot -> its contact's impulse in this substep
        self.start = ti.field(ti.i32, cap + 1)  # cluster c holds slots start[c] .. start[c + 1]
        self.mass = ti.field(ti.f32, cap)
        self.centre = ti.Vector.field(3, ti.f32, cap)
        self.quat = ti.Vector.field(4, ti.f32, cap)
        self.vel = ti.Vector.field(3, ti.f32, cap)
        self.omega = ti.Vector.field(3, ti.f32, cap)
        self.inertia_inv = ti.Matrix.field(3, 3, ti.f32, cap)  # body frame
        self.inertia = ti.Matrix.field(3, 3, ti.f32, cap)
        self.dirty = True
        self._phase_change = None

    # ------------------------------------------------------------ clusters (host)
    def relabel(self) -> None:
        s = self.ctx.state
        nb, n = s.n_boundary, s.n
        phase, obj, x, v, m, radius, ids, normal = (
            a[nb:n]
            for a in transfer.read([s.phase, s.object, s.position, s.velocity, s.mass, s.radius, s.id, s.normal], n)
        )
        chosen = np.nonzero((phase == SOLID) & np.isin(obj, self.objects))[0]
        slot = np.full(s.capacity, NO_SLOT, np.int32)
        body = np.full(s.capacity, NO_SLOT, np.int32)
        self.count = self.members = 0
        if len(chosen):
            x, v, m, normal = (a[chosen].astype(np.float64) for a in (x, v, m, normal))
            spacing = 2.0 * radius[chosen].astype(np.float64)
            ids = ids[chosen]
            label = clusters_of(x, obj[chosen], ids, self.link * spacing)
            order = np.lexsort((ids, label))  # by cluster, then by id
            label, x, v, m, spacing, normal, chosen = (a[order] for a in (label, x, v, m, spacing, normal, chosen))
            k = int(label.max()) + 1
            start = np.searchsorted(label, np.arange(k + 1)).astype(np.int32)
            mass = np.bincount(label, weights=m, minlength=k)
            centre = (
                np.stack([np.bincount(label, weights=m * x[:, a], minlength=k) for a in range(3)], 1) / mass[:, None]
            )
            r = x - centre[label]
            eye = np.eye(3)
            per = m[:, None, None] * ((r * r).sum(1)[:, None, None] * eye - r[:, :, None] * r[:, None, :])
            per += (m * spacing**2 / 6.0)[:, None, None] * eye  # each particle a cube of its spacing
            inertia = np.zeros((k, 3, 3))
            np.add.at(inertia, label, per)
            momentum = np.zeros((k, 3))
            np.add.at(momentum, label, m[:, None] * v)
            angular = np.zeros((k, 3))
            np.add.at(angular, label, m[:, None] * np.cross(r, v))
            inv = np.linalg.inv(inertia)
            omega = np.einsum("kij,kj->ki", inv, angular)
            slot[nb + chosen] = np.arange(len(chosen), dtype=np.int32)
            body[nb + chosen] = label
            self.count, self.members = k, len(chosen)
            st = np.zeros(s.capacity + 1, np.int32)
            st[: len(start)] = start
            q = np.zeros((s.capacity, 4), np.float32)
            q[:, 0] = 1.0
            transfer.fill(
                [
                    (self.offset, r),
                    (self.normal0, normal),
                    (self.mass, mass),
                    (self.centre, centre),
                    (self.vel, momentum / mass[:, None]),
                    (self.omega, omega),
                    (self.inertia, inertia),
                    (self.inertia_inv, inv),
                    (self.start, st),
                    (self.quat, q),
                ]
            )
        transfer.fill([(s.rigid_slot, slot), (s.rigid_body, body)])
        self.dirty = False

    # ------------------------------------------------------------ device
    @ti.kernel
    def _locate(self):
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            k = s.rigid_slot[i]
            if k >= 0:
                self.member[k] = i

    def viscous_parts(self):
        return [p for p in self.ctx.scheme.parts if hasattr(p, "viscous_accel")]

    @ti.kernel
    def _reactions(self):
        """f_k of every cluster particle: the liquid's reaction, gathered over its neighbours."""
        s, g, sc = self.ctx.state, self.ctx.grid, self.ctx.scheme
        ti.loop_config(serialize=loops.inline)
        for k in range(s.n_boundary, s.n):
            f = ti.math.vec3(0.0)
            if s.rigid_slot[k] >= 0 and s.phase[k] == SOLID:
                for p in range(g.first[k], g.end(k)):
                    i = g.neighbors[p]
                    if s.phase[i] == LIQUID:
                        rik = g.offset(s.position[i], s.position[k])
                        r = rik.norm()
                        if r > 0.0:
                            grad = sc.pair_grad(i, k, rik, r)
                            a = sc.pressure_pair(i, k, rik, r, grad)
                            for t in ti.static(self.viscous_parts()):
                                a += t.viscous_accel(i, k, rik, r, grad)
                            f -= s.mass[i] * a
            s.rigid_force[k] = f

    @ti.func
    def world_inertia_inv(self, c: ti.i32) -> ti.math.mat3:
        rot = quat_matrix(self.quat[c])
        return rot @ self.inertia_inv[c] @ rot.transpose()

    @ti.kernel
    def _accelerate(self, dt: ti.f32):
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for c in range(self.count):
            force = self.mass[c] * self.gravity
            torque = ti.math.vec3(0.0)
            for m in range(self.start[c], self.start[c + 1]):
                k = self.member[m]
                if s.phase[k] == SOLID:
                    force += s.rigid_force[k]
                    torque += (s.position[k] - self.centre[c]).cross(s.rigid_force[k])
            rot = quat_matrix(self.quat[c])
            inertia = rot @ self.inertia[c] @ rot.transpose()
            inertia_inv = rot @ self.inertia_inv[c] @ rot.transpose()
            w = self.omega[c]
            self.vel[c] += dt * force / self.mass[c]
            self.omega[c] = w + dt * (inertia_inv @ (torque - w.cross(inertia @ w)))
        self._particle_velocities()

    @ti.func
    def _particle_velocities(self):
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for c in range(self.count):
            for m in range(self.start[c], self.start[c + 1]):
                k = self.member[m]
                if s.phase[k] == SOLID:
                    s.velocity[k] = self.vel[c] + self.omega[c].cross(s.position[k] - self.centre[c])

    @ti.func
    def _place(self):
        s, g = self.ctx.state, self.ctx.grid
        ti.loop_config(serialize=loops.inline)
        for c in range(self.count):
            rot = quat_matrix(self.quat[c])
            for m in range(self.start[c], self.start[c + 1]):
                k = self.member[m]
                if s.phase[k] == SOLID:
                    s.position[k] = g.wrap(self.centre[c] + rot @ self.offset[m])
                    s.normal[k] = rot @ self.normal0[m]

    @ti.kernel
    def _move(self, dt: ti.f32):
        ti.loop_config(serialize=loops.inline)
        for c in range(self.count):
            self.centre[c] += dt * self.vel[c]
            w = self.omega[c]
            q = self.quat[c]
            dq = (
                0.5
                * dt
                * ti.math.vec4(
                    -w[0] * q[1] - w[1] * q[2] - w[2] * q[3],
                    w[0] * q[0] + w[1] * q[3] - w[2] * q[2],
                    w[1] * q[0] + w[2] * q[1] - w[0] * q[3],
                    w[2] * q[0] + w[0] * q[2] - w[1] * q[1],
                )
            )
            self.quat[c] = (q + dq).normalized()
        self._place()

    @ti.kernel
    def _contacts(self):
        """Each cluster particle's push out of whatever solid is nearest and not its own body
        (colliders, walls, another object's solid or another cluster), by the liquid's contact
        rule: its centre stays a particle radius outside that solid along the solid's normal."""
        s, g = self.ctx.state, self.ctx.grid
        ti.loop_config(serialize=loops.inline)
        for k in range(s.n_boundary, s.n):
            push = ti.math.vec3(0.0)
            if s.rigid_slot[k] >= 0 and s.phase[k] == SOLID:
                best, best_r = -1, 1e30
                for p in range(g.first[k], g.end(k)):
                    j = g.neighbors[p]
                    if s.phase[j] != LIQUID and (j < s.n_boundary or s.rigid_body[j] != s.rigid_body[k]):
                        r = g.offset(s.position[k], s.position[j]).norm()
                        if r < best_r:
                            best, best_r = j, r
                if best >= 0:
                    nrm = s.normal[best]
                    if nrm.norm_sqr() > 0.25:
                        depth = g.offset(s.position[k], s.position[best]).dot(nrm)
                        gap = ti.max(s.radius[best], s.radius[k])
                        if depth < gap:
                            push = (gap - depth) * nrm
            s.rigid_push[k] = push

    @ti.kernel
    def _resolve(self):
        """Out of the colliders by the deepest push along the mean normal; the contacts' inward
        velocities stopped by sequential impulses (`contact_iterations` passes over the contacts)."""
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for c in range(self.count):
            deepest = 0.0
            normal_sum = ti.math.vec3(0.0)
            inv = self.world_inertia_inv(c)
            for m in range(self.start[c], self.start[c + 1]):
                self.impulse[m] = 0.0
            for _ in range(self.contact_iterations):
                for m in range(self.start[c], self.start[c + 1]):
                    k = self.member[m]
                    push = s.rigid_push[k]
                    depth = push.norm()
                    if s.phase[k] == SOLID and depth > 0.0:
                        n = push / depth
                        deepest = ti.max(deepest, depth)
                        normal_sum += push
                        r = s.position[k] - self.centre[c]
                        rn = r.cross(n)
                        vn = (self.vel[c] + self.omega[c].cross(r)).dot(n)
                        # projected Gauss-Seidel: this contact's total impulse stays a push (≥ 0)
                        total = ti.max(self.impulse[m] - vn / (1.0 / self.mass[c] + rn.dot(inv @ rn)), 0.0)
                        j = total - self.impulse[m]
                        self.impulse[m] = total
                        self.vel[c] += j * n / self.mass[c]
                        self.omega[c] += inv @ (j * rn)
            if normal_sum.norm() > 0.0:
                self.centre[c] += deepest * normal_sum / normal_sum.norm()
        self._place()
        self._particle_velocities()

    # ------------------------------------------------------------ hooks
    def begin_frame(self):
        self.dirty = True

    def begin_substep(self, dt: float):
        if self._phase_change is None:
            self._phase_change = next((p for p in self.ctx.scheme.parts if p.name == "phase_change"), False)
        if self.dirty:
            self.relabel()
        if self.count:
            self._locate()

    def after_velocity(self, dt: float):
        if self.count:
            self._reactions()
            self._accelerate(dt)

    def end_substep(self, dt: float):
        if self.count:
            self._move(dt)
            self._contacts()
            self._resolve()
        if self._phase_change and self._phase_change.changed_count:
            self.dirty = True

    def stats(self) -> dict:
        return {"rigid_remnants": {"clusters": self.count, "particles": self.members}}
