"""Solver benchmarks: commands, never tests (tests do not assert wall time).

    solver.py        `tallow bench solver`: the reference dam break at the sizes of `solver.SIZES`
    peer.py          the same dam break in SPlisHSPlasH (`--peer splishsplash`; python -m pipeline.bench.peer)
    thermal_cost.py  the heat hooks' share of a substep (python -m pipeline.bench.thermal_cost SHOT)

`tallow bench render` and `tallow bench export` live beside what they time: render/bench.py and
render/export/bench.py.
"""
