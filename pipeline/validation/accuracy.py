"""`tallow bench accuracy [CASE...] [--quick] [--out DIR] [--json]`: what resolution and scheme cost
and buy.

Each study runs one validation case (pipeline/validation) through the normal shot -> solver path at
three or more resolutions, once per method where the case has more than one (pressure scheme,
viscosity operator), and records per point: the case's own error against its reference, the
particles, the substeps, the particle-steps and the wall seconds of the substeps. Wall seconds are
the simulations' substep clocks (solver/simulate.py `SubstepClock`): set-up and the first substep,
which compiles the kernels, are left out, the first substep costed at the others' mean. Each study
runs in a process of its own, so its peak memory is its own.

Per case: the Pareto front of (wall s, error) over every method and resolution, and each method's
observed order of convergence (the least-squares slope of log error against log h). The scaling
study times one substep of the reference dam break from 10k to 1M particles (the log-log slope of
cost against particle count) and counts the solver's bytes per particle (every Taichi field the
simulation's parts hold).

Writes accuracy.json, report.md and one plot per case (error against wall time, log-log, one line
per method, the Pareto front ringed) under --out (default out/bench/accuracy/). A benchmark, never a
test of speed: the tests run --quick and check the report's shape and arithmetic only.
"""

from __future__ import annotations

import collections
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.errors import BadInput

PEER_DFSPH = "SPlisHSPlasH DFSPH"  # the peer's method label on the dam break and hydrostatic plots
POINT_LINE = "  point: "  # how a study's process marks its per-point progress lines on stderr
PLOT_LIMIT_S = 1e-3  # the plots' floor of wall seconds (a point can cost less than a millisecond)


@dataclass(frozen=True)
class Study:
    """One case at several resolutions, once per method. `quick` shortens what a case's own quick
    variant shortens (its duration), never the resolution, which the study sets."""

    case: str
    axis: str  # what the resolution is (the report's column head)
    full: tuple
    quick: tuple  # --quick's resolutions
    methods: dict[str, Callable]  # label -> run(resolution, arch, quick) -> CaseResult
    h: Callable[[float], float]  # resolution -> a length, for the order of convergence

    def resolutions(self, quick: bool) -> tuple:
        return self.quick if quick else self.full


