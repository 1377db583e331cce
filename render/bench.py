"""`tallow bench render`: N particles at 1280x720 through every pass, time per frame per pass.

The scene is synthetic (no solver): a jittered block of liquid wax slumping on a plate, warm on
one side and cold on the other, with a flame light behind (translucent shadow map on, its flame drawn). Every splat
shape is timed; its pre-render step (radii, ellipsoids from the cache arrays) is a CPU row of its
own. Prints a table, writes render_bench.json and render_bench.png under --out."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from pipeline.constants import ZERO_CELSIUS
from pipeline.shot.model import BoxShape
from pipeline.shot.render import RenderSpec

from .camera import view_camera
from .collider_meshes import shape_mesh
from .context import create_context
from .lights import scene_lights
from .output import write_png
from .renderer import PASS_ORDER, Renderer
from .scene import build_scene

RESOLUTION = (1280, 720)
FRAMES = 4  # timed frames per shape, after one warm-up frame (shader compilation)
SHAPES = ("sphere", "ellipsoid", "anisotropic")
GOAL_S = {"sphere": 0.5, "ellipsoid": 0.7, "anisotropic": 0.7}  # seconds per frame on llvmpipe (issue 18)


def bench_arrays(count: int, seed: int = 0) -> dict[str, np.ndarray]:
    """`count` particles at 4 mm spacing filling a slumped dome (half as high as wide), jittered."""
    s = 0.004
    radius = np.cbrt(count * s**3 / (np.pi / 3)) * 1.02  # dome volume (2/3 pi R^3) x 1/2 height
    ticks = np.arange(-radius, radius + s, s)
    g = np.stack(np.meshgrid(ticks, np.arange(s / 2, radius / 2 + s, s), ticks, indexing="ij"), -1).reshape(-1, 3)
    inside = (g[:, 0] ** 2 + (2 * g[:, 1]) ** 2 + g[:, 2] ** 2) <= radius**2
    x = g[inside][:count]
    x = x + np.random.default_rng(seed).normal(0, 0.06 * s, x.shape)
    n = len(x)
    temp_c = np.where(x[:, 0] > 0, 80.0, 30.0)  # warm side liquid, cold side solid
    return {
        "position": x.astype("f4"),
        "velocity": np.tile(np.array([0.0, -0.03, 0.0], "f4"), (n, 1)),
        "mass": np.full(n, 900 * s**3, "f4"),
        "radius": np.full(n, s / 2, "f4"),
        "h": np.full(n, 2 * s, "f4"),
        "density": np.full(n, 900.0, "f4"),
        "temperature": (temp_c + ZERO_CELSIUS).astype("f4"),
        "phase": np.where(temp_c > 55, 1, 0).astype("u1"),
        "object": np.zeros(n, "i2"),
    }


def bench_spec(shape: str, extent: float) -> RenderSpec:
    return RenderSpec.model_validate(
        {
            "resolution": RESOLUTION,
            "splats": {"shape": shape},
            "colliders": {"mode": "mesh"},
            "camera": {
                "position": (0.0, 1.2 * extent, 2.6 * extent),
                "look_at": (0.0, 0.1 * extent, 0.0),
                "fov_deg": 40.0,
            },
            "lights": (
                {
                    "name": "flame",
                    "position": (0.3 * extent, 0.6 * extent, -1.4 * extent),
                    "intensity": 0.05,
                    "flame": True,
                },
            ),
        }
    )


def run_shape(gl, arrays, shape: str, meshes, frames: int, out: Path) -> dict:
    extent = float(np.abs(arrays["position"][:, [0, 2]]).max())
    spec = bench_spec(shape, extent)
    renderer = Renderer(gl, spec)
    rows: list[dict] = []
    try:
        for i in range(frames + 1):
            t0 = time.perf_counter()
            scene = build_scene(arrays, spec, meshes=meshes)
            t1 = time.perf_counter()
            camera = view_camera(spec.camera, spec.resolution, scene.bounds())
            result = renderer.render(scene, camera, scene_lights(spec))
            t2 = time.perf_counter()
            srgb = result.beauty_srgb8()  # what a PNG frame stores: sRGB encoded on the GPU, 8-bit readback
            t3 = time.perf_counter()
            if i == 0:
                write_png(out / f"render_bench_{shape}.png", srgb)
                continue  # warm-up: shader compilation and JIT
            rows.append({"pre_render": t1 - t0, **result.timings, "readback": t3 - t2, "frame": t3 - t0})
    finally:
        renderer.release()
    return {k: float(np.median([r.get(k, 0.0) for r in rows])) for k in rows[0]}


def run_cli(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    gl = create_context()
    arrays = bench_arrays(args.particles)
    extent = float(np.abs(arrays["position"][:, [0, 2]]).max())
    plate = shape_mesh(
        BoxShape(type="box", min=(-1.5 * extent, -0.01, -1.5 * extent), max=(1.5 * extent, 0.0, 1.5 * extent)), "plate"
    )
    shapes = [s for s in SHAPES if s in os.environ.get("TALLOW_BENCH_SHAPES", ",".join(SHAPES)).split(",")]
    load_before = os.getloadavg()[0]
    results = {shape: run_shape(gl, arrays, shape, [plate], FRAMES, out) for shape in shapes}
    columns = ["pre_render", *PASS_ORDER, "readback", "frame"]
    report = {
        "particles": len(arrays["position"]),
        "resolution": list(RESOLUTION),
        "gl": gl.describe(),
        "cpu_count": os.cpu_count(),
        # timings on a shared machine move with its load: the 1-minute load average before and after
        "load_average": [load_before, os.getloadavg()[0]],
        "frames_timed": FRAMES,
        "goal_s": {shape: GOAL_S[shape] for shape in shapes},
        "seconds": results,
    }
    (out / "render_bench.json").write_text(json.dumps(report, indent=2))
    print_table(report, columns)
    plot(report, columns, out / "render_bench.png")
    print(f"wrote {out / 'render_bench.json'}, {out / 'render_bench.png'} and a frame per shape")
    gl.release()
    return 0


def print_table(report: dict, columns: list[str]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(
        title=f"render: {report['particles']} particles at {report['resolution'][0]}x"
        f"{report['resolution'][1]}, median of {report['frames_timed']} frames, ms "
        f"({report['gl']}, {report['cpu_count']} CPUs, load average {report['load_average'][0]:.2f} -> "
        f"{report['load_average'][1]:.2f})"
    )
    table.add_column("pass")
    for shape in report["seconds"]:
        table.add_column(shape, justify="right")
    for col in columns:
        table.add_row(col, *(f"{1000 * report['seconds'][s].get(col, 0.0):.1f}" for s in report["seconds"]))
    Console().print(table)
    for shape, row in report["seconds"].items():
        goal = report["goal_s"][shape]
        verdict = "meets" if row["frame"] <= goal else "misses"
        print(f"{shape}: {row['frame']:.3f} s per frame, {verdict} the {goal} s goal")


def plot(report: dict, columns: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shapes = list(report["seconds"])
    parts = [c for c in columns if c != "frame"]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    bottom = np.zeros(len(shapes))
    for part in parts:
        vals = np.array([report["seconds"][s].get(part, 0.0) for s in shapes])
        ax.bar(shapes, vals, bottom=bottom, label=part)
        bottom += vals
    for k, shape in enumerate(shapes):
        goal = report["goal_s"][shape]
        ax.hlines(goal, k - 0.4, k + 0.4, color="k", ls="--", lw=1, label="goal" if k == 0 else None)
    ax.set_ylabel("seconds per frame")
    ax.set_title(
        f"render passes, {report['particles']} particles, {report['resolution'][0]}x"
        f"{report['resolution'][1]}, {report['gl'].split('|')[0].strip()}"
    )
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
