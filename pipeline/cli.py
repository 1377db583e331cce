"""The `tallow` command.

Exit status: 0 success, 2 bad input (shot, arguments, foreign cache), 1 failure during the run.

stdout carries only a command's own output (a table, or with --json one JSON document); logs,
progress and Taichi's banner go to stderr. A reader that closes stdout early (`tallow ... | head`)
ends the command quietly with exit status 1 (its output was not all delivered), no traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path

from solver import runtime

from . import __version__
from .cache import CacheError, CacheReader, WriteFailed
from .cache.errors import DISK_ERRNOS
from .errors import BadInput, RunFailure, StageUnavailable
from .preflight import check_shot, preflight
from .shot import ShotError, load_shot
from .stages import DEFAULT_STAGES, STAGES, RunDirs, RunOptions, log, run_stages, setup_run_log

EXIT_OK, EXIT_FAILURE, EXIT_BAD_INPUT = 0, 1, 2


def _frames(text: str) -> tuple[int, int]:
    try:
        a, b = text.split(":")
        return int(a), int(b)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--frames: expected START:END (e.g. 1001:1024), got {text!r}") from None


def _stages(text: str) -> list[str]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [n for n in names if n not in STAGES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"--stages: expected a comma list of {list(STAGES)}, got {text!r}")
    return names


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        if not (16 <= w <= 8192 and 16 <= h <= 8192):
            raise ValueError
        return w, h
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--size: expected WxH, 16 to 8192 pixels each (e.g. 1280x720), got {text!r}"
        ) from None


def _override(text: str):
    from .shot.overrides import OverrideError, parse_override

    try:
        return parse_override(text)
    except OverrideError as exc:
        raise argparse.ArgumentTypeError(f"--set: {exc}") from None


def _profile(text: str):
    from .shot.overrides import Override

    name = text.strip()
    if not name:
        raise argparse.ArgumentTypeError("--profile: expected a profile name, e.g. preview")
    return Override(("shot", "profile"), name, name, origin="--profile")


def _add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set",
        type=_override,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="change a shot key before validation (dotted key, TOML value: terms.ghost.friction=0.3, "
        "objects.0.temperature_c=60); repeatable",
    )
    p.add_argument(
        "--profile",
        type=_profile,
        action="append",
        dest="set",
        metavar="NAME",
        help="the shot's [profiles.NAME] (e.g. preview); the same as --set shot.profile=NAME",
    )


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="tallow",
        description="tallow: melting shots from shot file to caches, renders and USD/VDB.",
        epilog="Exit status: 0 success, 2 bad input, 1 failure during the run.",
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    c = sub.add_parser("check", help="validate shot files only (writes nothing)")
    c.add_argument("shots", nargs="+", type=Path, metavar="SHOT")
    _add_set(c)

    r = sub.add_parser("run", help="run a shot: simulate, render, export (stages selectable)")
    r.add_argument("shot", type=Path, metavar="SHOT")
    r.add_argument("--out", type=Path, help="run folder (default out/<shot name>/)")
    r.add_argument(
        "--frames",
        type=_frames,
        metavar="A:B",
        help="frames to produce (default: the shot's range); the simulation starts at the shot's first frame",
    )
    r.add_argument(
        "--stages",
        type=_stages,
        default=list(DEFAULT_STAGES),
        help=f"comma list of {','.join(STAGES)} (default: {','.join(DEFAULT_STAGES)}, those the shot enables)",
    )
    r.add_argument("--resume", action="store_true", help="continue the cache from its last complete frame")
    r.add_argument("--overwrite", action="store_true", help="replace a cache of a different shot version")
    r.add_argument("--arch", choices=["auto", "cpu", "gpu"], help="Taichi arch (default: the shot's, else auto)")
    _add_set(r)

    for name, stages, helptext in (
        ("render", "render", "render an existing cache to frames"),
        ("export", "usd,vdb", "export an existing cache to USD and VDB (and VTK: --stages vtk)"),
    ):
        e = sub.add_parser(name, help=helptext)
        e.add_argument("shot", type=Path, metavar="SHOT")
        e.add_argument("--out", type=Path, help="run folder (default out/<shot name>/)")
        e.add_argument("--frames", type=_frames, metavar="A:B")
        e.add_argument("--stages", type=_stages, default=stages.split(","), help=f"default {stages}")
        _add_set(e)

    from .batch.cli import add_parser as add_batch_parser  # argparse only: dask loads when a batch runs

    add_batch_parser(sub, _stages, _override)

    w = sub.add_parser("view", help="show a cache frame's particles (pyvista), or render them off-screen to a PNG")
    w.add_argument("cache", type=Path, metavar="CACHE_DIR")
    w.add_argument("--frame", type=int, metavar="F", help="the frame (default: the last on disk)")
    w.add_argument(
        "--color",
        default="temperature",
        metavar="ATTR",
        help="a scalar attribute of the cache (temperature, phase, split_level, density, ...) or speed, "
        "temperature_c (default temperature)",
    )
    w.add_argument("--screenshot", type=Path, metavar="PNG", help="render off-screen (no display needed) to PNG")
    w.add_argument("--size", type=_size, default=(1280, 720), metavar="WxH", help="window size (default 1280x720)")
    w.add_argument(
        "--shot", type=Path, metavar="SHOT", help="draw the shot's collider meshes (default: boundary particles)"
    )
    _add_compare_parsers(sub)

    i = sub.add_parser("info", help="describe a cache folder")
    i.add_argument("cache", type=Path, metavar="CACHE_DIR")
    i.add_argument("--json", action="store_true")

    v = sub.add_parser("validate", help="run validation cases against their references")
    v.add_argument("cases", nargs="*", metavar="CASE")
    v.add_argument("--list", action="store_true", help="list the cases")
    v.add_argument("--json", action="store_true", help="print one JSON list of results (with --list: of the cases)")
    v.add_argument("--quick", action="store_true", help="the small variants the test suite runs")
    v.add_argument("--arch", choices=["auto", "cpu", "gpu"], default="cpu")

    b = sub.add_parser("bench", help="benchmarks: print tables, write plots under out/bench/")
    b.add_argument(
        "what",
        choices=["solver", "render", "export", "thread", "control", "walls", "shots", "accuracy", "loops"],
        help="which benchmark",
    )
    b.add_argument(
        "shots",
        nargs="*",
        metavar="NAME",
        help="shots: the shots to run (default: the shipped hero shots); accuracy: the cases (default: all, and scaling)",
    )
    b.add_argument("--quick", action="store_true", help="accuracy: the small set the test suite runs")
    b.add_argument("--json", action="store_true", help="accuracy: print the report as one JSON object")
    b.add_argument("--frames", type=int, help="shots: only the first N frames of each")
    b.add_argument("--particles", type=int, default=100_000, help="render/export: particle count")
    b.add_argument(
        "--sizes",
        default="28k,28k-ghost,101k,28k-dfsph,101k-dfsph",
        help="dam-break runs: 28k, 28k-ghost, 101k (WCSPH), 28k-dfsph, 101k-dfsph; 28k-ghost-map, 28k-dfsph-map, 101k-dfsph-map (walls as a map)",
    )
    b.add_argument("--peer", choices=["none", "splishsplash"], default="none")
    b.add_argument(
        "--shot",
        type=Path,
        help="thread: the shot, run with its [terms.splitting] and without (default shots/thread.toml); "
        "control: with its [terms.path_control] / [terms.shape_control] and without (default shots/candle_path.toml); "
        "walls: how much of the melt that leaves the rim runs down the side (default shots/candle.toml)",
    )
    b.add_argument("--arch", choices=["auto", "cpu", "gpu"], default="auto")
    _add_set(b)
    b.add_argument("--out", type=Path, default=Path("out/bench"))
    return p


THRESHOLD_FLAGS = {  # flag -> [render.regression] key (pipeline/shot/render.py RegressionSpec)
    "--flip-warn": "flip_warn",
    "--flip-fail": "flip_fail",
    "--pixel-threshold": "pixel_threshold",
    "--over-warn": "over_warn",
    "--over-fail": "over_fail",
    "--max-fail": "max_fail",
}


def _add_compare_parsers(sub) -> None:
    c = sub.add_parser(
        "compare",
        help="compare a run's frames with approved ones (FLIP, RMSE, PSNR, ...): HTML, JSON and JUnit report",
        description="tallow compare NEW REFERENCE, or tallow compare SHOT --against DIR (renders what is missing "
        "first). Exit status: 0 every frame passes (warnings allowed), 1 some frame fails, 2 bad input.",
    )
    c.add_argument(
        "new",
        type=Path,
        metavar="NEW|SHOT",
        help="the new run (render, run or batch folder), or a shot file with --against",
    )
    c.add_argument("reference", type=Path, nargs="?", metavar="REFERENCE", help="the approved frames")
    c.add_argument(
        "--against", type=Path, metavar="DIR", help="SHOT form: the approved frames to compare the shot's run with"
    )
    c.add_argument("--out", type=Path, help="SHOT form: the run folder (default out/<shot name>/)")
    c.add_argument(
        "--shot", type=Path, help="NEW REFERENCE form: take the thresholds from this shot's [render.regression]"
    )
    c.add_argument(
        "--report", type=Path, help="report folder (default out/compare/<name>/); never inside the reference"
    )
    c.add_argument("--frames", type=_frames, metavar="A:B", help="compare only these frames")
    c.add_argument("--jobs", type=int, help="worker processes (default: the CPU count)")
    c.add_argument("--json", action="store_true", help="print the report's JSON on stdout")
    for flag, key in THRESHOLD_FLAGS.items():
        c.add_argument(flag, type=float, dest=key, metavar="X", help=f"override [render.regression] {key}")
    _add_set(c)

    a = sub.add_parser(
        "approve",
        help="promote a run's frames to a reference folder, with a record (never overwrites silently)",
    )
    a.add_argument(
        "run", type=Path, metavar="RUN", help="the run (render, run or batch folder) whose frames to approve"
    )
    a.add_argument("--into", type=Path, required=True, metavar="DIR", help="the reference folder")
    a.add_argument("--replace", action="store_true", help="replace approved frames whose content differs")


def main(argv: list[str] | None = None) -> int:
    """Run one command; its exit status (see the module docstring; 1 when stdout closed early)."""
    runtime.quiet_taichi_import()  # Taichi's banner to stderr, whichever module imports taichi first
    try:
        try:
            return _dispatch(argv)
        finally:
            sys.stdout.flush()  # a closed pipe shows here, inside the try, not at interpreter exit
    except BrokenPipeError:
        # the reader has gone (`| head`): Python's last flush at exit must find somewhere to write
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return EXIT_FAILURE


def _dispatch(argv: list[str] | None) -> int:
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command line, for records and reports
    logging.basicConfig(level=logging.INFO, format="%(message)s", stream=sys.stderr)
    # a run log on a disk that fills up loses its last lines; the command's own message says why it
    # stopped, without the logging module's traceback for every line it could not write
    logging.raiseExceptions = False
    try:
        return {
            "check": cmd_check,
            "run": cmd_run,
            "render": cmd_run,
            "export": cmd_run,
            "info": cmd_info,
            "view": cmd_view,
            "validate": cmd_validate,
            "bench": cmd_bench,
            "batch": cmd_batch,
            "compare": cmd_compare,
            "approve": cmd_approve,
        }[args.command](args)
    except (ShotError, BadInput, CacheError) as exc:
        print(f"tallow: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except StageUnavailable as exc:
        print(f"tallow: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    except (RunFailure, WriteFailed) as exc:  # WriteFailed: a full or read-only disk, one line, no traceback
        print(f"tallow: run failed: {exc}", file=sys.stderr)
        return EXIT_FAILURE


def cmd_check(args) -> int:
    status = EXIT_OK
    for path in args.shots:
        # the set-up rules `run` applies (meshes, seeding, sizes), to the shot and each other profile
        shot, problems = check_shot(path, args.set)
        if problems:
            status = EXIT_BAD_INPUT
            for problem in problems:
                print(f"bad  {problem}", file=sys.stderr)
            continue
        print(
            f"ok   {path}  ({shot.name}, frames {shot.spec.shot.frames[0]}-{shot.spec.shot.frames[1]}, "
            f"terms: {', '.join(shot.spec.terms.enabled()) or 'none'})"
        )
    return status


def cmd_run(args) -> int:
    shot = load_shot(args.shot, args.set)  # nothing is written before the whole shot (and --set) validates
    start, end = shot.spec.shot.frames
    frames = args.frames or (start, end)
    if not (start <= frames[0] <= frames[1] <= end):
        raise BadInput(f"--frames: expected a range inside the shot's {start}:{end}, got {frames[0]}:{frames[1]}")
    dirs = RunDirs(args.out or Path("out") / shot.run_name)
    _check_run_folder(dirs, "--out" if args.out else "the run folder")
    stages = [s for s in STAGES if s in args.stages]  # canonical order
    if "simulate" in stages:
        preflight(shot)  # what the solver would refuse at set-up, refused before anything is written
        _check_cache_version(dirs, shot.hash, getattr(args, "resume", False), getattr(args, "overwrite", False))
    for name in stages:  # fail before writing anything if a stage is missing
        from .stages import stage_function

        stage_function(name)
    if "simulate" not in stages and not (dirs.cache / "manifest.json").exists():
        raise BadInput(f"{dirs.cache}: no cache to read; run the simulate stage first")
    if "simulate" not in stages:
        CacheReader(dirs.cache)  # a malformed manifest or a format this tallow cannot read: before the log
    options = RunOptions(
        frames=frames,
        resume=getattr(args, "resume", False),
        overwrite=getattr(args, "overwrite", False),
        arch=getattr(args, "arch", None) or shot.spec.shot.arch,
        progress=_progress_printer(),
    )
    try:
        logfile = setup_run_log(dirs, shot.name)
        log.info(
            "shot %s (%s), hash %s, stages %s, frames %d-%d",
            shot.name,
            shot.path,
            shot.hash[:12],
            ",".join(stages),
            *frames,
        )
        try:
            results = run_stages(shot, dirs, stages, options)
        finally:
            options.progress.close()
    except OSError as exc:  # a write the stages did not name (the lock, the log, a scratch file)
        if isinstance(exc, WriteFailed) or exc.errno not in DISK_ERRNOS:
            raise
        raise WriteFailed(exc.filename or dirs.root, exc) from None
    print(json.dumps({"shot": shot.name, "out": str(dirs.root), "log": str(logfile), "stages": results}, indent=2))
    return EXIT_OK


def _check_run_folder(dirs: RunDirs, what: str) -> None:
    """The run folder and its stage folders are folders (or can be made): refused before writing."""
    root = dirs.root
    for p in (root, *root.parents):
        if p.exists() or p.is_symlink():
            if not p.is_dir():
                where = "" if p == root else f" ({p} is a file)"
                raise BadInput(f"{what} {root}: expected a folder or a path where one can be made, got a file{where}")
            if not os.access(p, os.W_OK | os.X_OK):
                raise BadInput(f"{what} {root}: expected a folder this user can write to ({p} is not writable)")
            break
    for sub in (dirs.cache, dirs.render, dirs.usd, dirs.vdb, dirs.vtk, dirs.logs):
        if (sub.exists() or sub.is_symlink()) and not sub.is_dir():
            raise BadInput(f"{what} {root}: expected {sub} to be a folder, got a file")


def _check_cache_version(dirs: RunDirs, shot_hash: str, resume: bool, overwrite: bool) -> None:
    """The refusals of the simulate stage and CacheWriter (pipeline/cache/writer.py) for a cache of
    another shot version, made before the run writes its log or builds the simulation."""
    manifest = dirs.cache / "manifest.json"
    if not manifest.is_file():
        return
    try:
        old_hash = json.loads(manifest.read_text())["shot"]["hash"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        if overwrite and not resume:
            return
        raise CacheError(f"{manifest}: unreadable manifest ({exc}); pass --overwrite to replace it") from None
    if resume and old_hash != shot_hash:
        raise CacheError(f"{dirs.cache}: --resume needs a cache of this shot version (hash differs)")
    if resume:
        CacheReader(dirs.cache)  # a cache format this tallow cannot read (CacheVersionError) goes on no further
    if old_hash != shot_hash and not overwrite:
        raise CacheError(
            f"{dirs.cache}: holds a run of another shot version (hash {str(old_hash)[:12]}, this shot "
            f"{shot_hash[:12]}); use --overwrite to replace it or choose another --out"
        )


def _progress_printer():
    """A progress callback: a rich bar on a terminal, plain log lines otherwise."""
    if sys.stderr.isatty():
        from .progress import RichProgress

        return RichProgress()
    from .progress import PlainProgress

    return PlainProgress()


def cmd_info(args) -> int:
    """Describe a cache, every frame validated: the last valid frame, the damaged and the missing ones."""
    reader = CacheReader(args.cache)
    m = reader.manifest
    scan = reader.scan()
    info = {
        "folder": str(args.cache),
        "shot": m.shot_name,
        "hash": m.shot_hash[:12],
        "status": m.status,
        "code_version": m.code_version,
        "fps": m.fps,
        "frame_range": [m.frame_start, m.frame_end],
        "frames_on_disk": len(scan.on_disk),
        "last_valid_frame": scan.last_valid,  # the end of the unbroken run of valid frames from the start
        "damaged_frames": {str(f): problem for f, problem in scan.damaged.items()},
        "missing_frames": scan.missing,
        "attributes": [f"{a.name} {a.dtype}{list(a.shape) or ''} [{a.unit}]" for a in m.attributes],
        "stats": m.stats,
    }
    if scan.valid:
        with reader.frame(scan.valid[-1], validate=False) as f:  # validated by the scan
            info["particles_last_frame"] = f.count
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        for k, v in info.items():
            if k == "damaged_frames":
                v = "none" if not v else "".join(f"\n{'':>22}{f}: {problem}" for f, problem in v.items())
            print(f"{k:>20}: {v}")
    return EXIT_OK


def cmd_view(args) -> int:
    """One frame in a pyvista window, or off-screen to --screenshot; prints what was drawn (JSON)."""
    shot = load_shot(args.shot) if args.shot else None
    from render.view import view  # pyvista and VTK load here only

    info = view(args.cache, args.frame, args.color, args.screenshot, args.size, shot)
    if args.screenshot is not None:
        print(json.dumps(info, indent=2))
    return EXIT_OK


def cmd_validate(args) -> int:
    from .validation.cli import run_cli

    if args.list and args.json:  # run_cli's --list prints a table
        from .validation.registry import CASES

        print(json.dumps([{"case": n, "description": c.description} for n, c in CASES.items()], indent=2))
        return EXIT_OK
    return run_cli(args)


def cmd_batch(args) -> int:
    from .batch.cli import run_cli

    return run_cli(args)


def _command_line(args) -> str:
    import shlex

    return shlex.join(["tallow", *map(str, args.argv)])


def cmd_compare(args) -> int:
    """Frames against approved frames; the report (HTML, JSON, JUnit) under --report."""
    from pipeline.shot.render import RegressionSpec
    from render.compare.core import compare_folders
    from render.compare.metrics import Thresholds
    from render.compare.report import summary_lines, write_report

    if (args.against is None) == (args.reference is None):
        raise BadInput("compare: expected NEW REFERENCE, or SHOT --against DIR")
    if args.jobs is not None and args.jobs < 1:
        raise BadInput(f"--jobs: expected a whole number of processes >= 1, got {args.jobs}")
    shot = None
    if args.against is not None:
        shot = load_shot(args.new, args.set)
        new_root = _render_missing(shot, args)
        reference, name = args.against, shot.run_name
    else:
        if args.set:
            raise BadInput("compare: --set and --profile change a shot: use them with SHOT --against DIR")
        if args.out:
            raise BadInput("compare: --out names the run folder of SHOT --against DIR")
        shot = load_shot(args.shot) if args.shot else None
        new_root, reference = args.new, args.reference
        base = Path(os.path.abspath(new_root))
        name = (base.parent if base.name == "render" else base).name
    given = {key: getattr(args, key) for key in THRESHOLD_FLAGS.values() if getattr(args, key) is not None}
    base_spec = shot.spec.render.regression if shot else RegressionSpec()
    try:
        spec = RegressionSpec.model_validate({**base_spec.model_dump(), **given})
    except ValueError as exc:
        flags = {v: k for k, v in THRESHOLD_FLAGS.items()}
        problems = "; ".join(
            f"{flags.get(str(e['loc'][0]) if e['loc'] else '', 'thresholds')}: {e['msg']}"
            for e in getattr(exc, "errors", lambda: [])()
        )
        raise BadInput(f"compare thresholds: {problems or exc}") from None
    report_dir = args.report or Path("out") / "compare" / name
    _clear_old_report(report_dir)
    result = compare_folders(
        new_root, reference, report_dir, Thresholds.from_spec(spec), frames=args.frames, jobs=args.jobs
    )
    paths = write_report(result, report_dir, _command_line(args), __version__)
    if args.json:
        print(paths["json"].read_text(), end="")
    else:
        print("\n".join(summary_lines(result)))
    print(
        f"compare: {result.status}: report {paths['html']} (JSON {paths['json']}, JUnit {paths['junit']}); "
        f"{sum(len(m.frames) for m in result.members)} frames in {result.seconds:.1f} s",
        file=sys.stderr,
    )
    return result.exit_status


def _clear_old_report(report_dir: Path) -> None:
    """A folder that holds an earlier report loses that report's pictures (nothing else is removed)."""
    import shutil

    if (report_dir / "report.json").is_file() and (report_dir / "images").is_dir():
        shutil.rmtree(report_dir / "images")