def _studies() -> dict[str, Study]:
    from . import flow, heat, peer, splitting, stability, walls

    # the peer's points, measured in the same run, where it is installed
    hydrostatic_peer = {PEER_DFSPH: lambda r, arch, q: peer.hydrostatic(q, arch, spacing=r)} if peer.installed() else {}
    dambreak_peer = {PEER_DFSPH: lambda r, arch, q: peer.dambreak(q, arch, spacing=r)} if peer.installed() else {}
    film_weiler = walls.FILM_TERMS.replace('laplacian = "morris"', 'laplacian = "weiler"')
    return {
        "gaussian_conduction": Study(
            "gaussian_conduction",
            "particles per σ",
            (2, 3, 4, 6),
            (1.5, 2, 2.5),
            {"cubic": lambda r, arch, q: heat.gaussian_conduction(q, arch, resolutions=(r,))},
            lambda r: 3.0e-3 / r,
        ),
        "stefan": Study(
            "stefan",
            "spacing m",
            (0.8e-3, 0.6e-3, 0.4e-3, 0.3e-3),
            (1.0e-3, 0.8e-3, 0.6e-3),
            {"enthalpy": lambda r, arch, q: heat.stefan(q, arch, spacing=r)},
            lambda r: r,
        ),
        "radiative_cooling": Study(
            "radiative_cooling",
            "dt_max s",
            (4.0, 2.0, 1.0, 0.5),
            (4.0, 2.0, 1.0),
            {"explicit": lambda r, arch, q: heat.radiative_cooling(q, arch, dt_max=r)},
            lambda r: r,
        ),
        "point_source": Study(
            "point_source",
            "radiation map texels",
            (128, 256, 512, 1024),
            (128, 256, 512),
            {"depth map": lambda r, arch, q: heat.point_source(q, arch, resolution=int(r))},
            lambda r: 1.0 / r,
        ),
        "hydrostatic": Study(
            "hydrostatic",
            "spacing m",
            (0.05, 0.04, 0.025, 0.0167),
            (0.05, 0.04, 0.033),
            {
                "WCSPH": lambda r, arch, q: flow.hydrostatic(q, arch, spacing=r),
                "DFSPH": lambda r, arch, q: stability.hydrostatic_dfsph(q, arch, spacing=r),
            }
            | hydrostatic_peer,
            lambda r: r,
        ),
        "poiseuille": Study(
            "poiseuille",
            "layers",
            (6, 8, 12, 16),
            (6, 8, 10),
            {
                "explicit morris": lambda r, arch, q: flow.poiseuille(q, arch, laplacian="morris", layers=r),
                "explicit weiler": lambda r, arch, q: flow.poiseuille(q, arch, laplacian="weiler", layers=r),
                "implicit weiler": lambda r, arch, q: flow.poiseuille(
                    False, arch, laplacian="weiler", method="implicit", layers=r
                ),
            },
            lambda r: 1e-3 / r,
        ),
        "film_flow": Study(
            "film_flow",
            "layers",
            (4, 6, 8, 12),
            (4, 6, 8),
            {
                "morris": lambda r, arch, q: walls.film_flow(q, arch, layers=(r,)),
                "weiler": lambda r, arch, q: walls.film_flow(q, arch, terms=film_weiler, layers=(r,)),
            },
            lambda r: 1e-3 / r,
        ),
        "dambreak": Study(
            "dambreak",
            "spacing m",
            (0.06, 0.045, 0.035, 0.028),
            (0.1, 0.08, 0.065),
            {
                "WCSPH": lambda r, arch, q: flow.dambreak(q, arch, spacing=r),
                "DFSPH": lambda r, arch, q: flow.dambreak(q, arch, spacing=r, scheme="dfsph"),
                "DFSPH cfl 0.25": lambda r, arch, q: flow.dambreak(q, arch, spacing=r, scheme="dfsph", dfsph_cfl=0.25),
            }
            | dambreak_peer,
            lambda r: r,
        ),
        "hydrostatic_band": Study(
            "hydrostatic_band",
            "spacing m",
            (0.05, 0.04, 0.033),
            (0.05, 0.04, 0.033),
            {"split band": lambda r, arch, q: splitting.hydrostatic_band(q, arch, spacing=r)},
            lambda r: r,
        ),
        "split_mass": Study(
            "split_mass",
            "spacing m",
            (0.014, 0.012, 0.01, 0.008),
            (0.014, 0.012, 0.01),
            {"split and merge": lambda r, arch, q: splitting.split_mass(q, arch, spacing=r)},
            lambda r: r,
        ),
        "cantilever": Study(
            "cantilever",
            "layers",
            (3, 4, 5),
            (3, 4, 5),
            {"elastic": lambda r, arch, q: stability.cantilever(q, arch, layers=r)},
            lambda r: 1.0 / r,
        ),
    }


QUICK_SET = ("gaussian_conduction", "hydrostatic", "scaling")  # what `--quick` runs when no case is named


def study_names() -> list[str]:
    return list(_studies())


