"""Particle state: structure-of-arrays Taichi fields sized to a capacity, with active counts.

Layout: indices [0, n_boundary) hold static boundary particles (collider and wall samples);
[n_boundary, n) hold dynamic particles (liquid and solid object particles); [n, capacity) is
free room for particles that later terms add (splitting). Terms declare the extra fields they
need; a term that is not selected allocates nothing.

Loops over dynamic particles that walk neighbour lists (and the contact pass) take them in
`spread` order. Taichi's CPU range-for gives each thread one contiguous part of the range, and
particles in cell order are spatial neighbours whose work is alike: in a melting block the liquid
part does the forces and the solid part does not. When the threads' parts hold unequal liquid,
`choose_loop_order` turns on a fixed permutation of blocks; otherwise the order stays natural
(better cache reuse).

The active count `n` lives on the device as well as in Python: kernels that loop
`range(s.n_boundary, s.n)` read it at run time (a plain Python int would be baked into each
kernel when it compiles), so removing particles (evaporation, `compact`) or adding them
(splitting) needs no recompilation. Removal compacts the dynamic range in place, keeping the
survivors' order and their stable ids.
"""

import math

import numpy as np
import taichi as ti
from taichi.lang import impl

from pipeline.cache import PHASES

from . import loops, transfer

SPREAD_BLOCK = 2048  # particles per block of the spread order: a block's neighbours stay hot in
# cache (forced on a uniform 28k DFSPH flow it still costs ~6 % per substep)
SPREAD_IMBALANCE = 0.1  # spread when a thread's part holds this much more liquid than the mean
# (a half-solid 28k dam break: 7-10 % less wall time per substep)
SOLID, LIQUID, BOUNDARY = PHASES["solid"], PHASES["liquid"], PHASES["boundary"]

# name -> (taichi dtype, vector length or 0 for scalars, numpy dtype for the cache)
CORE_FIELDS = {
    "position": (ti.f32, 3, np.float32),
    "velocity": (ti.f32, 3, np.float32),
    "mass": (ti.f32, 0, np.float32),
    "h": (ti.f32, 0, np.float32),
    "radius": (ti.f32, 0, np.float32),
    "density": (ti.f32, 0, np.float32),
    "temperature": (ti.f32, 0, np.float32),
    "phase": (ti.i32, 0, np.uint8),
    "split_level": (ti.i32, 0, np.uint8),
    "object": (ti.i32, 0, np.int16),
    "id": (ti.i64, 0, np.int64),
}
# solver fields the cache carries for restart beyond the core contract
SOLVER_FIELDS = {
    "normal": (ti.f32, 3, np.float32),  # outward colour-field normal of solid particles
    "depth": (ti.f32, 0, np.float32),  # distance of a solid particle below its surface
}
# work fields every scheme needs (not cached: recomputed each substep)
WORK_FIELDS = {
    "pressure": (ti.f32, 0),
    "accel": (ti.f32, 3),
}


def _make(dtype, width: int, capacity: int):
    return ti.Vector.field(width, dtype, shape=capacity) if width else ti.field(dtype, shape=capacity)


