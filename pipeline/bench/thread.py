"""`tallow bench thread`: how long a viscous thread stays whole, with and without adaptive splitting.

Seed §3.4 and fig. 30: a viscous drop runs off an edge; at the base resolution the thread between
the ledge and the falling drop thins to one particle, necks and breaks into beads, where particle
splitting (seed eqs. 26-27) keeps it whole. The measurement is the *chain length*: the liquid
particles joined into connected components (two particles touch when their distance is below the
larger of their kernel supports), and the longest extent of any one component along gravity. A
whole thread reaches from the ledge to the drop at its end; a broken one leaves pieces no longer
than a bead.

The benchmark runs the thread shot as given (with its `[terms.splitting]`) and a copy with that
table removed, each through the normal shot -> simulate stage -> cache path, and compares the chain
length of the two caches frame by frame. A benchmark, never a test: tests check the metric only.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from pipeline.cache import CacheReader
from pipeline.cache.schema import PHASES
from pipeline.preflight import preflight
from pipeline.shot import load_shot
from pipeline.shot.model import SolverSection
from pipeline.stages import RunDirs, RunOptions, log, run_stages

from .shot_copy import overrides_without, without_terms

ROOT = Path(__file__).resolve().parents[2]  # the repository: shots/ lives here
SHOT = ROOT / "shots" / "thread.toml"
SPLIT_TERM = "splitting"  # the term whose table the comparison run leaves out
NO_SPLIT = "nosplit"  # the run folder (and file-name tag) of the run without it
# The time (s) of the summary's chain ratio. In shots/thread.toml the base-resolution thread has
# broken by then (its first break is at about 0.65 s) and the drop it shed has reached the floor,
# so a thread that stayed whole reaches from the ledge to the floor and one that broke is only
# the drip left hanging at the edge. Another --shot may want another time: every frame's ratio is
# in the table and in thread.json.
COMPARE_TIME_S = 0.75
TABLE_EVERY_FRAMES = 2  # frames between the printed table's rows (thread.json has every frame)
MM_PER_M = 1e3

LIQUID = PHASES["liquid"]
BOUNDARY = PHASES["boundary"]


def liquid_components(position: np.ndarray, h: np.ndarray, phase: np.ndarray) -> tuple[np.ndarray, int]:
    """Connected components of the liquid particles: (label per liquid particle, component count).

    Two liquid particles are joined when |x_i - x_j| < max(h_i, h_j): each lies inside the other's
    kernel support or the larger one's, so they interact in the solver. Solids and boundary
    particles are left out (a thread is liquid; the ledge would join everything it touches)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    liquid = np.asarray(phase) == LIQUID
    x = np.asarray(position, dtype=np.float64)[liquid]
    support = np.asarray(h, dtype=np.float64)[liquid]
    n = len(x)
    if n == 0:
        return np.zeros(0, dtype=np.int64), 0
    # every candidate pair within the largest support, then each pair against its own larger support
    pairs = cKDTree(x).query_pairs(r=float(support.max()), output_type="ndarray")
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        dist = np.linalg.norm(x[i] - x[j], axis=1)
        keep = dist < np.maximum(support[i], support[j])
        i, j = i[keep], j[keep]
    else:
        i = j = np.zeros(0, dtype=np.int64)
    graph = coo_matrix((np.ones(len(i), dtype=np.int8), (i, j)), shape=(n, n))
    count, labels = connected_components(graph, directed=False)
    return labels.astype(np.int64), int(count)