# ---------------------------------------------------------------- one study, in its own process
def run_study(name: str, quick: bool, arch: str) -> list[dict]:
    from .common import recording

    study = _studies()[name]
    rows = []
    for method, run in study.methods.items():
        for res in study.resolutions(quick):
            t0 = time.perf_counter()
            try:
                with recording() as sims:
                    result = run(res, arch, quick)
            except Exception as exc:  # one point's failure (a blow-up, the peer's crash) is a result too
                rows.append(_failed_point(study, method, res, exc, time.perf_counter() - t0))
                continue
            # a peer's run reports its own cost; tallow's are read off the simulations the case built
            cost = result.details.get("peer_cost") or {
                "particles": max((s.state.n_dynamic for s in sims), default=result.particles),
                "substeps": sum(s.substeps for s in sims),
                "particle_steps": sum(s.state.n_dynamic * s.substeps for s in sims),
                "wall_s": sum(s.clock.run_s() for s in sims),
            }
            cost.setdefault("particle_steps", cost["particles"] * cost["substeps"])
            rows.append(
                _point(study, method, res)
                | {
                    "error": float(result.error),
                    "tolerance": float(result.tolerance),
                    "within_tolerance": bool(result.error <= result.tolerance),
                    "particles": int(cost["particles"]),
                    "substeps": int(cost["substeps"]),
                    "particle_steps": int(cost["particle_steps"]),
                    "wall_s": float(cost["wall_s"]),
                    "total_s": round(time.perf_counter() - t0, 2),
                    "details": {k: v for k, v in result.details.items() if k != "peer_cost"},
                }
            )
            r = rows[-1]
            print(
                f"{POINT_LINE}{method} {res:g}: error {r['error']:.3g}, {r['particles']} particles, {r['substeps']} substeps, "
                f"{r['wall_s']:.3g} s of substeps ({r['total_s']:.0f} s with set-up)",
                file=sys.stderr,
                flush=True,
            )
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    for r in rows:
        r["study_peak_memory_mb"] = round(peak, 1)
    return rows


def _point(study: Study, method: str, res) -> dict:
    """What names a point of a study, measured or failed."""
    return {"case": study.case, "method": method, "axis": study.axis, "resolution": res, "h": study.h(res)}


def _failed_point(study: Study, method: str, res, exc: Exception, seconds: float) -> dict:
    reason = f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"[:300]
    print(f"{POINT_LINE}{method} {res:g}: FAILED ({reason})", file=sys.stderr, flush=True)
    return _point(study, method, res) | {
        "failed": reason,
        "peer": method == PEER_DFSPH,
        "total_s": round(seconds, 2),
    }


# ---------------------------------------------------------------- scaling
DAMBREAK_COLUMN_M3 = 0.6 * 1.2 * 0.6  # the reference dam break's water column (flow.dambreak_shot)
SCALING_FULL = (10_000, 31_600, 100_000, 316_000, 1_000_000)
SCALING_QUICK = (5_000, 10_000, 20_000)
SCALING_SUBSTEPS = 9  # timed substeps per size, after the first, in calls of a few each


def field_bytes(sim) -> int:
    """Bytes of every Taichi field reachable from the simulation's state, grid, scheme and terms."""
    from taichi.lang.field import Field
    from taichi.lang.matrix import MatrixField
    from taichi.lang.util import to_numpy_type

    seen: set[int] = set()
    total = 0

    def visit(value, depth: int) -> None:
        nonlocal total
        if isinstance(value, Field):
            if id(value) not in seen:
                seen.add(id(value))
                per = np.dtype(to_numpy_type(value.dtype)).itemsize
                comps = value.n * value.m if isinstance(value, MatrixField) else 1
                total += int(np.prod(value.shape)) * comps * per
        elif depth > 0 and isinstance(value, list | tuple):
            for v in value:
                visit(v, depth - 1)
        elif depth > 0 and isinstance(value, dict):
            for v in value.values():
                visit(v, depth - 1)
        elif depth > 0 and hasattr(value, "__dict__") and type(value).__module__.startswith("solver"):
            for v in vars(value).values():
                visit(v, depth - 1)

    for part in [sim.state, sim.grid, sim.scheme, *sim.terms, *sim.parts]:
        visit(part, 3)
    return total


def run_scaling_point(particles: int, arch: str) -> dict:
    from .common import _simulation
    from .flow import dambreak_shot

    spacing = (DAMBREAK_COLUMN_M3 / particles) ** (1.0 / 3.0)
    t0 = time.perf_counter()
    sim = _simulation(dambreak_shot(round(spacing, 6), 2, name="scaling"), arch)
    setup = time.perf_counter() - t0
    blocks = []  # mean seconds per substep of each call's substeps (after the compiling first)
    while sim.clock.rest_count < SCALING_SUBSTEPS:
        s0, n0 = sim.clock.rest_s, sim.clock.rest_count
        sim.advance_to(sim.time + 2e-4, 1001)  # a few substeps per call at these spacings
        if sim.clock.rest_count > n0:
            blocks.append((sim.clock.rest_s - s0) / (sim.clock.rest_count - n0))
    total = sim.state.n_dynamic + sim.state.n_boundary
    return {
        "particles": int(sim.state.n_dynamic),
        "boundary_particles": int(sim.state.n_boundary),
        "spacing_m": spacing,
        "setup_s": round(setup, 2),
        "substep_s": min(blocks),  # the best block: a background blip on 2 cores doubles a mean
        "mean_substep_s": sim.clock.per_substep(),
        "timed_substeps": sim.clock.rest_count,
        "solver_bytes_per_particle": field_bytes(sim) / total,
        "peak_memory_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
    }