def _render_missing(shot, args) -> Path:
    """SHOT form: the run folder's render/ with every frame the reference has, rendering (and
    simulating, when the cache lacks them) the missing ones first. Frames already there are used as
    they are."""
    from render.compare.frames import discover

    sets = discover(args.against, "--against")
    if len(sets) != 1:
        raise BadInput(
            f"--against {args.against}: holds {len(sets)} members (a wedge); compare the batch folder "
            "with NEW REFERENCE instead"
        )
    ref = next(iter(sets.values()))
    wanted = sorted(f for f in ref.frames if args.frames is None or args.frames[0] <= f <= args.frames[1])
    start, end = shot.spec.shot.frames
    outside = [f for f in wanted if not start <= f <= end]
    if outside:
        raise BadInput(f"--against {args.against}: frame {outside[0]} is outside the shot's frames {start}:{end}")
    dirs = RunDirs(args.out or Path("out") / shot.run_name)
    _check_run_folder(dirs, "--out" if args.out else "the run folder")
    from render.output import frame_path

    missing = [
        f for f in wanted if any(not frame_path(dirs.render, shot.name, f, ext).is_file() for ext in ref.frames[f])
    ]
    if not missing:
        return dirs.render
    lo, hi = missing[0], missing[-1]
    cached = False
    if (dirs.cache / "manifest.json").is_file():
        reader = CacheReader(dirs.cache)
        cached = reader.manifest.shot_hash == shot.hash and set(range(lo, hi + 1)) <= set(reader.scan().valid)
    stages = ["render"]
    resume = False
    if not cached:
        preflight(shot)
        _check_cache_version(dirs, shot.hash, False, False)
        resume = (dirs.cache / "manifest.json").is_file()
        stages = ["simulate", "render"]
    options = RunOptions(frames=(lo, hi), resume=resume, arch=shot.spec.shot.arch, progress=_progress_printer())
    setup_run_log(dirs, shot.name)
    log.info("compare: rendering frames %d-%d of %s (stages %s) before comparing", lo, hi, shot.name, ",".join(stages))
    try:
        run_stages(shot, dirs, stages, options)
    finally:
        options.progress.close()
    return dirs.render