def chain_length(position: np.ndarray, h: np.ndarray, phase: np.ndarray, gravity) -> float:
    """The longest extent along gravity of one connected piece of liquid (m); 0 without liquid.

    Components as in `liquid_components`; each one's extent is max - min of its particles'
    positions projected on the gravity direction. A thread hanging from the ledge to its drop
    counts whole; once it breaks, only its longest piece counts."""
    g = np.asarray(gravity, dtype=np.float64)
    norm = float(np.linalg.norm(g))
    if norm == 0.0:
        raise ValueError("chain_length: gravity is zero, so there is no direction to measure along")
    labels, count = liquid_components(position, h, phase)
    if count == 0:
        return 0.0
    liquid = np.asarray(phase) == LIQUID
    along = np.asarray(position, dtype=np.float64)[liquid] @ (g / norm)
    top = np.full(count, np.inf)
    bottom = np.full(count, -np.inf)
    np.minimum.at(top, labels, along)
    np.maximum.at(bottom, labels, along)
    return float((bottom - top).max())


def cache_rows(cache_dir: str | Path, gravity=None) -> list[dict]:
    """One row per frame of a cache: time (s), dynamic particles (all but boundary), liquid
    particles, liquid components, chain length (m), and the highest split level present.

    `gravity` defaults to the run's own (the manifest's solver settings; the shot schema's default
    for a cache that does not record it)."""
    reader = CacheReader(cache_dir)
    if gravity is None:
        recorded = reader.manifest.solver.get("solver")  # Simulation.solver_settings: the [solver] section
        gravity = recorded.get("gravity") if isinstance(recorded, dict) else None
        if gravity is None:
            gravity = SolverSection().gravity
    rows = []
    for frame in reader.frames():
        with reader.frame(frame) as f:
            a = f.arrays(["position", "h", "phase", "split_level"])
            t = float(f.meta.get("time", (frame - reader.manifest.frame_start) / reader.manifest.fps))
        dynamic = a["phase"] != BOUNDARY
        _, components = liquid_components(a["position"], a["h"], a["phase"])
        rows.append(
            {
                "frame": frame,
                "time": t,
                "dynamic": int(dynamic.sum()),
                "liquid": int((a["phase"] == LIQUID).sum()),
                "components": components,
                "chain_length": chain_length(a["position"], a["h"], a["phase"], gravity),
                "max_split_level": int(a["split_level"][dynamic].max()) if dynamic.any() else 0,
            }
        )
    return rows


# ---------------------------------------------------------------- the variant without splitting
def without_splitting(shot_path: Path, folder: Path) -> Path:
    """A copy of the shot without its `[terms.splitting]` table, written to `folder`: the same
    shot at the base resolution."""
    return without_terms(shot_path, folder, (SPLIT_TERM,), NO_SPLIT, "bench thread")


def has_splitting(shot_path: Path) -> bool:
    """Whether the shot file has a `[terms.splitting]` table (read as TOML, before validation)."""
    return SPLIT_TERM in tomllib.loads(Path(shot_path).read_text()).get("terms", {})


# ---------------------------------------------------------------- the benchmark
def run_variant(shot_path: Path, run_dir: Path, label: str, arch: str, overrides=()) -> dict:
    """Simulate one variant (the shot with `overrides`, `--set`) into `run_dir` through the normal
    stage path and measure its cache.

    Wall times: the simulate stage's (set-up and Taichi compilation included), its frame loop's,
    and the steady part of the loop (from the end of the first frame, when every kernel has been
    compiled, to the end of the last)."""
    shot = load_shot(shot_path, overrides)
    preflight(shot)  # the set-up rules `tallow run` applies
    frame_done: list[float] = []
    options = RunOptions(
        frames=shot.spec.shot.frames,
        overwrite=True,
        arch=arch,
        progress=lambda stage, done, total, detail="": frame_done.append(time.perf_counter()),
    )
    log.info("bench thread: %s, %s -> %s", label, shot_path, run_dir)
    sim = run_stages(shot, RunDirs(run_dir), ["simulate"], options)["simulate"]
    rows = cache_rows(RunDirs(run_dir).cache)
    return {
        "variant": label,
        "shot": str(shot_path),
        "terms": shot.spec.terms.enabled(),
        "cache": str(RunDirs(run_dir).cache),
        "particles_start": rows[0]["dynamic"],
        "particles_end": rows[-1]["dynamic"],
        "boundary_particles": sim.get("boundary_particles"),
        "substeps": sim.get("substeps"),
        "simulate_wall_s": sim["wall_s"],
        "loop_wall_s": sim["loop_wall_s"],
        "steady_wall_s": round(frame_done[-1] - frame_done[0], 3) if len(frame_done) > 1 else None,
        "first_break_s": next((r["time"] for r in rows if r["components"] > 1), None),
        "rows": rows,
    }