def loglog_slope(x, y) -> float:
    """Least-squares slope of log y against log x, over the points with y > 0 (an exact answer,
    such as a mass kept to the last bit, has no logarithm); NaN with fewer than two."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = (x > 0) & (y > 0)
    if keep.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(x[keep]), np.log(y[keep]), 1)[0])


# ---------------------------------------------------------------- analysis
def pareto(points: list[tuple[float, float]]) -> list[bool]:
    """For each (cost, error): True where no other point is at most as costly and at most as wrong,
    and strictly better in one."""
    flags = []
    for i, (c, e) in enumerate(points):
        dominated = any((c2 <= c and e2 <= e) and (c2 < c or e2 < e) for j, (c2, e2) in enumerate(points) if j != i)
        flags.append(not dominated)
    return flags


def analyse(rows: list[dict]) -> dict:
    """Per case: the Pareto flags (written into the rows) and each method's order of convergence."""
    cases: dict[str, dict] = {}
    for case in dict.fromkeys(r["case"] for r in rows):
        mine = [r for r in rows if r["case"] == case]
        for r, front in zip(mine, pareto([(max(r["wall_s"], PLOT_LIMIT_S), r["error"]) for r in mine])):
            r["pareto"] = front
        orders = {}
        for method in dict.fromkeys(r["method"] for r in mine):
            pts = [r for r in mine if r["method"] == method and r["error"] > 0]
            slope = loglog_slope([r["h"] for r in pts], [r["error"] for r in pts])
            orders[method] = None if math.isnan(slope) else slope  # JSON has no NaN
        finest = {m: min((r for r in mine if r["method"] == m), key=lambda r: r["h"]) for m in dict.fromkeys(orders)}
        cases[case] = {
            "orders": orders,
            "finest_within_tolerance": {m: r["within_tolerance"] for m, r in finest.items()},
        }
    return cases


# ---------------------------------------------------------------- output
def _table(rows: list[dict], cases: dict) -> list[str]:
    lines = []
    for case, info in cases.items():
        mine = [r for r in rows if r["case"] == case]
        lines += [
            f"### {case}",
            "",
            f"| method | {mine[0]['axis']} | particles | substeps | particle-steps | wall s | error | tolerance | Pareto |",
            "|---|---:|---:|---:|---:|---:|---:|---:|:-:|",
        ]
        for r in mine:
            lines.append(
                f"| {r['method']} | {r['resolution']:g} | {r['particles']} | {r['substeps']} | "
                f"{r['particle_steps']:.3g} | {r['wall_s']:.3g} | {r['error']:.3g} | {r['tolerance']:g} | "
                f"{'●' if r['pareto'] else ''} |"
            )
        orders = ", ".join(f"{m} {_order(o)}" for m, o in info["orders"].items())
        within = ", ".join(f"{m} {'yes' if ok else 'NO'}" for m, ok in info["finest_within_tolerance"].items())
        lines += ["", f"Observed order (error ∝ h^p): {orders}. Finest resolution within tolerance: {within}.", ""]
        lines += [f"![{case}]({case}.png)", ""]
    return lines