def cmd_approve(args) -> int:
    from render.compare.approve import approve

    entry = approve(args.run, args.into, replace=args.replace, command=_command_line(args), version=__version__)
    print(
        f"approved {len(entry['written'])} file(s) into {args.into} ({len(entry['replaced'])} replaced); "
        f"record {args.into / 'approved.json'}"
    )
    return EXIT_OK


SHOT_BENCHES = ("solver", "thread", "control", "walls", "shots")  # the benchmarks that take --set


def cmd_bench(args) -> int:
    import importlib

    module = {
        "solver": "pipeline.bench.solver",
        "render": "render.bench",
        "export": "render.export.bench",
        "thread": "pipeline.bench.thread",
        "control": "pipeline.bench.control",
        "walls": "pipeline.bench.walls",
        "shots": "pipeline.bench.shots",
        "accuracy": "pipeline.validation.accuracy",
        "loops": "pipeline.bench.loops",
    }[args.what]
    if args.set and args.what not in SHOT_BENCHES:
        given = ", ".join(ov.described for ov in args.set)
        raise BadInput(
            f"bench {args.what}: {given}: --set and --profile change a shot, and only "
            f"{', '.join(SHOT_BENCHES)} run shots"
        )
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name and module.startswith(exc.name):
            raise StageUnavailable(f"bench {args.what}: not available in this build ({module} is missing)") from None
        raise
    return mod.run_cli(args)


if __name__ == "__main__":
    sys.exit(main())