def _ratio(a: float | None, b: float | None) -> float | None:
    return a / b if a is not None and b else None


def compare(split: dict, base: dict, at: float = COMPARE_TIME_S) -> dict:
    """Frame-by-frame chain-length ratio (split / no split) and the figures of the summary."""
    by_frame = {r["frame"]: r for r in base["rows"]}
    ratios = [
        {
            "frame": r["frame"],
            "time": r["time"],
            "ratio": _ratio(r["chain_length"], by_frame[r["frame"]]["chain_length"]),
        }
        for r in split["rows"]
        if r["frame"] in by_frame
    ]
    nearest = min(ratios, key=lambda r: abs(r["time"] - at)) if ratios else None
    return {
        "compare_time_s": at,
        "compare_frame": nearest and nearest["frame"],
        "chain_ratio_at_compare": nearest and nearest["ratio"],
        "ratios": ratios,
        "loop_wall_ratio": _ratio(split["loop_wall_s"], base["loop_wall_s"]),
        "steady_wall_ratio": _ratio(split["steady_wall_s"], base["steady_wall_s"]),
        "particle_ratio_end": _ratio(split["particles_end"], base["particles_end"]),
    }


def run_cli(args) -> int:
    """`tallow bench thread [--shot SHOT] [--set K=V] [--arch A] [--out DIR]`: both runs (each with
    the `--set` changes), the table, the files."""
    from solver import runtime

    shot_path = Path(getattr(args, "shot", None) or SHOT).resolve()
    overrides = list(getattr(args, "set", ()))
    load_shot(shot_path, overrides)  # a bad shot file or --set is refused here (exit 2) before anything runs
    runtime.init(args.arch)
    runs = args.out / "thread"
    variants = []
    if has_splitting(shot_path):
        variants.append(run_variant(shot_path, runs / "split", "with splitting", args.arch, overrides))
        with tempfile.TemporaryDirectory(prefix="tallow-bench-thread-") as tmp:
            copy = without_splitting(shot_path, Path(tmp))
            rest = overrides_without(overrides, (SPLIT_TERM,))
            base = run_variant(copy, runs / NO_SPLIT, "without splitting", args.arch, rest)
        base["shot"] = f"{shot_path} without [terms.{SPLIT_TERM}]"  # the copy was temporary
        variants.append(base)
    else:
        print(f"{shot_path} has no [terms.{SPLIT_TERM}]: one run at the base resolution, nothing to compare")
        variants.append(run_variant(shot_path, runs / NO_SPLIT, "as given (no splitting)", args.arch, overrides))
    comparison = compare(*variants) if len(variants) == 2 else None
    _print_table(variants, comparison)
    _print_summary(variants, comparison)
    args.out.mkdir(parents=True, exist_ok=True)
    report = {"load_avg": os.getloadavg(), "shot": str(shot_path), "variants": variants, "comparison": comparison}
    (args.out / "thread.json").write_text(json.dumps(report, indent=2))
    wrote = [args.out / "thread.json"]
    if _plot(variants, args.out / "thread.png"):
        wrote.append(args.out / "thread.png")
    else:
        print("matplotlib is not installed: thread.png not written")
    print(f"\nwrote {' and '.join(map(str, wrote))} (load average {os.getloadavg()[0]:.2f})")
    return 0