def _scaling_lines(scaling: dict) -> list[str]:
    if not scaling.get("points"):
        return []
    lines = [
        "### scaling (reference dam break, WCSPH)",
        "",
        "| particles | boundary | substep s | ns per particle | solver bytes per particle | peak MB |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for p in scaling["points"]:
        per = p["substep_s"] / (p["particles"] + p["boundary_particles"]) * 1e9
        lines.append(
            f"| {p['particles']} | {p['boundary_particles']} | {p['substep_s']:.4g} | {per:.0f} | "
            f"{p['solver_bytes_per_particle']:.0f} | {p['peak_memory_mb']:.0f} |"
        )
    lines += [
        "",
        f"Log-log slope of substep seconds against all particles (dynamic and boundary): **{scaling['slope']:.3f}**; "
        f"against the dynamic particles alone (the walls' share falls as the tank grows): {scaling['slope_dynamic']:.3f}. "
        "Substep s: the best of the timed calls' means.",
        "",
    ]
    return lines + ["![scaling](scaling.png)", ""]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _order(order: float | None) -> str:
    return "n/a (fewer than two errors above zero)" if order is None else f"{order:.2f}"


def _plot_case(case: str, rows: list[dict], info: dict, path: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for method, order in info["orders"].items():
        pts = sorted((r for r in rows if r["method"] == method), key=lambda r: r["h"], reverse=True)
        wall = [max(r["wall_s"], PLOT_LIMIT_S) for r in pts]
        ax.plot(wall, [r["error"] for r in pts], "o-", label=f"{method} (order {_order(order)})")
    front = [r for r in rows if r["pareto"]]
    ax.scatter(
        [max(r["wall_s"], PLOT_LIMIT_S) for r in front],
        [r["error"] for r in front],
        s=160,
        facecolors="none",
        edgecolors="k",
        label="Pareto front",
    )
    for k, tol in enumerate(sorted({r["tolerance"] for r in rows})):  # methods may differ (DFSPH's is tighter)
        methods = ", ".join(dict.fromkeys(r["method"] for r in rows if r["tolerance"] == tol))
        ax.axhline(tol, color="grey", ls=[":", "--", "-."][k % 3], label=f"tolerance ({methods})")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall seconds of the substeps")
    ax.set_ylabel("error against the reference")
    ax.set_title(case)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_scaling(scaling: dict, path: Path) -> None:
    plt = _pyplot()
    pts = scaling["points"]
    n = [p["particles"] + p["boundary_particles"] for p in pts]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.loglog(n, [p["substep_s"] for p in pts], "o-", label=f"tallow WCSPH (slope {scaling['slope']:.2f})")
    ax.loglog(n, [pts[0]["substep_s"] * k / n[0] for k in n], "k:", label="linear")
    ax.set_xlabel("particles (dynamic + boundary)")
    ax.set_ylabel("seconds per substep")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(report: dict, out: Path) -> Path:
    rows, cases, scaling = report["rows"], report["cases"], report["scaling"]
    out.mkdir(parents=True, exist_ok=True)
    for case, info in cases.items():
        _plot_case(case, [r for r in rows if r["case"] == case], info, out / f"{case}.png")
    if scaling.get("points"):
        _plot_scaling(scaling, out / "scaling.png")
    head = [
        "# tallow: speed against error",
        "",
        f"Run {report['date']} on {report['machine']} (arch {report['arch']}, load average at the end "
        f"{report['load_avg'][0]:.2f}); {'quick' if report['quick'] else 'full'} set, {report['wall_s']:.0f} s in all.",
        f"Regenerate: `{report['command']}`.",
        "",
        "Wall s: the substeps' seconds (set-up and kernel compilation left out). Pareto: no other point of",
        "the case is both cheaper and more accurate.",
        "",
    ]
    failed = [
        f"- {f['study']}: " + (f"exit {f['exit']}: " if f["exit"] is not None else "") + f["error"]
        for f in report["failed"]
    ]
    body = _table(rows, cases) + _scaling_lines(scaling) + (["## Failed", "", *failed, ""] if failed else [])
    path = out / "report.md"
    path.write_text("\n".join(head + body))
    (out / "accuracy.json").write_text(json.dumps(report, indent=2))
    return path


def _machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} cores, {cpu}"


def _child(args: list[str]) -> tuple[object | None, dict | None]:
    """Runs `python -m pipeline.validation.accuracy ...` in its own process: (its JSON, or a failure).
    Relays the child's per-point lines as they come (and nothing of Taichi's); its JSON goes through
    a file, so that a long answer cannot fill a pipe the parent is not reading."""
    with tempfile.TemporaryFile("w+") as answer:
        child = subprocess.Popen(
            [sys.executable, "-m", "pipeline.validation.accuracy", *args],
            stdout=answer,
            stderr=subprocess.PIPE,
            text=True,
        )
        tail: collections.deque[str] = collections.deque(maxlen=60)  # for a failure's message
        for line in child.stderr:
            if line.startswith(POINT_LINE):
                sys.stderr.write(line)
                sys.stderr.flush()
            tail.append(line)
        code = child.wait()
        answer.seek(0)
        out = answer.read()
    if code != 0:
        sys.stderr.write("".join(tail))
        return None, {"exit": code, "error": (tail[-1].strip() if tail else "")}
    return json.loads(out.strip().splitlines()[-1]), None


def run_cli(args) -> int:
    quick = bool(args.quick)
    known = study_names() + ["scaling"]
    unknown = [n for n in args.shots if n not in known]
    if unknown:
        raise BadInput(f"bench accuracy: unknown case {', '.join(unknown)}; expected one of {', '.join(known)}")
    names = list(args.shots) or (list(QUICK_SET) if quick else known)
    arch = "cpu" if args.arch == "auto" else args.arch
    out = Path(args.out) / "accuracy"
    t0 = time.perf_counter()
    rows, failed, scaling_points = [], [], []
    for name in names:
        if name == "scaling":
            for n in SCALING_QUICK if quick else SCALING_FULL:
                print(f"bench accuracy: scaling at {n} particles ...", file=sys.stderr, flush=True)
                point, failure = _child(["--scaling", str(n), arch])
                if failure:
                    failed.append({"study": f"scaling {n}"} | failure)
                else:
                    scaling_points.append(point)
            continue
        print(f"bench accuracy: {name} ...", file=sys.stderr, flush=True)
        got, failure = _child(["--study", name, "quick" if quick else "full", arch])
        if failure:
            failed.append({"study": name} | failure)
        else:
            rows += [r for r in got if "failed" not in r]
            failed += [
                {
                    "study": f"{name}: {r['method']} {r['resolution']:g}",
                    "exit": None,
                    "error": r["failed"],
                    "peer": r["peer"],
                }
                for r in got
                if "failed" in r
            ]
    cases = analyse(rows)
    scaling = {"points": scaling_points}
    if len(scaling_points) >= 2:
        cost = [p["substep_s"] for p in scaling_points]
        scaling["slope"] = loglog_slope([p["particles"] + p["boundary_particles"] for p in scaling_points], cost)
        scaling["slope_dynamic"] = loglog_slope([p["particles"] for p in scaling_points], cost)
    command = "tallow bench accuracy" + (" --quick" if quick else "") + "".join(f" {n}" for n in args.shots)
    report = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "machine": _machine(),
        "arch": arch,
        "quick": quick,
        "command": command,
        "wall_s": time.perf_counter() - t0,
        "load_avg": os.getloadavg(),
        "rows": rows,
        "cases": cases,
        "scaling": scaling,
        "failed": failed,
    }
    path = write_report(report, out)
    if args.json:
        print(json.dumps(report))
    else:
        print("\n".join(_table(rows, cases) + _scaling_lines(scaling)))
        print(f"wrote {path}, {out / 'accuracy.json'} and the plots (load average {os.getloadavg()[0]:.2f})")
    # the peer's own crash is reported, not tallow's failure
    return 1 if any(not f.get("peer") for f in failed) else 0


def _plain(value):
    """JSON for what a case's details may hold besides Python numbers: NumPy scalars and arrays."""
    if isinstance(value, np.generic | np.ndarray):
        return value.tolist()
    return str(value)


def main(argv: list[str]) -> int:
    from solver import runtime

    if argv[0] == "--study":
        name, mode, arch = argv[1:4]
        runtime.init(arch)
        print(json.dumps(run_study(name, mode == "quick", arch), default=_plain))
    elif argv[0] == "--scaling":
        particles, arch = int(argv[1]), argv[2]
        runtime.init(arch)
        print(json.dumps(run_scaling_point(particles, arch)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
