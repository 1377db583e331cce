"""`tallow bench export`: USD points/s (both layouts) and VDB splat + write particles/s.

Runs on a synthetic cache (render.export.synthetic) of --particles fluid particles over a few
frames, writes under --out/export/, prints a table and plots the throughputs (export.png).
Figures are wall-clock from cache read to files on disk, the best of three runs; the load of
the machine still shows in them (`uptime` is printed with the table).
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import time
from pathlib import Path

from pipeline.cache import CacheReader
from pipeline.shot.export import UsdSpec, VdbSpec

from .synthetic import write_synthetic_cache
from .usd_points import export_usd
from .vdb_volume import VdbWriterUnavailable, export_vdb

FRAMES = (1001, 1005)
SPACING = 0.004  # m; the VDB voxel size too
USD_GOAL = 5_000_000  # points/s
REPEATS = 3


def _best_of(repeats: int, run) -> tuple[float, dict]:
    """The fastest of `repeats` runs (others share this machine; the minimum is the least disturbed)."""
    best = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        figures = run()
        wall = time.perf_counter() - t0
        if best is None or wall < best[0]:
            best = (wall, figures)
    return best


def run_benchmark(particles: int, out: Path, repeats: int = REPEATS) -> list[dict]:
    work = out / "export"
    shutil.rmtree(work, ignore_errors=True)
    write_synthetic_cache(work / "cache", particles=particles, frames=FRAMES, spacing=SPACING, boundary=0)
    reader = CacheReader(work / "cache")
    rows = []
    for layout in ("single", "clips"):
        wall, fig = _best_of(
            repeats, lambda layout=layout: export_usd(reader, work / f"usd_{layout}", UsdSpec(layout=layout))
        )
        rows.append(
            {
                "what": f"USD {layout}",
                "items": fig["points"],
                "unit": "points/s",
                "wall_s": wall,
                "rate": fig["points"] / wall,
                "goal": USD_GOAL,
                "mb": fig["mb"],
            }
        )
    try:
        wall, fig = _best_of(repeats, lambda: export_vdb(reader, work / "vdb", VdbSpec(), SPACING))
    except VdbWriterUnavailable as exc:  # the USD figures still stand
        print(f"VDB rows left out: {exc}")
        return rows
    rows.append(
        {
            "what": "VDB splat + write",
            "items": fig["particles"],
            "unit": "particles/s",
            "wall_s": wall,
            "rate": fig["particles"] / wall,
            "goal": None,
            "mb": sum(p.stat().st_size for p in (work / "vdb").iterdir()) / 2**20,
        }
    )
    rows.append(
        {
            "what": "VDB splat only",
            "items": fig["particles"],
            "unit": "particles/s",
            "wall_s": fig["splat_s"],
            "rate": fig["particles"] / fig["splat_s"],
            "goal": None,
            "mb": None,
        }
    )
    return rows


def print_table(rows: list[dict], particles: int) -> None:
    frames = FRAMES[1] - FRAMES[0] + 1
    load = ", load {:.1f} {:.1f} {:.1f}".format(*os.getloadavg()) if hasattr(os, "getloadavg") else ""
    print(
        f"tallow bench export: {particles:,} particles x {frames} frames (synthetic cache), "
        f"{platform.machine()}, {os.cpu_count()} cpus{load}; best of {REPEATS}"
    )
    print(f"{'what':<20} {'items':>10} {'wall s':>8} {'rate':>14} {'unit':<12} {'MB':>8}  goal")
    for r in rows:
        goal = "" if r["goal"] is None else ("met" if r["rate"] >= r["goal"] else "NOT met") + f" (>= {r['goal']:,.0f})"
        mb = "" if r["mb"] is None else f"{r['mb']:.1f}"
        print(
            f"{r['what']:<20} {r['items']:>10,} {r['wall_s']:>8.2f} {r['rate']:>14,.0f} {r['unit']:<12} {mb:>8}  {goal}"
        )


def plot(rows: list[dict], path: Path, particles: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.2))
    names = [r["what"] for r in rows]
    ax.barh(names, [r["rate"] / 1e6 for r in rows], color=["#4c72b0", "#4c72b0", "#dd8452", "#dd8452"][: len(rows)])
    ax.axvline(USD_GOAL / 1e6, color="k", ls="--", lw=1, label="USD goal 5 M points/s")
    ax.set_xlabel("million points (USD) or particles (VDB) per second")
    ax.set_title(f"tallow export throughput, {particles:,} particles per frame")
    ax.invert_yaxis()
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def run_cli(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = run_benchmark(args.particles, out)
    print_table(rows, args.particles)
    plot(rows, out / "export.png", args.particles)
    (out / "export.json").write_text(
        json.dumps({"particles": args.particles, "frames": list(FRAMES), "rows": rows}, indent=2)
    )
    print(f"plot: {out / 'export.png'}  table: {out / 'export.json'}")
    return 0
