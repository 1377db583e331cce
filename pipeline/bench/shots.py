"""`tallow bench shots [SHOT...]`: what each shipped shot costs, end to end.

For each shot (default: every shot under shots/ that the README's contact sheet shows), one fresh
process runs the simulate and render stages into out/bench/shots/<run>/ and reports: dynamic and
boundary particles, substeps per frame and the limits that bound them, simulate and render seconds
per frame (the first frame, which compiles the kernels and shaders, apart), particle-steps per
second and the process's peak memory. The candle's row sits beside the seed's Table 2 (29,162
particles, 0.067 frames/s on a 2007 Core 2 Duo E6750, 6.649 on a GTX 260 with CUDA). Prints a
table, writes shots.json and shots.png under --out.
"""

from __future__ import annotations

import collections
import copy
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

from .launches import LaunchCounts, counting

DEFAULT_SHOTS = ("shots/candle.toml", "shots/wax_block_lamp.toml", "shots/wax_slope.toml")  # the contact sheets
SEED_TABLE_2 = {"particles": 29162, "cpu_frames_per_s": 0.067, "gpu_frames_per_s": 6.649}


class _FrameClock:
    """The stages' progress callback: the wall time of every frame of every stage, and the limit
    counts of the simulate stage's detail lines."""

    def __init__(self, launches=None):
        self.t0 = time.perf_counter()
        self.last: dict[str, float] = {}
        self.frames: dict[str, list[float]] = collections.defaultdict(list)
        self.details: list[str] = []
        self.launches = launches  # a LaunchCounts: its counts at the first frame's end are kept
        self.after_first = None

    def __call__(self, stage: str, done: int, total: int, detail: str = "") -> None:
        now = time.perf_counter()
        self.frames[stage].append(now - self.last.get(stage, self.t0))
        self.last[stage] = now
        if stage == "simulate":
            self.details.append(detail)
            if len(self.details) == 1 and self.launches is not None:
                self.after_first = copy.deepcopy(self.launches)

    def launch_figures(self) -> dict:
        """Launches, host syncs and kernel time per substep after the first frame (set-up and
        compiles apart)."""
        if self.launches is None or self.after_first is None or len(self.details) < 2:
            return {}
        steps = sum(_substeps(d) for d in self.details[1:])
        now, first = self.launches, self.after_first
        later = LaunchCounts(now.launches - first.launches, now.syncs - first.syncs, now.seconds - first.seconds)
        return later.per(steps)

    def start(self, stage: str) -> None:
        self.last[stage] = time.perf_counter()


def measure_one(shot_path: Path, out: Path, arch: str, frames: int | None, overrides: list) -> dict:
    """One shot's row (run in its own process so peak memory and the Taichi runtime are its own)."""
    from pipeline.preflight import preflight
    from pipeline.shot import load_shot
    from pipeline.stages import RunDirs, RunOptions, run_stages
    from solver import runtime

    shot = load_shot(shot_path, overrides)
    preflight(shot)
    runtime.init(arch)
    first, last = shot.spec.shot.frames
    end = last if frames is None else min(last, first + frames)
    with counting() as launches:
        clock = _FrameClock(launches)
        options = RunOptions(frames=(first, end), overwrite=True, arch=arch, progress=clock)
        dirs = RunDirs(out / shot.run_name)
        clock.start("simulate")
        stats = run_stages(shot, dirs, ["simulate"], options)
    clock.start("render")
    stats |= run_stages(shot, dirs, ["render"], options)
    sim, steps = clock.frames["simulate"], stats["simulate"]["substeps"]
    render = clock.frames.get("render", [])
    return {
        "shot": shot.name,
        "run": shot.run_name,
        "frames": end - first,
        "particles": stats["simulate"]["particles"],
        "boundary_particles": stats["simulate"]["boundary_particles"],
        "substeps_per_frame": steps / max(end - first, 1),
        "bound_by": _limits(clock.details),
        "simulate_first_s": sim[0] if sim else None,
        "simulate_s_per_frame": _mean(sim[1:]) if len(sim) > 1 else (sim[0] if sim else None),
        "render_first_s": render[0] if render else None,
        "render_s_per_frame": _mean(render[1:]) if len(render) > 1 else (render[0] if render else None),
        "particle_steps_per_s": _particle_steps_per_s(stats["simulate"]["particles"], clock.details, sim),
        "peak_memory_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "resolution": list(shot.spec.render.resolution),
        **clock.launch_figures(),
    }


def _mean(xs: list[float]) -> float:
    return sum(xs) / len(xs)


def _particle_steps_per_s(particles: int, details: list[str], frame_s: list[float]) -> float:
    """Dynamic particles × substeps over wall seconds, after the first frame (which compiles), as
    the seconds per frame; a one-frame run counts its only frame."""
    later = slice(1, None) if len(frame_s) > 1 else slice(None)
    return particles * sum(_substeps(d) for d in details[later]) / max(sum(frame_s[later]), 1e-9)


def _substeps(detail: str) -> int:
    """`substeps 7 (heating 6, cfl 1)` -> 7."""
    words = detail.split()
    return int(words[1]) if len(words) > 1 and words[0] == "substeps" and words[1].isdigit() else 0


