"""Adaptive particle splitting where a thread forms, seed section 3.4 (eqs. 26-29, figs. 12-14),
and merging back where split particles come to rest in bulk.

Criterion, per liquid particle i below `max_level` and faster than `min_speed`, from this substep's
pressure (the scheme's `pressure_pair`) and viscosity (the viscosity term's `viscous_accel`, the
explicit form whichever method integrates it), as accelerations:

    a_ext = g + Σ_{j solid} a^p_ij                   gravity and cohesion: the ghost solids' pressure where
                                                     it pulls i towards the solid (where it pushes i off,
                                                     it is contact, in neither sum: a drop landing on a
                                                     plate is no thread)
    a_int = Σ_{j liquid} (a^p_ij + a^μ_ij)           the liquid's pressure and viscosity
    split when ‖a_ext‖ > force_ratio ‖a_int‖ and a_ext · a_int < −opposition ‖a_ext‖ ‖a_int‖,
    and ‖a_int‖ ≥ internal_floor ‖a_ext‖, Σ_j (m_j / ρ0) W_ij ≤ max_fill and a gap behind i of
    more than min_gap spacings (the seed's two conditions, and three of ours: the floor keeps a
    falling drop, whose internal force is noise about zero, from splitting on the sign of that
    noise; the fill and the gap keep splitting to thin, stretched liquid, threads and edges, where
    the children fill gaps: in bulk they over-compress, a pressure kick)

Split (fig. 12): i stays where it is and `children` = s particles go behind it, against its motion
(b̂ = −v̂), spread evenly over the gap d to its nearest liquid neighbour behind it (within its
kernel radius: a particle with no liquid behind it trails nothing and does not split): child k at
x_i + (k / (s + 1)) d b̂. The group takes level l + 1, mass m / (s + 1) (eq. 26;
i keeps the rounding remainder, so the group's sum is m), kernel support and radius × (s + 1)^(−1/3)
(eq. 27); every other field (velocity, temperature, enthalpy, phase, material, the other parts'
state) is copied. Children take new ids counted up from the largest the run has had.

Merge (every `merge.every` substeps, `merge.enabled`): s + 1 liquid particles of one level ≥ 1 and
one object, each slower than `merge.max_speed`, in bulk (at least `merge.min_neighbours`
neighbours) and not meeting the split criterion, the partners within the first's kernel radius
and moving within `merge.max_speed` of it, become one particle of the level below: mass the sum,
position and velocity mass-weighted (momentum kept), temperature, specific enthalpy and the
viscoelastic stress mass-weighted, the first particle's id and other fields. One serial pass in index order, so the
pairing is the same on every run.

Mixed sizes (eqs. 28-29) in the pair sums are the kernels' and tables' (`Role.CHANGES_H`: the
assembly builds them mixed); the neighbour grid's cell already serves the largest support.
Capacity: room for `max_particles` dynamic particles is reserved when the run is assembled; a split
that would need more stops the run with the number it needs (`CapacityExceeded`).
Reads: position, velocity, mass, h, density, pressure, phase, object, split_level.
Writes: every field of new particles; mass, h, radius, split_level of split and merged ones.
"""

import math

import taichi as ti

from pipeline.shot.terms.splitting import SplittingParams

from .. import loops
from ..diagnosis import CapacityExceeded
from ..parts import Phase, Role
from ..services.object_tables import ObjectTables
from ..state import LIQUID
from .base import Term

BEHIND_COS = 0.5  # a liquid neighbour is behind i when it lies within 60° of the back direction
STILL = 1e-9  # m/s: slower than this a particle has no direction of motion (b̂ = −â_ext instead)
DEFAULT_PARTICLE_FACTOR = 4  # max_particles unset: room for this many times the seeded dynamic particles


