"""Where the solver's particle loops run: inline on the launching thread, or on Taichi's thread pool.

Taichi's CPU backend runs a kernel's outermost loop on its thread pool: the launching thread wakes
the workers and sleeps until the last has finished, two condition-variable hand-offs that cost
50-80 µs a loop on these 2-core machines whatever the loop's length (`tallow bench loops`: a
per-particle loop over 2,000 particles takes 63 µs on the pool and 13 µs inline). A substep of a
2,000-particle shot runs 20-100 such loops, so most of it was hand-offs.
`ti.loop_config(serialize=loops.inline)` before each outermost particle loop makes the choice
when the kernel compiles (the offline cache keys on it); a serialised loop runs in the launching
thread with no hand-off, and consecutive ones fuse into one task.

The choice is made once per simulation, before its kernels compile (`choose`): `[solver] loops`
"inline", "pool", or "auto" (inline on a CPU below INLINE_BELOW particles, the pool on a GPU
always), from the seeded particle count (a resumed run makes the same choice). Each choice is
deterministic. The two agree bit for bit where no sum is reduced over the pool's threads (the
neighbour sums run in list order whatever the split) or where such a sum is only compared against a
tolerance (DFSPH's mean residual): tests/unit/test_simulate.py. They differ in the last bits where
it feeds the state: the implicit viscosity's conjugate-gradient dot products, summed in one order
inline and per thread on the pool. A process that builds several simulations compiles a
module-level kernel (the state's permutation, the transfers: copies) once per Taichi program, so
those keep the first simulation's choice until `runtime.reset`; the solver's classes compile per
instance.

Map building (`collider_map`, `wall_map`) stays on the pool: it runs once, over large grids.
"""

from __future__ import annotations

# seeded particles (dynamic + boundary) below which "auto" runs inline on a CPU. On 2 cores inline
# was 1.3-2.4x faster on every shot up to 10,000, the pool up to 1.7x at 31,250 and 1.7-2.2x at
# 105,450 (docs/benchmarks.md, "The loops benchmark"); more cores move the crossing down
INLINE_BELOW = 20_000

inline = False  # this simulation's choice, read as a constant when a kernel compiles


def choose(mode: str, arch: str, particles: int) -> bool:
    """Set this simulation's choice from `[solver] loops` before its kernels compile; returns it."""
    global inline
    cpu = arch in ("x64", "arm64")
    if mode == "auto":
        inline = cpu and particles < INLINE_BELOW
    else:
        inline = mode == "inline" and cpu  # a GPU loop serialised would run on one GPU thread
    return inline
