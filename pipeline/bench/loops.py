"""What an outermost Taichi loop costs inline and on the CPU thread pool (`tallow bench loops`).

The fact behind `[solver] loops` (solver/loops.py): each loop the pool runs pays a hand-off to its
workers and back, whatever the loop's length. For each particle count the table gives the
microseconds per launch of a kernel with no loop (once), of one with a per-particle loop (a scaled add)
and of one with a pair loop (a cubic-kernel sum over 30 neighbour slots), inline and on the pool,
median of five rounds. Writes out/bench/loops.json and loops.png.
"""

# no `from __future__ import annotations`: Taichi reads the kernels' annotations as objects
import json
import os
import statistics
import time
from pathlib import Path

SIZES = (100, 2_000, 10_000, 30_000, 100_000)
NEIGHBOURS = 30
ROUNDS = 5


def _kernels(n: int, serial: bool):
    import numpy as np
    import taichi as ti

    x = ti.Vector.field(3, ti.f32, n)
    neighbours = ti.field(ti.i32, (n, NEIGHBOURS))
    out = ti.field(ti.f32, n)
    rng = np.random.default_rng(0)
    x.from_numpy(rng.random((n, 3)).astype(np.float32))
    # neighbours near in index, as after the solver's cell-order sort
    near = np.arange(n)[:, None] + rng.integers(-60, 60, (n, NEIGHBOURS))
    neighbours.from_numpy(np.clip(near, 0, n - 1).astype(np.int32))

    @ti.kernel
    def per_particle(a: ti.f32):
        ti.loop_config(serialize=serial)
        for i in range(n):
            out[i] = out[i] * a + 1.0

    @ti.kernel
    def pairs():
        ti.loop_config(serialize=serial)
        for i in range(n):
            s = 0.0
            for k in range(NEIGHBOURS):
                q = ti.max(1.0 - (x[i] - x[neighbours[i, k]]).norm(), 0.0)
                s += q * q * q
            out[i] = s

    return {"per_particle": lambda: per_particle(0.5), "pairs": pairs}


def _empty_kernel():
    import taichi as ti

    @ti.kernel
    def empty():
        pass

    return empty


def _microseconds(call, seconds: float = 0.2) -> float:
    call()  # compiles
    rounds = []
    for _ in range(ROUNDS):
        count, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / ROUNDS:
            call()
            count += 1
        rounds.append((time.perf_counter() - t0) / count * 1e6)
    return statistics.median(rounds)


def measure(sizes=SIZES) -> list[dict]:
    empty = round(_microseconds(_empty_kernel()), 1)  # the launch without a loop
    rows = []
    for n in sizes:
        row = {"particles": n, "empty_us": empty}
        for mode, serial in (("pool", False), ("inline", True)):
            for name, call in _kernels(n, serial).items():
                row[f"{name}_{mode}_us"] = round(_microseconds(call), 1)
        rows.append(row)
    return rows


def run_cli(args) -> int:
    from solver import runtime

    runtime.init("cpu")
    rows = measure()
    cols = ["empty_us"] + [f"{k}_{m}_us" for k in ("per_particle", "pairs") for m in ("pool", "inline")]
    print(f"{'particles':>10} " + " ".join(f"{c[:-3]:>20}" for c in cols) + "   (µs per launch)")
    for r in rows:
        print(f"{r['particles']:>10} " + " ".join(f"{r[c]:>20.1f}" for c in cols))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    report = {"cpus": os.cpu_count(), "load_avg": os.getloadavg(), "rows": rows}
    (out / "loops.json").write_text(json.dumps(report, indent=1))
    _plot(rows, out / "loops.png")
    print(f"wrote {out / 'loops.json'} and {out / 'loops.png'} (load average {os.getloadavg()[0]:.2f})")
    return 0


def _plot(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    n = [r["particles"] for r in rows]
    for name in ("per_particle", "pairs"):
        for mode, style in (("pool", "-o"), ("inline", "--s")):
            ax.plot(n, [r[f"{name}_{mode}_us"] for r in rows], style, label=f"{name}, {mode}")
    ax.set(xscale="log", yscale="log", xlabel="particles", ylabel="µs per launch", title="one outermost loop")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
