"""Where the solver's particle loops run: inline on the launching thread, or on Taichi's thread pool.

Taichi's CPU backend runs a kernel's outermost loop on its thread pool: the launching thread wakes
the workers and sleeps until the last has finished, two condition-variable hand-offs that cost
about 70 µs a loop on these 2-core machines whatever the loop's length (a loop over 100 particles:
94 µs on the pool, 19 µs inline; over 2,000 with 30 neighbours each: 286 against 179 µs). A
substep of a 2,000-particle shot runs 20-100 such loops, so most of it was hand-offs.
`ti.loop_config(serialize=loops.inline)` before each outermost particle loop makes the choice
when the kernel compiles (the offline cache keys on it); a serialised loop runs in the launching
thread with no hand-off, and consecutive ones fuse into one task.

The choice is made once per simulation, before its kernels compile (`choose`): `[solver] loops`
"inline", "pool", or "auto" (inline on a CPU below INLINE_BELOW particles, the pool on a GPU
always). Both give the same caches (tests/unit/test_simulate.py): the neighbour sums run in list
order, whatever the split, and the sums a split does reorder (DFSPH's residuals) are f64 means
compared against a tolerance. A process that builds several
simulations compiles a module-level kernel once per Taichi program, so those keep the first
simulation's choice until `runtime.reset`; the solver's classes compile per instance.

Map building (`collider_map`, `wall_map`) stays on the pool: it runs once, over large grids.
"""

from __future__ import annotations

# dynamic + boundary particles below which "auto" runs inline on a CPU: on 2 cores the pool did
# not win at any shipped size (docs/benchmarks.md, "Inline loops"); more cores move the point down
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
