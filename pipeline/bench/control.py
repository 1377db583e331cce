"""`tallow bench control`: what flow control does to a shot (seed §3.5, figs. 32-34), measured on
the caches of the shot as given and of a copy without its control terms.

The melt: particles of the shot's objects that are liquid in a frame, or that have moved more than
one particle spacing (2 radii) from where they were in the first frame (melt that has run and set
again is melt too; a solid that only warmed is not).

- Path control: the melt's mass-weighted mean distance to the path (the nearest of the paths'
  polylines, the nodes the controlled run used), averaged over the frames of the last half of the
  shot. `path_ratio` = uncontrolled over controlled: how many times closer the path keeps the melt.
- Shape control: the share of the melt's mass inside a closed contour's region (seen along the
  contour's mean surface normal) in the last frame.
- First melt: in the first frame that holds liquid, the largest distance of its liquid particles
  from the first path's first node (with fig. 17's heat modulation it is where melting begins).

Both runs go through the normal shot -> simulate stage -> cache path. A benchmark, never a test:
tests call the metric functions on their own reduced runs.
"""

from __future__ import annotations

import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from pipeline.cache import CacheReader
from pipeline.cache.schema import PHASES
from pipeline.preflight import preflight
from pipeline.shot import load_shot
from pipeline.stages import RunDirs, RunOptions, log, run_stages

from .shot_copy import overrides_without, without_terms

CONTROL_TERMS = ("path_control", "shape_control")
UNCONTROLLED = "nocontrol"
MM_PER_M = 1e3
LIQUID, BOUNDARY = PHASES["liquid"], PHASES["boundary"]


# ---------------------------------------------------------------- geometry (numpy, from the cache's nodes)
def distance_to_polyline(nodes: np.ndarray, pts: np.ndarray, closed: bool = False) -> np.ndarray:
    """Each point's distance to the polyline through `nodes` (m)."""
    nodes = np.asarray(nodes, float)
    a = nodes if closed else nodes[:-1]
    b = np.roll(nodes, -1, axis=0) if closed else nodes[1:]
    best = np.full(len(pts), np.inf)
    for p0, p1 in zip(a, b):
        seg = p1 - p0
        t = np.clip(((pts - p0) @ seg) / max(float(seg @ seg), 1e-18), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(pts - (p0 + t[:, None] * seg), axis=1))
    return best