@ti.data_oriented
class ParticleState:
    def __init__(
        self,
        capacity: int,
        extra_fields: dict[str, tuple] | None = None,
        cached_fields: dict[str, object] | None = None,
    ):
        self.capacity = int(capacity)
        self.n_boundary = 0
        self._n_device = ti.field(ti.i32, ())
        self._spread = ti.field(ti.i32, 2)  # whole blocks of dynamic particles, their stride
        self.spread_on = False
        self._n = 0
        self.layout_version = 0  # raised whenever particles change index or count (NeighborGrid's skin)
        self._keep_order = ti.field(ti.i32, self.capacity)
        self._kept = ti.field(ti.i32, ())
        self.mask = ti.field(ti.i32, self.capacity)  # keep flags for compact() outside the terms' own
        self._scratch: dict = {}
        for name, (dtype, width, _) in {**CORE_FIELDS, **SOLVER_FIELDS}.items():
            setattr(self, name, _make(dtype, width, self.capacity))
        for name, (dtype, width) in WORK_FIELDS.items():
            setattr(self, name, _make(dtype, width, self.capacity))
        self.extra: list[str] = []
        for name, (dtype, width) in (extra_fields or {}).items():
            if hasattr(self, name):
                continue
            setattr(self, name, _make(dtype, width, self.capacity))
            self.extra.append(name)
        # term fields that the cache carries (restart state): name -> numpy dtype
        self.cached = {k: np.dtype(v) for k, v in (cached_fields or {}).items() if k in self.extra}

    @property
    def n(self):
        """Active particle count: a Python int in Python scope, a device load inside kernels."""
        if impl.inside_kernel():
            return impl.subscript(None, self._n_device, None)
        return self._n

    @n.setter
    def n(self, value: int) -> None:
        self.layout_version += 1  # particles added or removed: index-keyed data elsewhere is stale
        self._n = int(value)
        self._n_device[None] = self._n
        self.set_loop_order(self.spread_on)

    def set_loop_order(self, spread: bool) -> None:
        """Spread order on or off (off: no whole blocks, `spread` is the identity)."""
        self.spread_on = bool(spread)
        blocks = (self._n - self.n_boundary) // SPREAD_BLOCK if self.spread_on else 0
        self._spread[0], self._spread[1] = blocks, _golden_stride(blocks)

    def choose_loop_order(self, threads: int) -> bool:
        """Spread order when one of `threads` contiguous parts of the dynamic range holds more than
        SPREAD_IMBALANCE above the mean count of liquid particles (the liquid-only passes' work:
        forces, XSPH, the pressure solves), else natural order. Deterministic: a function of the
        phases, called at the same substeps in a resumed run as in an uninterrupted one."""
        if threads <= 1 or self._n - self.n_boundary < 2 * SPREAD_BLOCK:  # nothing to permute or balance:
            self.set_loop_order(False)  # no copy of the phases (a GPU, a small shot)
            return False
        liquid = self.phase.to_numpy()[self.n_boundary : self._n] == LIQUID
        counts = [int(part.sum()) for part in np.array_split(liquid, int(threads))]
        mean = sum(counts) / len(counts)
        self.set_loop_order(mean > 0 and max(counts) > (1.0 + SPREAD_IMBALANCE) * mean)
        return self.spread_on

    @ti.func
    def spread_block(self, turn: ti.i32) -> ti.i32:
        """The block of dynamic particles taken at this turn: b -> b * stride mod blocks, a
        permutation of the whole blocks (a partial last block keeps its place)."""
        blocks = self._spread[0]
        b = turn
        if turn < blocks:
            b = ti.cast(ti.cast(turn, ti.i64) * self._spread[1] % blocks, ti.i32)
        return b

    @ti.func
    def spread_run(self, turn: ti.i32, run: ti.template()) -> ti.i32:
        """The run of `run` consecutive dynamic particles (0 = the first) taken at this turn of a
        loop over runs: whole blocks in `spread_block` order, runs in order inside a block (a block
        keeps its particles' cache lines, and their neighbours', together)."""
        per = SPREAD_BLOCK // run
        return self.spread_block(turn // per) * per + turn % per

    @ti.func
    def spread(self, turn: ti.i32) -> ti.i32:
        """The dynamic particle taken at this turn of a loop over [n_boundary, n)."""
        return self.n_boundary + self.spread_run(turn - self.n_boundary, 1)

    @property
    def n_dynamic(self) -> int:
        return self.n - self.n_boundary

    def field_names(self) -> list[str]:
        return [*CORE_FIELDS, *SOLVER_FIELDS, *WORK_FIELDS, *self.extra]

    # ------------------------------------------------------------ removal
    def compact(self, keep) -> int:
        """Drop the dynamic particles whose `keep` flag (an i32 field) is 0; survivors keep their
        order and ids, the arrays stay dense. Returns how many were removed."""
        _keep_order(keep, self._keep_order, self._kept, self.n_boundary, self._n)
        kept = int(self._kept[None])
        removed = self._n - self.n_boundary - kept
        if removed:
            self.apply_order(
                [getattr(self, name) for name in self.field_names()],
                self._keep_order,
                self.n_boundary,
                self.n_boundary + kept,
            )
            self.n = self.n_boundary + kept
        return removed

    def apply_order(self, fields: list, order, first: int, end: int) -> None:
        """f[k] = f[order[k]] for k in [first, end) and every field (reordering, compaction): one
        kernel of two loops for all of them, each field through a scratch field of its own (a few
        bytes per particle; a scratch shared per type would serialise the fields into two loops
        each, whose thread wakes dominate a small shot's reorder)."""
        self.layout_version += 1  # particles moved to other indices
        missing = [f for f in fields if _scratch_key(f) not in self._scratch]
        if missing:  # one SNode tree for all of them, not one each
            fb = ti.FieldsBuilder()
            for f in missing:
                x = _like(f)
                fb.dense(ti.i, f.shape).place(x)
                self._scratch[_scratch_key(f)] = x
            fb.finalize()
        _permute(tuple(fields), tuple(self._scratch[_scratch_key(f)] for f in fields), order, first, end)

    def _carried(self) -> list[str]:
        return [*CORE_FIELDS, *SOLVER_FIELDS, *self.cached]

    def load(self, arrays: dict[str, np.ndarray], n_boundary: int) -> None:
        """Fill the fields from numpy arrays (boundary particles first); solver-only fields and term
        restart state that the arrays lack start at zero, as does the free room past the count."""
        count = len(arrays["id"])
        if count > self.capacity:
            raise ValueError(f"{count} particles exceed the capacity {self.capacity}")
        missing = [name for name in CORE_FIELDS if name not in arrays]
        if missing:
            raise KeyError(f"particle arrays lack the core fields {missing}")
        self.n_boundary = n_boundary
        self.n = count  # after n_boundary: the spread order counts the dynamic particles
        empty = np.zeros(0, np.float32)
        transfer.fill([(getattr(self, name), arrays.get(name, empty)) for name in self._carried()])

    def to_numpy(self) -> dict[str, np.ndarray]:
        """Copies of the active particles in cache dtypes (one host transfer per dtype)."""
        dtypes = {**{k: v[2] for k, v in {**CORE_FIELDS, **SOLVER_FIELDS}.items()}, **self.cached}
        arrays = transfer.read([getattr(self, name) for name in dtypes], self.n)
        return {name: a.astype(dtypes[name], copy=False) for name, a in zip(dtypes, arrays)}


def _golden_stride(blocks: int) -> int:
    """The stride coprime to `blocks` nearest blocks / φ: b -> b * stride mod blocks is then a
    permutation whose every contiguous part samples the whole range about evenly (a Kronecker
    sequence): for 64 to 40,000 blocks each half of the turns takes 40-60 % of its blocks from each
    half of the range, and each quarter at least 15 % from each quarter."""
    target = blocks / ((1 + 5**0.5) / 2)
    lo, hi = math.floor(target), math.floor(target) + 1  # outward, nearest first: a coprime is a few steps away
    while lo >= 1 or hi < blocks:
        if hi >= blocks or (lo >= 1 and target - lo <= hi - target):
            stride, lo = lo, lo - 1
        else:
            stride, hi = hi, hi + 1
        if 1 <= stride < blocks and math.gcd(stride, blocks) == 1:
            return stride
    return 1


@ti.kernel
def _keep_order(keep: ti.template(), order: ti.template(), kept: ti.template(), first: ti.i32, n: ti.i32):
    ti.loop_config(serialize=True)
    for _ in range(1):
        k = 0
        for i in range(first, n):
            if keep[i] != 0:
                order[first + k] = i
                k += 1
        kept[None] = k


def _like(f):
    """An unplaced field of f's element type."""
    if getattr(f, "m", 1) > 1:
        return ti.Matrix.field(f.n, f.m, f.dtype)
    return ti.Vector.field(f.n, f.dtype) if hasattr(f, "n") else ti.field(f.dtype)


def _scratch_key(f) -> tuple:
    # the field itself and its type: an id reused by a later field of another shape is no match
    return (id(f), f.dtype, getattr(f, "n", 0), getattr(f, "m", 0), f.shape)


@ti.kernel
def _permute(fields: ti.template(), scratch: ti.template(), order: ti.template(), first: ti.i32, end: ti.i32):
    # the two top-level loops are two parallel tasks, run in order: every field is read whole
    # into its scratch before any is written back
    ti.loop_config(serialize=loops.inline)
    for k in range(first, end):
        for f in ti.static(range(len(fields))):
            scratch[f][k] = fields[f][order[k]]
    ti.loop_config(serialize=loops.inline)
    for k in range(first, end):
        for f in ti.static(range(len(fields))):
            fields[f][k] = scratch[f][k]