@ti.data_oriented
class AdaptiveSplitting(Term):
    name = "splitting"
    Params = SplittingParams
    phase = Phase.SMOOTHING  # after XSPH: the last part of the substep, on the moved particles
    roles = frozenset({Role.CHANGES_H, Role.CHANGES_COUNT, Role.RESTART_STATE})
    fields = {
        "split_flag": (ti.i32, 0),  # 1: meets the criterion this substep
        "split_back": (ti.f32, 3),  # b̂ d: where the children go (the last child at (s / (s + 1)) of it)
        "split_source": (ti.i32, 0),  # a new slot's parent, while a split copies the fields
        "split_claimed": (ti.i32, 0),  # merge pass: already in a group
    }
    services = (ObjectTables,)

    @classmethod
    def max_neighbours(cls, params, base: int) -> int:
        """Split particles gather where the liquid is thin, but an unsplit particle beside them sees
        its half-space of level-1 ones, (s + 1) times as dense: (1 + (s + 1)) / 2 times the room."""
        return base * (params.children + 2) // 2

    @classmethod
    def max_dynamic(cls, params, dynamic: int) -> int:
        return params.max_particles if params.max_particles is not None else DEFAULT_PARTICLE_FACTOR * dynamic

    def __init__(self, params, ctx):
        super().__init__(params, ctx)
        self.children = int(params.children)
        self.ratio = self.children + 1
        self.max_level = int(params.max_level)
        self.force_ratio = float(params.force_ratio)
        self.opposition = float(params.opposition)
        self.internal_floor = float(params.internal_floor)
        self.max_fill = float(params.max_fill)
        self.min_gap = 2.0 * float(params.min_gap)  # in particle radii (a spacing is two)
        self.min_speed = float(params.min_speed)
        self.shrink = float(self.ratio ** (-1.0 / 3.0))  # eq. 27, one level
        self.max_particles = self.max_dynamic(params, ctx.layout.arrays["id"].size - ctx.layout.n_boundary)
        m = params.merge
        self.merge_on = bool(m.enabled)
        self.merge_every = int(m.every)
        self.merge_speed = float(m.max_speed)
        self.merge_neighbours = int(m.min_neighbours)
        self.gravity = ti.math.vec3(*ctx.gravity)
        self.has_enthalpy = hasattr(ctx.state, "enthalpy")
        self.has_stress = hasattr(ctx.state, "elastic_stress")  # the viscoelastic melt's τ
        self.tables = ctx.require(ObjectTables)
        self._count = ti.field(ti.i32, ())
        self._level = ti.field(ti.i32, ())
        self.partner = ti.field(ti.i32, self.children)  # the merge pass's group under construction
        self.next_id = 0
        self.counts = {"splits": 0, "merges": 0, "substeps": 0}

    # ------------------------------------------------------------ restart
    def begin_run(self) -> None:
        s = self.ctx.state
        self.next_id = int(s.id.to_numpy()[: s.n].max(initial=-1)) + 1
        self._update_spacing()

    def restore(self, meta: dict) -> None:
        st = meta.get("splitting")
        if st is None:  # a cache written before splitting was switched on
            self.begin_run()
            return
        self.next_id = int(st["next_id"])
        self.counts.update({k: int(st[k]) for k in self.counts})
        self._update_spacing()

    def restart_meta(self) -> dict:
        return {"splitting": {"next_id": self.next_id, **self.counts}}

    def stats(self) -> dict:
        return {"splitting": {**self.counts, "max_level": self._max_level_now()}}

    # ------------------------------------------------------------ the criterion
    def viscous_parts(self) -> list:
        """The parts whose viscous acceleration counts as internal force (read when the criterion
        compiles, after the scheme is built; none without a viscosity term)."""
        return [p for p in self.ctx.scheme.parts if hasattr(p, "viscous_accel")]

    @ti.kernel
    def _criterion(self) -> ti.i32:
        s, g, sc, k = self.ctx.state, self.ctx.grid, self.ctx.scheme, self.ctx.kernels
        self._count[None] = 0
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            flag = 0
            if s.phase[i] == LIQUID and s.split_level[i] < self.max_level:
                vi = s.velocity[i]
                speed = vi.norm()
                if speed >= self.min_speed:
                    ext = self.gravity
                    inner = ti.math.vec3(0.0)
                    xi, hi = s.position[i], s.h[i]
                    fill = s.mass[i] * k.w(0.0, hi)  # Σ_j m_j W_ij over liquid and ghost solids, over ρ0 below
                    back = -vi / ti.max(speed, STILL)
                    gap = 2.0 * hi  # the nearest liquid neighbour behind i (none: no thread behind it)
                    for p in range(g.first[i], g.end(i)):
                        j = g.neighbors[p]
                        rij = g.offset(xi, s.position[j])
                        r = rij.norm()
                        grad = sc.pair_grad(i, j, rij, r)
                        a = sc.pressure_pair(i, j, rij, r, grad)
                        if s.phase[j] == LIQUID:
                            inner += a
                            fill += s.mass[j] * k.w_pair(r, hi, s.h[j])
                            for t in ti.static(self.viscous_parts()):
                                inner += t.viscous_accel(i, j, rij, r, grad)
                            if -rij.dot(back) > BEHIND_COS * r:
                                gap = ti.min(gap, r)
                        else:
                            fill += self.tables.ghost_mass(i) * k.w_pair(r, hi, s.h[j])
                            if a.dot(rij) < 0.0:  # towards the solid: cohesion (a push off it is contact)
                                ext += a
                    ne, ni = ext.norm(), inner.norm()
                    fill /= self.tables.rest_density[s.object[i]]
                    holds = ni >= self.internal_floor * ne  # the liquid holds on to i at all
                    room = self.min_gap * s.radius[i] < gap < hi
                    if (
                        room
                        and fill <= self.max_fill
                        and holds
                        and ne > self.force_ratio * ni
                        and ext.dot(inner) < -self.opposition * ne * ni
                    ):
                        flag = 1
                        if speed < STILL:
                            back = -ext / ne
                        s.split_back[i] = back * gap
                        ti.atomic_add(self._count[None], 1)
            s.split_flag[i] = flag
        return self._count[None]

    # ------------------------------------------------------------ the split
    @ti.kernel
    def _plan(self, first: ti.i32):
        """New slots [first, first + s · flagged): each names its parent, in parent index order."""
        s = self.ctx.state
        ti.loop_config(serialize=True)
        for _ in range(1):
            k = first
            for i in range(s.n_boundary, first):
                if s.split_flag[i] != 0:
                    for _c in range(self.children):
                        s.split_source[k] = i
                        k += 1

    @ti.kernel
    def _clone(self, f: ti.template(), first: ti.i32, end: ti.i32):
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for k in range(first, end):
            f[k] = f[s.split_source[k]]

    @ti.kernel
    def _place(self, first: ti.i32, end: ti.i32, next_id: ti.i64):
        s = self.ctx.state
        ti.loop_config(serialize=loops.inline)
        for k in range(first, end):  # children: copies of their parent so far
            parent = s.split_source[k]
            rank = 1
            if k > first:  # the children of one parent are consecutive: rank = 1 + how many precede k
                m = k - 1
                while m >= first and s.split_source[m] == parent:
                    rank += 1
                    m -= 1
            s.position[k] = s.position[parent] + (ti.cast(rank, ti.f32) / self.ratio) * s.split_back[parent]
            s.mass[k] = s.mass[k] / self.ratio
            s.h[k] *= self.shrink
            s.radius[k] *= self.shrink
            s.split_level[k] += 1
            s.split_flag[k] = 0
            s.id[k] = next_id + ti.cast(k - first, ti.i64)
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, first):  # parents: the remainder of the mass (eq. 26 with the rounding)
            if s.split_flag[i] != 0:
                s.mass[i] = s.mass[i] - self.children * (s.mass[i] / self.ratio)
                s.h[i] *= self.shrink
                s.radius[i] *= self.shrink
                s.split_level[i] += 1

    def split(self, flagged: int) -> int:
        """Split the `flagged` particles that met the criterion; returns how many did."""
        if flagged == 0:
            return 0
        s = self.ctx.state
        first, added = s.n, flagged * self.children
        needed = s.n - s.n_boundary + added
        if needed > self.max_particles or s.n + added > s.capacity:
            raise CapacityExceeded(
                f"splitting {flagged} particle(s) needs room for {needed} dynamic particles, more than "
                f"terms.splitting.max_particles = {self.max_particles}; set it to at least {needed}"
            )
        self._plan(first)
        for name in s.field_names():
            if name != "split_source":  # the map itself stays as planned
                self._clone(getattr(s, name), first, first + added)
        self._place(first, first + added, self.next_id)
        s.n = first + added
        self.next_id += added
        self.counts["splits"] += flagged
        return flagged

    # ------------------------------------------------------------ merging back
    @ti.func
    def _calm(self, i: ti.i32) -> ti.i32:
        s, g = self.ctx.state, self.ctx.grid
        calm = 0
        if s.phase[i] == LIQUID and s.split_level[i] > 0 and s.split_flag[i] == 0 and s.split_claimed[i] == 0:
            if g.neighbor_count[i] >= self.merge_neighbours and s.velocity[i].norm() < self.merge_speed:
                calm = 1
        return calm

    @ti.kernel
    def _merge(self) -> ti.i32:
        """Groups of s + 1 calm particles of one level and object become one of the level below; the
        partners' keep flags (state.mask) drop to 0. Returns the number of groups."""
        s, g = self.ctx.state, self.ctx.grid
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            s.mask[i] = 1
            s.split_claimed[i] = 0
        ti.loop_config(serialize=True)
        for _ in range(1):
            groups = 0
            for i in range(s.n_boundary, s.n):
                if self._calm(i):
                    found = 0
                    xi, vi = s.position[i], s.velocity[i]
                    for p in range(g.first[i], g.end(i)):
                        j = g.neighbors[p]
                        if found < self.children and j >= s.n_boundary and self._calm(j):
                            same = s.split_level[j] == s.split_level[i] and s.object[j] == s.object[i]
                            near = g.offset(xi, s.position[j]).norm() < s.h[i]
                            if same and near and (s.velocity[j] - vi).norm() < self.merge_speed:
                                self.partner[found] = j
                                found += 1
                    if found == self.children:
                        m = s.mass[i]
                        mx = m * xi
                        mv = m * vi
                        mt = m * s.temperature[i]
                        mh = ti.cast(0.0, ti.f64)
                        if ti.static(self.has_enthalpy):
                            mh = ti.cast(m, ti.f64) * s.enthalpy[i]
                        m_tau = ti.Vector.zero(ti.f32, 6)
                        if ti.static(self.has_stress):
                            m_tau = m * s.elastic_stress[i]
                        for c in range(self.children):
                            j = self.partner[c]
                            mj = s.mass[j]
                            m += mj
                            mx += mj * (xi - g.offset(xi, s.position[j]))  # the partner's image nearest i
                            mv += mj * s.velocity[j]
                            mt += mj * s.temperature[j]
                            if ti.static(self.has_enthalpy):
                                mh += ti.cast(mj, ti.f64) * s.enthalpy[j]
                            if ti.static(self.has_stress):
                                m_tau += mj * s.elastic_stress[j]
                            s.split_claimed[j] = 1
                            s.mask[j] = 0
                        s.split_claimed[i] = 1
                        s.position[i] = g.wrap(mx / m)
                        s.velocity[i] = mv / m
                        s.temperature[i] = mt / m
                        if ti.static(self.has_enthalpy):
                            s.enthalpy[i] = mh / ti.cast(m, ti.f64)
                        if ti.static(self.has_stress):
                            s.elastic_stress[i] = m_tau / m
                        s.mass[i] = m
                        s.h[i] /= self.shrink
                        s.radius[i] /= self.shrink
                        s.split_level[i] -= 1
                        groups += 1
            self._count[None] = groups
        return self._count[None]

    def merge(self) -> int:
        groups = int(self._merge())
        if groups:
            self.ctx.state.compact(self.ctx.state.mask)
            self.counts["merges"] += groups
        return groups

    # ------------------------------------------------------------ the hook
    def end_substep(self, dt: float):
        """The criterion and the merge pass read this substep's neighbour lists, so they run before
        any particle is added; the split itself needs only the flags (which compaction carries)."""
        self.counts["substeps"] += 1
        flagged = int(self._criterion())
        changed = False
        if self.merge_on and self.counts["substeps"] % self.merge_every == 0:
            changed = self.merge() > 0
        changed = self.split(flagged) > 0 or changed
        if changed:
            self._update_spacing()

    # ------------------------------------------------------------ the finest spacing
    @ti.kernel
    def _levels(self) -> ti.i32:
        s = self.ctx.state
        self._level[None] = 0
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            ti.atomic_max(self._level[None], s.split_level[i])
        return self._level[None]

    def _max_level_now(self) -> int:
        return int(self._levels())

    def _update_spacing(self) -> None:
        """The step limits' length scale: the spacing of the finest level present (eq. 27)."""
        self.ctx.spacing_scale = math.pow(self.ratio, -self._max_level_now() / 3.0)