def inside_region(nodes: np.ndarray, normal: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Whether each point lies inside the closed polygon `nodes`, seen along `normal` (even-odd rule
    on both projected onto the plane across it)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    poly = np.stack([nodes @ u, nodes @ w], axis=1)
    q = np.stack([pts @ u, pts @ w], axis=1)
    inside = np.zeros(len(q), bool)
    for (ax, ay), (bx, by) in zip(poly, np.roll(poly, -1, axis=0)):
        if ay == by:
            continue
        crosses = (ay > q[:, 1]) != (by > q[:, 1])
        x_at = ax + (q[:, 1] - ay) * (bx - ax) / (by - ay)
        inside ^= crosses & (q[:, 0] < x_at)
    return inside


def contour_normal(nodes: np.ndarray) -> np.ndarray:
    """The unit normal of a closed contour's best-fit plane, pointing to +Y's side (a contour drawn on
    a floor or plate: up)."""
    c = np.asarray(nodes, float) - np.mean(nodes, axis=0)
    n = np.linalg.svd(c, full_matrices=False)[2][-1]
    return n if n[1] >= 0 else -n


# ---------------------------------------------------------------- the melt, frame by frame
def melt_frames(cache_dir: str | Path):
    """(frame, time, positions, masses, phase) of the melt in every frame of the cache."""
    reader = CacheReader(cache_dir)
    frames = reader.frames()
    first = reader.read(frames[0], ["id", "position", "phase", "radius"])
    rest = dict(zip(first["id"].tolist(), first["position"]))
    spacing = 2.0 * float(np.median(first["radius"][first["phase"] != BOUNDARY]))
    fps = reader.manifest.fps
    for f in frames:
        a = reader.read(f, ["id", "position", "mass", "phase"])
        dyn = a["phase"] != BOUNDARY
        ids, x = a["id"][dyn], a["position"][dyn].astype(np.float64)
        x0 = np.array([rest.get(int(i), p) for i, p in zip(ids.tolist(), x)])  # a split child: its own start
        moved = np.linalg.norm(x - x0, axis=1) > spacing
        melt = (a["phase"][dyn] == LIQUID) | moved
        yield f, (f - frames[0]) / fps, x[melt], a["mass"][dyn][melt].astype(np.float64), a["phase"][dyn][melt]


def path_distance_rows(cache_dir: str | Path, paths: list[dict]) -> list[dict]:
    """Per frame: melt mass (kg) and its mass-weighted mean distance (m) to the nearest path."""
    rows = []
    for f, t, x, m, _ in melt_frames(cache_dir):
        d = None
        if len(x) and m.sum() > 0:
            dist = np.min([distance_to_polyline(np.asarray(p["points"]), x, p["closed"]) for p in paths], axis=0)
            d = float((m * dist).sum() / m.sum())
        rows.append({"frame": f, "time": t, "melt_kg": float(m.sum()), "mean_distance_m": d})
    return rows


def last_half_mean(rows: list[dict], key: str) -> float | None:
    """The mean of `key` over the rows of the last half of the shot that have it."""
    half = rows[len(rows) // 2 :]
    values = [r[key] for r in half if r[key] is not None]
    return float(np.mean(values)) if values else None


def contour_share(cache_dir: str | Path, contour: dict) -> dict:
    """The share of the melt's mass inside the contour's region in the last frame."""
    nodes = np.asarray(contour["points"], float)
    *_, (f, t, x, m, _) = melt_frames(cache_dir)
    inside = inside_region(nodes, contour_normal(nodes), x) if len(x) else np.zeros(0, bool)
    total = float(m.sum())
    return {"frame": f, "melt_kg": total, "inside_share": float(m[inside].sum() / total) if total > 0 else None}


def first_melt(cache_dir: str | Path, origin) -> dict | None:
    """The first frame holding liquid: its time and its liquid particles' largest distance to `origin`."""
    for f, t, x, _, phase in melt_frames(cache_dir):
        liquid = x[phase == LIQUID]
        if len(liquid):
            d = np.linalg.norm(liquid - np.asarray(origin, float), axis=1)
            return {"frame": f, "time": t, "count": int(len(liquid)), "max_distance_m": float(d.max())}
    return None


def controls_of(cache_dir: str | Path) -> list[dict]:
    return list(CacheReader(cache_dir).manifest.controls)


def measure(controlled: str | Path, uncontrolled: str | Path) -> dict:
    """Every figure of the comparison of two caches of one shot, with and without its controls."""
    curves = controls_of(controlled)
    paths = [c for c in curves if c["kind"] == "path"]
    contours = [c for c in curves if c["kind"] == "contour" and c["closed"]]
    out: dict = {"paths": [p["name"] for p in paths], "contours": [c["name"] for c in contours]}
    if paths:
        rows = {
            k: path_distance_rows(d, paths) for k, d in (("controlled", controlled), ("uncontrolled", uncontrolled))
        }
        with_path, without = (last_half_mean(rows[k], "mean_distance_m") for k in ("controlled", "uncontrolled"))
        out["path"] = {
            "rows": rows,
            "controlled_mean_distance_m": with_path,
            "uncontrolled_mean_distance_m": without,
            "path_ratio": without / with_path if with_path and without is not None else None,
            "influence_m": paths[0]["ranges"].get("influence"),
            "first_melt": {
                "controlled": first_melt(controlled, paths[0]["points"][0]),
                "uncontrolled": first_melt(uncontrolled, paths[0]["points"][0]),
            },
        }
    if contours:
        out["shape"] = {
            c["name"]: {"controlled": contour_share(controlled, c), "uncontrolled": contour_share(uncontrolled, c)}
            for c in contours
        }
    return out


# ---------------------------------------------------------------- the benchmark
def without_controls(shot_path: Path, folder: Path) -> Path:
    return without_terms(shot_path, folder, CONTROL_TERMS, UNCONTROLLED, "bench control")


def run_variant(shot_path: Path, run_dir: Path, label: str, arch: str, overrides=()) -> dict:
    """Simulate one variant (the shot with `overrides`, `--set`) into `run_dir`."""
    shot = load_shot(shot_path, overrides)
    preflight(shot)
    options = RunOptions(frames=shot.spec.shot.frames, overwrite=True, arch=arch)
    log.info("bench control: %s, %s -> %s", label, shot_path, run_dir)
    t0 = time.perf_counter()
    sim = run_stages(shot, RunDirs(run_dir), ["simulate"], options)["simulate"]
    return {
        "variant": label,
        "terms": shot.spec.terms.enabled(),
        "cache": str(RunDirs(run_dir).cache),
        "particles": sim.get("particles"),
        "substeps": sim.get("substeps"),
        "wall_s": round(time.perf_counter() - t0, 2),
    }


def run_cli(args) -> int:
    """`tallow bench control [--shot SHOT] [--set K=V] [--arch A] [--out DIR]`: both runs (each with
    the `--set` changes that apply to it), the figures, the files."""
    from solver import runtime

    shot_path = Path(getattr(args, "shot", None) or Path("shots/candle_path.toml")).resolve()
    overrides = list(getattr(args, "set", ()))
    shot = load_shot(shot_path, overrides)  # a bad shot file or --set is refused here (exit 2) before anything runs
    runtime.init(args.arch)
    if not any(getattr(shot.spec.terms, t) is not None for t in CONTROL_TERMS):
        print(f"{shot_path} has no [terms.path_control] or [terms.shape_control]: nothing to compare")
        return 2
    runs = args.out / "control" / shot.name
    variants = [run_variant(shot_path, runs / "controlled", "with control", args.arch, overrides)]
    with tempfile.TemporaryDirectory(prefix="tallow-bench-control-") as tmp:
        copy, rest = without_controls(shot_path, Path(tmp)), overrides_without(overrides, CONTROL_TERMS)
        variants.append(run_variant(copy, runs / UNCONTROLLED, "without control", args.arch, rest))
    figures = measure(variants[0]["cache"], variants[1]["cache"])
    _print(shot.name, variants, figures)
    args.out.mkdir(parents=True, exist_ok=True)
    report = {"load_avg": os.getloadavg(), "shot": str(shot_path), "variants": variants, "figures": figures}
    out = args.out / f"control_{shot.name}.json"
    out.write_text(json.dumps(report, indent=2))
    wrote = [out]
    if "path" in figures and _plot(figures, args.out / f"control_{shot.name}.png"):
        wrote.append(args.out / f"control_{shot.name}.png")
    print(f"\nwrote {' and '.join(map(str, wrote))} (load average {os.getloadavg()[0]:.2f})")
    return 0


def _mm(v) -> str:
    return "-" if v is None else f"{v * MM_PER_M:.2f}"


def _print(name: str, variants: list[dict], figures: dict) -> None:
    print(f"\nflow control, shot {name}")
    print(f"{'variant':<18}{'particles':>10}{'substeps':>10}{'wall s':>9}")
    for v in variants:
        print(f"{v['variant']:<18}{v['particles']:>10}{v['substeps']:>10}{v['wall_s']:>9.1f}")
    if "path" in figures:
        p = figures["path"]
        rows_c, rows_u = p["rows"]["controlled"], p["rows"]["uncontrolled"]
        print(f"\n{'time s':>8}{'melt g (path)':>15}{'dist mm':>9}{'melt g (none)':>15}{'dist mm':>9}")
        step = max(1, len(rows_c) // 12)
        for rc, ru in list(zip(rows_c, rows_u))[::step]:
            print(
                f"{rc['time']:>8.3f}{rc['melt_kg'] * 1e3:>15.3f}{_mm(rc['mean_distance_m']):>9}"
                f"{ru['melt_kg'] * 1e3:>15.3f}{_mm(ru['mean_distance_m']):>9}"
            )
        ratio = p["path_ratio"]
        print(
            f"\nmelt's mean distance to the path over the last half: {_mm(p['controlled_mean_distance_m'])} mm with "
            f"the path, {_mm(p['uncontrolled_mean_distance_m'])} mm without: "
            + ("-" if ratio is None else f"{ratio:.2f}x closer")
        )
        for k, fm in p["first_melt"].items():
            if fm is not None:
                print(
                    f"first melt ({k}): frame {fm['frame']}, {fm['count']} particles, at most "
                    f"{_mm(fm['max_distance_m'])} mm from the path's start (R = {_mm(p['influence_m'])} mm)"
                )
    for cname, c in figures.get("shape", {}).items():
        sc, su = c["controlled"]["inside_share"], c["uncontrolled"]["inside_share"]
        print(
            f"\ncontour {cname}: melt inside the region at the end: "
            f"{'-' if sc is None else f'{100 * sc:.1f} %'} with control, {'-' if su is None else f'{100 * su:.1f} %'} "
            f"without ({c['controlled']['melt_kg'] * 1e3:.3f} g and {c['uncontrolled']['melt_kg'] * 1e3:.3f} g of melt)"
        )


def _plot(figures: dict, path: Path) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no plot written")
        return False
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for k, rows in figures["path"]["rows"].items():
        ts = [r["time"] for r in rows if r["mean_distance_m"] is not None]
        ds = [r["mean_distance_m"] * MM_PER_M for r in rows if r["mean_distance_m"] is not None]
        ax.plot(ts, ds, label=k)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("melt's mean distance to the path (mm)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True