def _sampled(variants: list[dict]) -> list[int]:
    """Frames of the printed table: every TABLE_EVERY_FRAMES-th, the last, the comparison frame,
    and for each variant the frame of its longest chain and the frame of its first break."""
    rows = variants[0]["rows"]
    if not rows:
        return []
    keep = {r["frame"] for r in rows[::TABLE_EVERY_FRAMES]} | {rows[-1]["frame"]}
    keep.add(min(rows, key=lambda r: abs(r["time"] - COMPARE_TIME_S))["frame"])
    for v in variants:
        keep.add(max(v["rows"], key=lambda r: r["chain_length"])["frame"])
        keep |= {next((r["frame"] for r in v["rows"] if r["components"] > 1), rows[0]["frame"])}
    return sorted(keep)


def _mm(v: float | None) -> str:
    return "-" if v is None else f"{v * MM_PER_M:.1f}"


def _x(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def _print_table(variants: list[dict], comparison: dict | None) -> None:
    """One row per sampled frame (`_sampled`): frame, time, then particles, liquid pieces and chain
    length (mm) of each variant, and with two variants their chain ratio (frames matched by number)."""
    tags = ["split", NO_SPLIT] if comparison else [NO_SPLIT]
    cols = ["frame", "time_s"] + [f"{t}_{c}" for t in tags for c in ("particles", "pieces", "chain_mm")]
    if comparison:
        cols.append("chain_ratio")
    print(" | ".join(cols))
    by_frame = [{r["frame"]: r for r in v["rows"]} for v in variants]
    ratio = {r["frame"]: r["ratio"] for r in comparison["ratios"]} if comparison else {}
    for frame in _sampled(variants):
        cells = [str(frame), f"{next(f[frame]['time'] for f in by_frame if frame in f):.3f}"]
        for frames in by_frame:
            r = frames.get(frame)
            cells += ["-"] * 3 if r is None else [str(r["dynamic"]), str(r["components"]), _mm(r["chain_length"])]
        if comparison:
            cells.append(_x(ratio.get(frame)))
        print(" | ".join(cells))


def _print_summary(variants: list[dict], comparison: dict | None) -> None:
    print()
    for v in variants:
        brk = "never" if v["first_break_s"] is None else f"{v['first_break_s']:.3f} s"
        print(
            f"{v['variant']}: particles {v['particles_start']} -> {v['particles_end']}, {v['substeps']} substeps, "
            f"simulate {v['simulate_wall_s']:.1f} s (loop {v['loop_wall_s']:.1f} s, steady {_x(v['steady_wall_s'])} s), "
            f"longest chain {max(r['chain_length'] for r in v['rows']) * MM_PER_M:.1f} mm, first break {brk}"
        )
    if comparison:
        print(
            f"chain ratio (split / no split) at t = {COMPARE_TIME_S:g} s (frame {comparison['compare_frame']}): "
            f"{_x(comparison['chain_ratio_at_compare'])}"
        )
        # the steady wall is the fair figure: each run compiles its kernels in its first frame,
        # and the second run in a process may compile what the first found in the offline cache
        print(
            f"cost of splitting: steady wall x{_x(comparison['steady_wall_ratio'])} (first frame's compilation "
            f"left out; whole loop x{_x(comparison['loop_wall_ratio'])}), particles at the end "
            f"x{_x(comparison['particle_ratio_end'])}"
        )


def _plot(variants: list[dict], path: Path) -> bool:
    """thread.png: chain length and liquid pieces against time for each variant; False without matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True, height_ratios=(2, 1))
    for v in variants:
        t = [r["time"] for r in v["rows"]]
        top.plot(t, [r["chain_length"] * MM_PER_M for r in v["rows"]], label=v["variant"])
        bottom.step(t, [r["components"] for r in v["rows"]], where="post", label=v["variant"])
    for ax in (top, bottom):
        ax.axvline(COMPARE_TIME_S, color="0.6", linestyle=":", linewidth=1)
    top.set_ylim(bottom=0.0)
    top.set_ylabel("chain length (mm)")
    top.set_title("viscous thread off a ledge: longest liquid piece along gravity")
    top.legend()
    bottom.set_ylabel("liquid pieces")
    bottom.set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True
