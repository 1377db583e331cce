"""`tallow bench walls`: does the melt that leaves a candle's rim run down its side, or fall?

Measured on the cache of the shot as given (default shots/candle.toml), through the normal shot ->
simulate stage -> cache path. A benchmark, never a test: tests call `side_contact` on their own runs.

- A *leaver* is a liquid particle found below the rim: more than two spacings under the top of the
  shot's solid in the first frame.
- From the frame it leaves until it sets again or reaches the floor (within two spacings of the
  highest collider top under the solid), it *keeps contact* if, in every frame, a solid or collider
  particle lies within `reach` spacings (default 2) of it. A drop that free-falls loses that contact;
  melt pooled around a wick keeps it through the wick.
- `kept_share`: the leavers' mass that kept contact, over all the leavers' mass (#17 asks ≥ 0.9
  for the default candle).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from pipeline.cache import CacheReader
from pipeline.cache.schema import PHASES
from pipeline.preflight import preflight
from pipeline.shot import load_shot
from pipeline.stages import RunDirs, RunOptions, log, run_stages

LIQUID, SOLID, BOUNDARY = PHASES["liquid"], PHASES["solid"], PHASES["boundary"]
RIM_SPACINGS = 2.0  # how far under the solid's top a liquid particle has left the rim


def floor_height(shot, below: float) -> float:
    """The highest top of a box collider that lies under height `below`, else the domain's floor."""
    tops = [
        float(c.shape.max[1])
        for c in shot.spec.colliders
        if c.shape.type == "box" and float(c.shape.max[1]) <= below + 1e-9
    ]
    return max(tops, default=float(shot.spec.domain.min[1]))


def solid_base(shot) -> float:
    """The lowest base of the shot's box and cylinder objects (the domain's top when it has none)."""
    bases = [
        float(o.shape.center[1]) - float(o.shape.height) / 2 if o.shape.type == "cylinder" else float(o.shape.min[1])
        for o in shot.spec.objects
        if o.shape.type in ("cylinder", "box")
    ]
    return min(bases, default=float(shot.spec.domain.max[1]))


def side_contact(cache_dir: str | Path, floor_y: float, reach: float = 2.0) -> dict:
    """Leavers, their mass, the share of it that kept contact with a solid, frame by frame."""
    from scipy.spatial import cKDTree

    reader = CacheReader(cache_dir)
    frames = reader.frames()
    first = reader.read(frames[0], ["position", "phase", "radius"])
    dyn = first["phase"] != BOUNDARY
    spacing = 2.0 * float(np.median(first["radius"][dyn]))
    solid0 = first["position"][dyn & (first["phase"] == SOLID)]
    rim_y = float(solid0[:, 1].max()) - RIM_SPACINGS * spacing
    floor = floor_y + 2.0 * spacing
    state: dict[int, str] = {}  # id -> "running" | "kept" | "lost"
    mass: dict[int, float] = {}
    rows = []
    for f in frames:
        a = reader.read(f, ["id", "position", "phase", "mass"])
        keep = a["phase"] != BOUNDARY
        walls = a["position"][~keep].astype(np.float64)
        ids, x, phase, m = a["id"][keep], a["position"][keep].astype(np.float64), a["phase"][keep], a["mass"][keep]
        for k in np.nonzero((phase == LIQUID) & (x[:, 1] < rim_y))[0]:
            state.setdefault(int(ids[k]), "running")
            mass.setdefault(int(ids[k]), float(m[k]))
        running = np.nonzero(np.isin(ids, [i for i, s in state.items() if s == "running"]))[0]
        done = (phase[running] == SOLID) | (x[running, 1] < floor)
        solids = np.concatenate([x[phase == SOLID], walls])
        near = np.zeros(len(running), bool)
        if len(solids) and len(running):
            near = cKDTree(solids).query(x[running], distance_upper_bound=reach * spacing)[0] < np.inf
        for k, finished, touching in zip(running, done, near):
            if finished:
                state[int(ids[k])] = "kept"
            elif not touching:
                state[int(ids[k])] = "lost"
        counts = {s: sum(1 for v in state.values() if v == s) for s in ("running", "kept", "lost")}
        rows.append({"frame": f, "leavers": len(state)} | counts)
    total = sum(mass.values())
    lost = sum(mass[i] for i, s in state.items() if s == "lost")
    return {
        "spacing_m": spacing,
        "rim_y_m": rim_y,
        "floor_y_m": floor_y,
        "reach_spacings": reach,
        "leavers": len(state),
        "leaver_mass_kg": total,
        "kept_share": (total - lost) / total if total > 0 else None,
        "rows": rows,
    }


def run_cli(args) -> int:
    """`tallow bench walls [--shot SHOT] [--set K=V] [--arch A] [--out DIR]`: the run (with the
    `--set` changes), the figures, a JSON file."""
    from solver import runtime

    shot_path = Path(getattr(args, "shot", None) or Path("shots/candle.toml")).resolve()
    # a bad shot file or --set is refused here (exit 2) before anything runs
    shot = load_shot(shot_path, list(getattr(args, "set", ())))
    runtime.init(args.arch)
    preflight(shot)
    run_dir = args.out / "walls" / shot.name
    log.info("bench walls: %s -> %s", shot_path, run_dir)
    t0 = time.perf_counter()
    options = RunOptions(frames=shot.spec.shot.frames, overwrite=True, arch=args.arch)
    sim = run_stages(shot, RunDirs(run_dir), ["simulate"], options)["simulate"]
    wall_s = time.perf_counter() - t0
    figures = side_contact(RunDirs(run_dir).cache, floor_height(shot, solid_base(shot)))
    print(f"\nmelt on the walls, shot {shot.name}: {sim.get('particles')} particles, {wall_s:.1f} s")
    print(f"{'frame':>7}{'leavers':>9}{'running':>9}{'kept':>7}{'lost':>7}")
    step = max(1, len(figures["rows"]) // 12)
    for r in figures["rows"][::step] + figures["rows"][-1:]:
        print(f"{r['frame']:>7}{r['leavers']:>9}{r['running']:>9}{r['kept']:>7}{r['lost']:>7}")
    share = figures["kept_share"]
    print(
        f"\n{figures['leavers']} particles left the rim ({figures['leaver_mass_kg'] * 1e3:.3f} g); "
        + ("none" if share is None else f"{share:.1%}")
        + f" of that mass stayed within {figures['reach_spacings']:g} spacings of a solid until it set or reached the floor"
    )
    args.out.mkdir(parents=True, exist_ok=True)
    out = args.out / f"walls_{shot.name}.json"
    report = {"load_avg": os.getloadavg(), "shot": str(shot_path), "wall_s": round(wall_s, 2), "figures": figures}
    out.write_text(json.dumps(report, indent=2))
    print(f"wrote {out} (load average {os.getloadavg()[0]:.2f})")
    return 0
