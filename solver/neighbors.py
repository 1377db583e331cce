"""Uniform-grid neighbour search with a counting sort, one neighbour list per substep.

Every pairwise pass (density, forces, XSPH, solver iterations) walks the same list instead of
the 27 cells again. The placement is parallel and then sorted by particle index inside each cell,
so the order of every neighbour sum is deterministic on every backend. Dynamic particles are
periodically permuted into cell order for memory locality.

The lists are compact: particle i's neighbours are the pair slots first[i] .. end(i) − 1 of one
flat array, each block of `LIST_BLOCK` consecutive particles filling its own region serially (a
fixed place per block: no global scan, and the same layout on every run). Per-pair data of later
passes (W_ij, V_j ∇W_ij) is kept at the same slots. Rows of a fixed width instead (max_neighbors
slots for ~30 neighbours) made the DFSPH solver passes 2-4x slower: the used third of each row is
spread over three times the memory.

A Verlet skin (`skin` > 0, `[solver] verlet_skin`): the cell search runs for candidates within
h + skin·h_max, and a substep's lists are those candidates filtered to h: exact while no particle
has moved skin·h_max / 2 since the search, which is redone then (and after any reorder, count
change, or frame start). The filter walks ~1.3-2x the neighbours instead of the 125 cells' worth
of candidates: it wins where substeps are short against the flow (sound-bound WCSPH).
"""

import math

import numpy as np
import taichi as ti

from . import loops
from .state import SPREAD_BLOCK

SCAN_BLOCK = 4096  # cells per block of the two-level prefix sum
LIST_BLOCK = 32  # particles per block of the list build (each block's lists are contiguous; 16 and
# 32 build as fast as fixed rows, 64 and 256 took twice as long on this CPU: Taichi
# runs a range-for in tasks of >= 512 turns, so ~500 blocks made one task, one thread)
assert SPREAD_BLOCK % LIST_BLOCK == 0


class NeighborOverflow(RuntimeError):
    pass


