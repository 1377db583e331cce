"""Cost of the thermal terms on a shipped shot (a benchmark, never a test):

    python -m pipeline.bench.thermal_cost [cost] SHOT [FRAMES [SKIP]]     e.g. shots/candle.toml

prints one JSON object: ms per substep, of which the heat hooks, and their share, by term.
(`cost` is optional: the spelling of the old `python -m pipeline.validation_heat cost SHOT`.)
"""

from __future__ import annotations

import time

from pipeline.shot import load_shot


def thermal_cost(shot_path: str, frames: int = 24, arch: str = "cpu", skip: int = 1) -> dict:
    """Wall time of the heat hooks (radiation, emission, conduction, phase change, budget) as a
    share of the whole substep, timed with device syncs around each hook on a shipped shot."""
    import taichi as ti

    from solver import runtime
    from solver.parts import Role
    from solver.simulate import Simulation

    runtime.init(arch)
    sim = Simulation(load_shot(shot_path), arch)
    heat = [t for t in sim.terms if Role.HEAT_SOURCE in t.roles or t.name == "phase_change"]
    spent = {t.name: 0.0 for t in heat}

    def timed(term, hook):
        inner = getattr(term, hook)

        def wrapper(dt):
            ti.sync()
            t0 = time.perf_counter()
            inner(dt)
            ti.sync()
            spent[term.name] += time.perf_counter() - t0

        setattr(term, hook, wrapper)

    fps = sim.shot.spec.shot.fps
    sim.advance_to(skip / fps, skip)  # compile everything first (and let the melt start)
    for t in sim.terms:
        if t in heat:
            timed(t, "begin_substep")
            timed(t, "end_substep")
    ti.sync()
    start, steps0 = time.perf_counter(), sim.substeps
    for f in range(skip + 1, skip + frames + 1):
        sim.advance_to(f / fps, f)
    ti.sync()
    total = time.perf_counter() - start
    heat = sum(spent.values())
    n = sim.substeps - steps0
    return {
        "shot": shot_path,
        "substeps": n,
        "particles": sim.state.n,
        "ms_per_substep": round(1e3 * total / n, 3),
        "heat_ms_per_substep": round(1e3 * heat / n, 3),
        "heat_share": round(heat / total, 4),
        "by_term_ms": {k: round(1e3 * v / n, 3) for k, v in spent.items()},
    }


if __name__ == "__main__":  # python -m pipeline.bench.thermal_cost shots/candle.toml [frames [skip]]
    import json
    import sys

    argv = sys.argv[1:]
    if argv[:1] == ["cost"]:
        argv = argv[1:]
    if argv:  # SHOT [FRAMES [SKIP]]
        print(
            json.dumps(
                thermal_cost(argv[0], int(argv[1]) if len(argv) > 1 else 24, skip=int(argv[2]) if len(argv) > 2 else 1),
                indent=2,
            )
        )
