"""`tallow bench solver`: the reference dam break (docs/benchmarks.md) at 28k and 101k.

Prints, per run: particles, substeps, simulated s, loop wall s (set-up and compile apart), wall s
per simulated s, particle-steps per s, mean and max compression |ρ/ρ0 − 1|⁺ at the end, front x;
and a per-phase profile of a substep, measured in place. Writes out/bench/solver.json and solver.png.
A benchmark, never a test: tests do not assert wall time.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from pipeline.errors import BadInput
from pipeline.shot import load_shot

ROOT = Path(__file__).resolve().parents[2]  # the repository: shots/ lives here
SIZES = {
    "28k": ("dambreak_28k.toml", 1.0),
    "28k-ghost": ("dambreak_28k_ghost.toml", 1.0),
    "28k-ghost-map": ("dambreak_28k_ghost_map.toml", 1.0),  # free-slip map walls (the ghost term's α = 1)
    "101k": ("dambreak_101k.toml", 0.25),
    "28k-dfsph": ("dambreak_28k_dfsph.toml", 1.0),
    "101k-dfsph": ("dambreak_101k_dfsph.toml", 0.25),
    "28k-dfsph-map": ("dambreak_28k_dfsph_map.toml", 1.0),  # the tank's walls as a map, no wall particles
    "101k-dfsph-map": ("dambreak_101k_dfsph_map.toml", 0.25),
}


def peer_cases(sizes: list[str]) -> list[str]:
    """The peer's dam breaks for these sizes: one per DFSPH case (28k, 101k), whichever walls
    tallow's run has (the peer's are its own volume maps), in the order first asked."""
    return list(dict.fromkeys(s.split("-")[0] for s in sizes if "-dfsph" in s))


def run_dambreak(size: str, arch: str, sim_time: float | None = None, shot=None) -> dict:
    """One tallow row: the size's shot, or `shot` (that shot loaded with `--set`; the peer's rows
    take no --set)."""
    from solver.simulate import Simulation

    shot_file, default_time = SIZES[size]
    shot = shot or load_shot(ROOT / "shots" / shot_file)
    t_sim = sim_time or default_time
    t0 = time.perf_counter()
    sim = Simulation(shot, arch)
    sim.advance_to(min(1e-3, t_sim), 1001)  # compile every kernel before timing
    setup = time.perf_counter() - t0
    steps0, time0 = sim.substeps, sim.time
    t1 = time.perf_counter()
    frames = max(1, round((t_sim - time0) * shot.spec.shot.fps))
    for k in range(1, frames + 1):
        sim.advance_to(time0 + (t_sim - time0) * k / frames, 1001 + k)
    loop = time.perf_counter() - t1
    steps = sim.substeps - steps0
    s = sim.state
    phase = s.phase.to_numpy()[: s.n]
    rho = s.density.to_numpy()[: s.n][phase == 1]
    x = s.position.to_numpy()[: s.n][phase == 1]
    comp = np.maximum(rho / 1000.0 - 1.0, 0.0)
    return {
        "solver": "tallow",
        "method": f"{shot.spec.solver.scheme.upper()} ({shot.spec.solver.kernel} kernel)",
        "size": size,
        "particles": s.n_dynamic,
        "boundary_particles": s.n_boundary,
        "arch": sim.arch,
        "substeps": steps,
        "simulated_s": round(sim.time - time0, 4),
        "setup_s": round(setup, 2),
        "loop_wall_s": round(loop, 2),
        "wall_s_per_simulated_s": round(loop / (sim.time - time0), 2),
        "particle_steps_per_s": round(s.n_dynamic * steps / loop),
        "mean_density_err": float(comp.mean()),
        "max_density_err": float(comp.max()),
        "front_x": float(x[:, 0].max()),
        "profile_ms": profile_substep(sim),
    }


# what a substep launches, by object: (method, label); methods an object lacks are skipped
_PROFILED = {
    "grid": [("build", "neighbour build + density"), ("reorder", "cell-order sort")],
    "scheme": [
        ("pressure", "pressure"),
        ("accelerations", "forces"),
        ("forces", "forces"),
        ("residual", "pressure solve: residual"),
        ("correct", "pressure solve: correct"),
        ("reset", "pressure solve: reset"),
        ("integrate_velocity", "integrate"),
        ("integrate_position", "integrate"),
        ("_measure", "measure"),
    ],
    "term": [
        ("begin_substep", "{} (begin)"),
        ("after_density", "{} (after density)"),
        ("after_velocity", "{} (after velocity)"),
        ("end_substep", "{} (end)"),
    ],
}


def profile_substep(sim, sim_time: float = 0.01) -> dict:
    """Milliseconds per substep by phase, measured in place over the real substeps of `sim_time`
    more seconds of the run (every phase synchronised; caches as the run leaves them, which an
    isolated repeat of one kernel would not). For a DFSPH scheme the build includes the factor α;
    `other` is what the Python loop adds between the phases."""
    import taichi as ti

    totals: dict[str, float] = {}
    wrapped = []

    def wrap(obj, name: str, label: str) -> None:
        method = getattr(obj, name, None)
        if method is None or name in vars(obj):
            return

        def timed(*a, **k):
            ti.sync()
            t0 = time.perf_counter()
            out = method(*a, **k)
            ti.sync()
            totals[label] = totals.get(label, 0.0) + time.perf_counter() - t0
            return out

        setattr(obj, name, timed)
        wrapped.append((obj, name))

    for name, label in _PROFILED["grid"]:
        wrap(sim.grid, name, label)
    for name, label in _PROFILED["scheme"]:
        wrap(sim.scheme, name, label)
    for t in sim.terms:
        for name, label in _PROFILED["term"]:
            if t.has(name):
                wrap(t, name, label.format(t.name))
    try:
        steps0 = sim.substeps
        ti.sync()
        t0 = time.perf_counter()
        sim.advance_to(sim.time + sim_time, 9999)
        ti.sync()
        wall = time.perf_counter() - t0
        steps = max(sim.substeps - steps0, 1)
    finally:
        for obj, name in wrapped:
            delattr(obj, name)
    out = {label: round(v / steps * 1e3, 3) for label, v in sorted(totals.items(), key=lambda kv: -kv[1])}
    out["other"] = round(max(wall / steps * 1e3 - sum(out.values()), 0.0), 3)
    return out


def run_cli(args) -> int:
    from solver import runtime

    sizes = [s.strip() for s in args.sizes.split(",") if s.strip()]
    bad = [s for s in sizes if s not in SIZES]
    if bad:
        raise BadInput(f"bench solver --sizes: expected some of {list(SIZES)}, got {bad}")
    peers = peer_cases(sizes) if args.peer == "splishsplash" else []
    if args.peer != "none" and not peers:
        raise BadInput(
            f"bench solver --peer {args.peer}: the peer runs the DFSPH dam breaks; --sizes {args.sizes} has "
            f"none of {[s for s in SIZES if '-dfsph' in s]}"
        )
    shots = {size: load_shot(ROOT / "shots" / SIZES[size][0], args.set) for size in sizes}  # a bad --set stops here
    runtime.init(args.arch)
    sim_time = float(os.environ["TALLOW_BENCH_TIME"]) if os.environ.get("TALLOW_BENCH_TIME") else None
    rows = []
    for size in sizes:  # each row printed as soon as it is measured
        rows.append(run_dambreak(size, args.arch, sim_time, shots[size]))
        print(json.dumps({k: v for k, v in rows[-1].items() if k != "profile_ms"}), flush=True)
    if args.peer == "splishsplash":
        try:
            from .peer import run_splishsplash
        except ImportError:
            raise BadInput("bench --peer splishsplash: the peer runner is not in this build") from None
        rows += [run_splishsplash(case, sim_time or SIZES[f"{case}-dfsph"][1]) for case in peers]
    cols = [
        "solver",
        "method",
        "size",
        "particles",
        "substeps",
        "simulated_s",
        "loop_wall_s",
        "wall_s_per_simulated_s",
        "particle_steps_per_s",
        "mean_density_err",
        "max_density_err",
        "front_x",
    ]
    print(" | ".join(cols))
    for r in rows:
        print(" | ".join(_fmt(r.get(c)) for c in cols))
    for r in rows:
        if "profile_ms" in r:
            total = sum(r["profile_ms"].values())
            print(f"\nprofile per substep (in place), {r['size']} ({total:.2f} ms):")
            for k, v in r["profile_ms"].items():
                print(f"  {k:30s} {v:8.3f} ms  {100 * v / total:5.1f} %")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "solver.json").write_text(json.dumps({"load_avg": os.getloadavg(), "rows": rows}, indent=2))
    _plot(rows, args.out / "solver.png")
    print(f"\nwrote {args.out / 'solver.json'} and {args.out / 'solver.png'} (load average {os.getloadavg()[0]:.2f})")
    return 0


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _plot(rows, path: Path) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(7, 3.5))
    labels = [f"{r['solver']} {r['size']}\n{r['method'][:22]}" for r in rows]
    ax.bar(labels, [r["particle_steps_per_s"] / 1e6 for r in rows], color="#c98a3a")
    ax.set_ylabel("M particle-steps / s")
    ax.set_title("dam break, 2-core CPU")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