def _limits(details: list[str]) -> dict[str, int]:
    """`substeps 7 (heating 6, cfl 1)` lines summed into {limit: substeps}."""
    total: collections.Counter = collections.Counter()
    for d in details:
        inner = d.partition("(")[2].rstrip(")")
        for part in filter(None, (p.strip() for p in inner.split(","))):
            name, _, count = part.rpartition(" ")
            if count.isdigit():
                total[name] += int(count)
    return dict(total.most_common())


def run_cli(args) -> int:
    out = Path(args.out) / "shots"
    shots = [Path(s) for s in (args.shots or DEFAULT_SHOTS)]
    rows, failed = [], []
    for shot in shots:
        cmd = [sys.executable, "-m", "pipeline.bench.shots", str(shot), str(out), args.arch, str(args.frames or 0)]
        cmd += [ov.text if ov.origin == "--set" else f"shot.profile={ov.value}" for ov in args.set]  # KEY=VALUE
        print(f"bench shots: {shot} ...", flush=True)
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:  # reported, and the other shots still run
            sys.stderr.write(f"bench shots: {shot} failed (exit {done.returncode}):\n{done.stderr[-4000:]}\n")
            failed.append({"shot": str(shot), "exit": done.returncode, "error": done.stderr.strip().splitlines()[-1:]})
            continue
        rows.append(json.loads(done.stdout.strip().splitlines()[-1]))
        print(json.dumps(rows[-1]), flush=True)
    _print(rows)
    out.mkdir(parents=True, exist_ok=True)
    report = {"load_avg": os.getloadavg(), "seed_table_2": SEED_TABLE_2, "rows": rows, "failed": failed}
    (out / "shots.json").write_text(json.dumps(report, indent=2))
    _plot(rows, out / "shots.png")
    print(f"wrote {out / 'shots.json'} and {out / 'shots.png'} (load average {os.getloadavg()[0]:.2f})")
    return 1 if failed else 0


def _print(rows: list[dict]) -> None:
    head = f"{'run':<24}{'particles':>10}{'boundary':>10}{'steps/fr':>9}{'sim s/fr':>9}{'fr/s':>7}{'render s/fr':>12}{'Mpst/s':>8}{'peak MB':>9}{'launch/st':>10}{'sync/st':>8}  bound by"
    print("\n" + head)
    for r in rows:
        fps = 1.0 / r["simulate_s_per_frame"] if r["simulate_s_per_frame"] else float("nan")
        bound = ", ".join(f"{k} {v}" for k, v in list(r["bound_by"].items())[:3])
        print(
            f"{r['run']:<24}{r['particles']:>10}{r['boundary_particles']:>10}{r['substeps_per_frame']:>9.1f}"
            f"{r['simulate_s_per_frame']:>9.2f}{fps:>7.2f}{(r['render_s_per_frame'] or float('nan')):>12.2f}"
            f"{r['particle_steps_per_s'] / 1e6:>8.2f}{r['peak_memory_mb']:>9.0f}"
            f"{r.get('launches_per_substep', float('nan')):>10.1f}{r.get('host_syncs_per_substep', float('nan')):>8.1f}  {bound}"
        )
    for r in rows:  # where a substep's time goes: kernel wall time (dispatch, thread wake and work)
        if "top_kernel_ms" in r:
            top = ", ".join(f"{k} {v:.2f}" for k, v in list(r["top_kernel_ms"].items())[:5])
            print(f"  {r['run']}: kernels {r['kernel_ms_per_substep']:.2f} ms per substep; most: {top}")
    t = SEED_TABLE_2
    print(
        f"{'seed Table 2 (2007 CPU)':<24}{t['particles']:>10}{'':>10}{'':>9}{1 / t['cpu_frames_per_s']:>9.2f}"
        f"{t['cpu_frames_per_s']:>7.3f}   (GTX 260 with CUDA: {t['gpu_frames_per_s']} frames/s)"
    )


def _plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for r in rows:
        ax.scatter(r["particles"], 1.0 / r["simulate_s_per_frame"], s=40)
        ax.annotate(
            r["run"],
            (r["particles"], 1.0 / r["simulate_s_per_frame"]),
            fontsize=8,
            xytext=(4, 4),
            textcoords="offset points",
        )
    t = SEED_TABLE_2
    ax.scatter([t["particles"]] * 2, [t["cpu_frames_per_s"], t["gpu_frames_per_s"]], marker="x", color="k")
    ax.annotate(
        "seed, 2007 CPU",
        (t["particles"], t["cpu_frames_per_s"]),
        fontsize=8,
        xytext=(4, -10),
        textcoords="offset points",
    )
    ax.annotate(
        "seed, GTX 260", (t["particles"], t["gpu_frames_per_s"]), fontsize=8, xytext=(4, 4), textcoords="offset points"
    )
    ax.axhline(1.0, color="0.6", lw=0.8, ls="--")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("dynamic particles")
    ax.set_ylabel("simulated frames per wall second")
    ax.set_title("tallow bench shots (simulate stage, after the first frame)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _main(argv: list[str]) -> int:
    from pipeline.shot.overrides import parse_override

    shot, out, arch, frames = argv[:4]
    overrides = [parse_override(a) for a in argv[4:]]
    row = measure_one(Path(shot), Path(out), arch, int(frames) or None, overrides)
    print(json.dumps(row))
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