@ti.data_oriented
class NeighborGrid:
    def __init__(
        self,
        state,
        origin,
        extent,
        cell_size: float,
        periodic=(False, False, False),
        max_neighbors: int = 96,
        cells_per_support: int = 2,
        uniform_h: bool = False,
        kernel_values: bool = False,
        skin: float = 0.0,
    ):
        """`cell_size`: the largest support radius. `uniform_h`: every particle has that support (no
        per-pair max to take). `kernel_values`: keep a slot per list entry for W_ij (the density
        pass fills it; passes before the positions move read it instead of re-evaluating W)."""
        self.state = state
        self.uniform_h = bool(uniform_h)
        self.visitor = None
        self.periodic = tuple(bool(p) for p in periodic)
        self.support = float(cell_size)
        self.skin = float(skin)
        self.pad = self.skin * self.support  # the candidates' extra reach
        # cells of half the search radius: the stencil covers (2.5 h)^3 instead of (3 h)^3 of candidates
        self.reach = int(cells_per_support)
        cell_size = (cell_size + self.pad) / self.reach
        extent = np.asarray(extent, dtype=np.float64)
        dims = np.maximum(np.floor(extent / cell_size).astype(int), 1)
        # periodic axes: the cells tile the period exactly (cell size >= support radius)
        size = np.where(self.periodic, extent / dims, cell_size)
        self.dims = tuple(int(d) for d in dims)
        self.origin = ti.math.vec3(*[float(o) for o in origin])
        self.cell_size = ti.math.vec3(*[float(s) for s in size])
        self.period = ti.math.vec3(*[float(e) for e in extent])
        self.n_cells = int(np.prod(dims))
        self.max_neighbors = int(max_neighbors)
        cap = state.capacity
        self.cell_count = ti.field(ti.i32, self.n_cells)
        self.cell_start = ti.field(ti.i32, self.n_cells + 1)
        self.particle_cell = ti.field(ti.i32, cap)
        self.rank = ti.field(ti.i32, cap)
        self.n_blocks = -(-self.n_cells // SCAN_BLOCK)
        self.block_sum = ti.field(ti.i32, self.n_blocks)
        self.block_offset = ti.field(ti.i32, self.n_blocks)
        self.sorted = ti.field(ti.i32, cap)
        # one region of LIST_BLOCK * max_neighbors slots per block of dynamic particles
        self.pair_capacity = -(-cap // LIST_BLOCK) * LIST_BLOCK * self.max_neighbors
        self.neighbors = ti.field(ti.i32, self.pair_capacity)
        self.first = ti.field(ti.i32, cap)
        self.neighbor_count = ti.field(ti.i32, cap)
        self.overflow = ti.field(ti.i32, ())
        self.order = ti.field(ti.i32, cap)
        self.sorted_position = ti.Vector.field(3, ti.f32, cap)  # positions in cell order: streaming reads
        self.sorted_h = ti.field(ti.f32, cap if not self.uniform_h else 1)
        self.has_kernel_values = bool(kernel_values)
        self.kernel_value = ti.field(ti.f32, self.pair_capacity if kernel_values else 1)
        self.has_skin = self.skin > 0.0
        grow = ((self.support + self.pad) / self.support) ** 3 if self.has_skin else 1.0
        self.max_candidates = int(math.ceil(self.max_neighbors * grow))
        room = -(-cap // LIST_BLOCK) * LIST_BLOCK * self.max_candidates if self.has_skin else 1
        self.candidates = ti.field(ti.i32, room)
        self.candidate_first = ti.field(ti.i32, cap if self.has_skin else 1)
        self.candidate_count = ti.field(ti.i32, cap if self.has_skin else 1)
        self.searched_position = ti.Vector.field(3, ti.f32, cap if self.has_skin else 1)
        self.moved = ti.field(ti.f32, ())
        self._targets = {  # what a search fills: (slots, room per particle, extra reach, first, count)
            False: (self.neighbors, self.max_neighbors, 0.0, self.first, self.neighbor_count),
            True: (self.candidates, self.max_candidates, self.pad, self.candidate_first, self.candidate_count),
        }
        self._searched_version = -1  # the state's layout_version at the last search (-1: none yet)
        self.searches = 0  # cell searches and list builds so far (the skin's benchmark figures)
        self.builds = 0

    # ------------------------------------------------------------ geometry
    @ti.func
    def cell_coord(self, x: ti.math.vec3) -> ti.math.ivec3:
        c = ti.floor((x - self.origin) / self.cell_size, ti.i32)
        for a in ti.static(range(3)):
            if ti.static(self.periodic[a]):
                c[a] = c[a] % self.dims[a]
            else:
                c[a] = ti.math.clamp(c[a], 0, self.dims[a] - 1)
        return c

    @ti.func
    def inside(self, x: ti.math.vec3) -> ti.i32:
        """1 when x lies in the grid's box on every non-periodic axis (outside it, cell_coord
        would clamp the particle into an edge cell)."""
        ok = 1
        for a in ti.static(range(3)):
            if ti.static(not self.periodic[a]):
                u = (x[a] - self.origin[a]) / self.cell_size[a]
                if not (u >= 0.0 and u < self.dims[a]):  # false for NaN too
                    ok = 0
        return ok

    @ti.kernel
    def mark_inside(self, keep: ti.template()):
        """keep[i] = 1 for the dynamic particles inside the grid's box, 0 for the others."""
        s = self.state
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            keep[i] = self.inside(s.position[i])

    def box(self) -> tuple[list[float], list[float]]:
        """The grid's box (m): lower and upper corner; periodic axes span their period."""
        lo = [float(self.origin[a]) for a in range(3)]
        hi = [
            lo[a] + (float(self.period[a]) if self.periodic[a] else self.dims[a] * float(self.cell_size[a]))
            for a in range(3)
        ]
        return lo, hi

    @ti.func
    def flat(self, c: ti.math.ivec3) -> ti.i32:
        return (c[0] * self.dims[1] + c[1]) * self.dims[2] + c[2]

    @ti.func
    def offset(self, xi: ti.math.vec3, xj: ti.math.vec3) -> ti.math.vec3:
        """x_i − x_j, by the minimum image on periodic axes."""
        r = xi - xj
        for a in ti.static(range(3)):
            if ti.static(self.periodic[a]):
                r[a] -= self.period[a] * ti.round(r[a] / self.period[a])
        return r

    @ti.func
    def wrap(self, x: ti.math.vec3) -> ti.math.vec3:
        for a in ti.static(range(3)):
            if ti.static(self.periodic[a]):
                x[a] = self.origin[a] + (x[a] - self.origin[a]) % self.period[a]
        return x

    # ------------------------------------------------------------ build
    @ti.kernel
    def _count(self, n: ti.i32):
        ti.loop_config(serialize=loops.inline)
        for c in range(self.n_cells):
            self.cell_count[c] = 0
        ti.loop_config(serialize=loops.inline)
        for i in range(n):
            c = self.flat(self.cell_coord(self.state.position[i]))
            self.particle_cell[i] = c
            self.rank[i] = ti.atomic_add(self.cell_count[c], 1)  # racy rank: made deterministic below

    @ti.kernel
    def _scan_and_place(self, n: ti.i32):
        # exclusive prefix sum of the counts: block sums in parallel, block offsets serially
        ti.loop_config(serialize=loops.inline)
        for b in range(self.n_blocks):
            total = 0
            for c in range(b * SCAN_BLOCK, ti.min((b + 1) * SCAN_BLOCK, self.n_cells)):
                total += self.cell_count[c]
            self.block_sum[b] = total
        ti.loop_config(serialize=True)
        for b in range(self.n_blocks):
            if b == 0:
                self.block_offset[0] = 0
            else:
                self.block_offset[b] = self.block_offset[b - 1] + self.block_sum[b - 1]
        ti.loop_config(serialize=loops.inline)
        for b in range(self.n_blocks):
            start = self.block_offset[b]
            for c in range(b * SCAN_BLOCK, ti.min((b + 1) * SCAN_BLOCK, self.n_cells)):
                self.cell_start[c] = start
                start += self.cell_count[c]
        self.cell_start[self.n_cells] = n
        ti.loop_config(serialize=loops.inline)
        for i in range(n):
            self.sorted[self.cell_start[self.particle_cell[i]] + self.rank[i]] = i
        # ascending index inside every cell (a handful each): the order of every neighbour sum is
        # then the same on every run and backend, as a serial placement would give
        ti.loop_config(serialize=loops.inline)
        for c in range(self.n_cells):
            a, b = self.cell_start[c], self.cell_start[c + 1]
            for k in range(a + 1, b):
                v = self.sorted[k]
                m = k
                while m > a and self.sorted[m - 1] > v:
                    self.sorted[m] = self.sorted[m - 1]
                    m -= 1
                self.sorted[m] = v
        ti.loop_config(serialize=loops.inline)
        for k in range(n):
            self.sorted_position[k] = self.state.position[self.sorted[k]]
            if ti.static(not self.uniform_h):
                self.sorted_h[k] = self.state.h[self.sorted[k]]

    @ti.func
    def end(self, i: ti.i32) -> ti.i32:
        """One past particle i's last pair slot: its neighbours are neighbors[first[i]:end(i)]."""
        return self.first[i] + self.neighbor_count[i]

    @ti.func
    def _append(
        self,
        out: ti.template(),
        room: ti.template(),
        pad: ti.template(),
        i: ti.i32,
        base: ti.i32,
        xi: ti.math.vec3,
        hi: ti.f32,
        k0: ti.i32,
        k1: ti.i32,
        count: ti.i32,
    ) -> ti.i32:
        """Candidates sorted[k0:k1] within max(h_i, h_j) + pad of particle i go to its list in `out`,
        which starts at slot `base`. Branch-free:
        every candidate is written to the next slot and the slot advances only when it is a
        neighbour (the accept test is unpredictable once the flow is disordered)."""
        for k in range(k0, k1):
            j = self.sorted[k]
            d = self.offset(xi, self.sorted_position[k])
            hij = hi
            if ti.static(not self.uniform_h):
                hij = ti.max(hi, self.sorted_h[k])
            out[base + ti.min(count, room - 1)] = j
            count += ti.cast(d.dot(d) < (hij + pad) * (hij + pad), ti.i32) * ti.cast(j != i, ti.i32)
        return count

    @ti.func
    def _column(self, c: ti.math.ivec3, d: ti.math.ivec2, z0: ti.i32, z1: ti.i32) -> ti.math.ivec2:
        """The sorted range of cells z0..z1 in the column (c.x + d.x, c.y + d.y); empty outside a
        closed axis."""
        cx, cy = c[0] + d[0], c[1] + d[1]
        out = ti.math.ivec2(0, 0)
        inside = True
        if ti.static(self.periodic[0]):
            cx = (cx + self.dims[0]) % self.dims[0]
        elif cx < 0 or cx >= self.dims[0]:
            inside = False
        if ti.static(self.periodic[1]):
            cy = (cy + self.dims[1]) % self.dims[1]
        elif cy < 0 or cy >= self.dims[1]:
            inside = False
        if inside:
            out = ti.math.ivec2(
                self.cell_start[self.flat(ti.math.ivec3(cx, cy, z0))],
                self.cell_start[self.flat(ti.math.ivec3(cx, cy, z1)) + 1],
            )
        return out

    @ti.func
    def _search(
        self, out: ti.template(), room: ti.template(), pad: ti.template(), i: ti.i32, base: ti.i32, xi, hi
    ) -> ti.i32:
        """Particle i's list from the cells: every particle of the 125 within max(h_i, h_j) + pad."""
        ci = self.cell_coord(xi)
        count = 0
        # the column's z-cells: z0..z1, and on a wrapped axis then 0..e across the seam (at
        # most two contiguous runs, in the order of visiting the cells one by one; unrolling
        # the five cells instead made a kernel that took 85 s to compile)
        z0, z1, e = ci[2] - self.reach, ci[2] + self.reach, -1
        if ti.static(self.periodic[2]):
            if z0 < 0:
                e = z1
                z0 += self.dims[2]
                z1 = self.dims[2] - 1
            elif z1 >= self.dims[2]:
                e = z1 - self.dims[2]
                z1 = self.dims[2] - 1
        else:
            z0, z1 = ti.max(z0, 0), ti.min(z1, self.dims[2] - 1)
        # a loop, not a static unroll of the 25 columns: that took 13 s of Taichi's
        # compile for no measurable speed (28k dam break, build with density)
        side = 2 * self.reach + 1
        for column in range(side * side):
            d = ti.math.ivec2(column // side - self.reach, column % side - self.reach)
            r = self._column(ci, d, z0, z1)
            count = self._append(out, room, pad, i, base, xi, hi, r[0], r[1], count)
            if ti.static(self.periodic[2]):
                r2 = self._column(ci, d, 0, e)  # a second name: reusing r read stale bounds (Taichi 1.7.4)
                count = self._append(out, room, pad, i, base, xi, hi, r2[0], r2[1], count)
        return count

    @ti.func
    def _filter(self, i: ti.i32, base: ti.i32, xi, hi) -> ti.i32:
        """Particle i's list from its skin candidates: those within max(h_i, h_j), branch-free as
        `_append`."""
        s = self.state
        count = 0
        c0 = self.candidate_first[i]
        for p in range(c0, c0 + self.candidate_count[i]):
            j = self.candidates[p]
            d = self.offset(xi, s.position[j])
            hij = hi
            if ti.static(not self.uniform_h):
                hij = ti.max(hi, s.h[j])
            self.neighbors[base + ti.min(count, self.max_neighbors - 1)] = j
            count += ti.cast(d.dot(d) < hij * hij, ti.i32)
        return count

    @ti.kernel
    def _lists(self, visit: ti.template(), candidates: ti.template(), filtered: ti.template()):
        # `visit` is a bool, the visitor an attribute: a visitor object as a template argument would
        # keep this kernel out of Taichi's offline cache (every run would compile it again).
        # `candidates`: the skin's lists (h + pad, no visit) instead of the neighbour lists;
        # `filtered`: the neighbour lists from the skin's candidates instead of the cells
        out, room, pad, first, counts = ti.static(*self._targets[candidates])
        self.overflow[None] = 0
        s = self.state
        ti.loop_config(serialize=loops.inline)
        for turn in range((s.n - s.n_boundary + LIST_BLOCK - 1) // LIST_BLOCK):  # parallel over blocks
            b = s.spread_run(turn, LIST_BLOCK)  # balanced over the threads (ParticleState.spread)
            base = b * LIST_BLOCK * room
            for i in range(s.n_boundary + b * LIST_BLOCK, ti.min(s.n_boundary + (b + 1) * LIST_BLOCK, s.n)):
                xi = s.position[i]
                hi = s.h[i]
                count = 0
                if ti.static(filtered):
                    count = self._filter(i, base, xi, hi)
                else:
                    count = self._search(out, room, pad, i, base, xi, hi)
                if count > room:
                    ti.atomic_max(self.overflow[None], count)
                    count = room
                first[i] = base
                counts[i] = count
                if ti.static(candidates):
                    self.searched_position[i] = xi
                if ti.static(visit):  # the visitor walks the finished list while it is hot (the density pass)
                    self._visit(i, xi, hi)
                base += count
        if ti.static(filtered):  # the cells stay the last search's; `occupied` reads current positions
            ti.loop_config(serialize=loops.inline)
            for k in range(s.n):
                self.sorted_position[k] = s.position[self.sorted[k]]

    @ti.kernel
    def _largest_move(self):
        """The largest squared displacement of a dynamic particle since the last search (a wrap
        across a periodic face reads as a long move: a search follows, as it must)."""
        s = self.state
        self.moved[None] = 0.0
        ti.loop_config(serialize=loops.inline)
        for i in range(s.n_boundary, s.n):
            d = s.position[i] - self.searched_position[i]
            ti.atomic_max(self.moved[None], d.dot(d))

    @ti.func
    def _visit(self, i: ti.i32, xi: ti.math.vec3, hi: ti.f32):
        s = self.state
        acc = self.visitor.begin(i)
        for p in range(self.first[i], self.end(i)):
            j = self.neighbors[p]
            acc = self.visitor.pair(i, j, p, self.offset(xi, s.position[j]), hi, acc)
        self.visitor.end(i, self.neighbor_count[i], acc)

    @ti.kernel
    def revisit(self):
        """The attached visitor over the lists of the last build (positions unchanged since)."""
        s = self.state
        ti.loop_config(serialize=loops.inline)
        for turn in range(s.n_boundary, s.n):
            i = s.spread(turn)
            self._visit(i, s.position[i], s.h[i])

    @ti.func
    def occupied(self, x: ti.math.vec3, radius: ti.f32, exclude: ti.i32) -> ti.i32:
        """1 when a particle other than `exclude` lies within `radius` of the point x (x need not be
        a particle; used for the air-ghost test), else 0. Reads the cells of the last build."""
        # with a skin the cells are the last search's: a particle has moved less than pad / 2 since
        reach = radius + ti.static(self.pad / 2)
        lo = self.cell_coord(x - reach)
        hi = self.cell_coord(x + reach)
        found = 0
        for a in ti.static(range(3)):  # wrapped indices: walk the range through the seam
            if ti.static(self.periodic[a]):
                if hi[a] < lo[a]:
                    hi[a] += self.dims[a]
        cx = lo[0]
        while cx <= hi[0] and found == 0:
            cy = lo[1]
            while cy <= hi[1] and found == 0:
                cz = lo[2]
                while cz <= hi[2] and found == 0:
                    cz1 = cz
                    if ti.static(not self.periodic[2]):
                        cz1 = hi[2]  # the rest of the column is contiguous
                    f0 = self.flat(ti.math.ivec3(cx % self.dims[0], cy % self.dims[1], cz % self.dims[2]))
                    f1 = self.flat(ti.math.ivec3(cx % self.dims[0], cy % self.dims[1], cz1 % self.dims[2]))
                    k = self.cell_start[f0]
                    while k < self.cell_start[f1 + 1] and found == 0:
                        d = self.offset(x, self.sorted_position[k])
                        if d.dot(d) < radius * radius and self.sorted[k] != exclude:
                            found = 1
                        k += 1
                    cz = cz1 + 1
                cy += 1
            cx += 1
        return found

    def attach(self, visitor) -> None:
        """The visitor (begin/pair/end ti.funcs) that `build(visit=True)` runs over each finished list."""
        self.visitor = visitor

    def _sort_cells(self) -> None:
        """Every particle into its cell (counting sort; `sorted`, `cell_start`, `sorted_position`)."""
        self._count(self.state.n)
        self._scan_and_place(self.state.n)

    def build(self, visit: bool = False) -> None:
        """Cells, then every dynamic particle's list; with `visit`, the attached visitor then sums
        over that particle's list in the same pass (the density, fused into the build). With a skin
        the cell search runs only when the candidates may miss a neighbour."""
        visit = bool(visit) and self.visitor is not None
        self.builds += 1
        if not self.has_skin:
            self._sort_cells()
            self._lists(visit, False, False)
            self._check_overflow(self.max_neighbors)
            return
        if self._searched_version != self.state.layout_version or self._moved_too_far():
            self._sort_cells()
            self._lists(False, True, False)
            self._check_overflow(self.max_candidates)
            self._searched_version = self.state.layout_version
            self.searches += 1
        self._lists(visit, False, True)
        self._check_overflow(self.max_neighbors)

    def invalidate(self) -> None:
        """The next build searches the cells (at a frame's start: a resumed run then builds the
        same lists as the uninterrupted one)."""
        self._searched_version = -1

    def _moved_too_far(self) -> bool:
        self._largest_move()
        return float(self.moved[None]) >= (self.pad / 2) ** 2

    def _check_overflow(self, room: int) -> None:
        over = int(self.overflow[None])
        if over:
            raise NeighborOverflow(
                f"a particle has {over} neighbours, more than its list's room of {room} "
                f"(solver.max_neighbors, or more with splitting or solver.verlet_skin): the material is "
                f"over-compressed or the setting too low"
            )

    # ------------------------------------------------------------ locality
    @ti.kernel
    def _cell_order(self, first: ti.i32, n: ti.i32):
        ti.loop_config(serialize=True)
        for _ in range(1):
            k = first
            for s in range(n):
                i = self.sorted[s]
                if i >= first:
                    self.order[k] = i
                    k += 1

    def reorder(self, fields: list) -> None:
        """Permute dynamic particles into the cell order of their current positions. Only the cell
        sort runs (no lists): the next build makes the lists of the permuted particles."""
        s = self.state
        self._sort_cells()
        self._cell_order(s.n_boundary, s.n)
        s.apply_order(fields, self.order, s.n_boundary, s.n)


def brute_force_neighbors(positions: np.ndarray, h: np.ndarray, first: int, periodic=None, period=None):
    """Reference: for each particle i >= first, the set of j with |x_i − x_j| < max(h_i, h_j)."""
    out = []
    for i in range(first, len(positions)):
        r = positions[i] - positions
        if periodic is not None:
            for a in range(3):
                if periodic[a]:
                    r[:, a] -= period[a] * np.round(r[:, a] / period[a])
        d = np.linalg.norm(r, axis=1)
        mask = d < np.maximum(h[i], h)
        mask[i] = False
        out.append(set(np.nonzero(mask)[0].tolist()))
    return out
