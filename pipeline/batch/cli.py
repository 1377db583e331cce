"""`tallow batch SHOT... [--set K=V]... [--wedge K=V1,V2,...]... [--scheduler ADDRESS] [--workers N]`.

Exit status: 0 every member done (or complete already), 1 a task failed during its run, 2 bad
input only (the members with it wrote nothing; the others ran), 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import uuid
from pathlib import Path

from ..errors import BadInput
from ..stages import DEFAULT_STAGES, STAGES, RunDirs, lock_run, unlock_run
from .plan import member_tasks, parse_wedge, plan_members

EXIT_OK, EXIT_FAILURE, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130
DEFAULT_CHUNK = 8


def _wedge(text: str):
    from ..shot.overrides import OverrideError

    try:
        return parse_wedge(text)
    except OverrideError as exc:
        raise argparse.ArgumentTypeError(f"--wedge: {exc}") from None


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number of at least 1, got {text!r}")
    return n


def add_parser(sub, stages_type, override_type) -> None:
    b = sub.add_parser(
        "batch",
        help="run many shots and wedges as tasks on a Dask cluster (local by default)",
        description="Each shot x wedge combination is simulated in one task; render and VDB run per frame "
        "chunk as soon as those frames are in the cache, USD once over the range. Outputs go to "
        "OUT/<shot>/<wedge values>/; a summary table and a contact sheet across the wedge at the end.",
    )
    b.add_argument("shots", nargs="+", type=Path, metavar="SHOT")
    b.add_argument(
        "--set", type=override_type, action="append", default=[], metavar="KEY=VALUE", help="as for `tallow run`"
    )
    b.add_argument(
        "--wedge",
        type=_wedge,
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="one member per value (TOML values, commas inside [..] stay); several --wedge: every combination",
    )
    b.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler (default: a local cluster)")
    b.add_argument("--workers", type=_positive, metavar="N", help="local worker processes (default: one per core)")
    b.add_argument("--out", type=Path, default=Path("out"), help="batch folder (default out/): OUT/<shot>/<wedge>/")
    b.add_argument(
        "--stages",
        type=stages_type,
        default=list(DEFAULT_STAGES),
        help=f"comma list of {','.join(STAGES)} (default: {','.join(DEFAULT_STAGES)}, those the shot enables)",
    )
    b.add_argument(
        "--chunk", type=_positive, default=DEFAULT_CHUNK, help=f"frames per render/VDB task ({DEFAULT_CHUNK})"
    )
    b.add_argument("--arch", choices=["auto", "cpu", "gpu"], help="Taichi arch (default: the shot's)")
    b.add_argument("--overwrite", action="store_true", help="replace caches of another shot version")
    b.add_argument("--sheet-frame", type=int, metavar="FRAME", help="the frame of the wedge sheet (default: the last)")
    b.add_argument("--json", action="store_true", help="print the summary as one JSON document")


def run_cli(args) -> int:
    from .report import format_table, summarise, wedge_sheet

    if args.scheduler and args.workers:
        raise BadInput("--workers: sizes the local cluster only; a --scheduler's cluster has its own workers")
    members = plan_members(args.shots, args.set, args.wedge, args.out, args.stages, args.overwrite)
    for m in members:
        if m.problem is not None:
            print(
                f"tallow batch: {m.name}: bad input:\n  {m.problem.replace(chr(10), chr(10) + '  ')}", file=sys.stderr
            )
    locked = []
    try:
        for m in members:
            if m.problem is None:
                try:
                    lock_run(RunDirs(m.root))  # this process holds each run folder while the batch works in it
                    locked.append(m)
                except (BadInput, OSError) as exc:
                    m.problem = str(exc)
        runs, interrupted, sheets = {}, False, []
        if locked:
            runs, interrupted = _run(args, members)
            for shot_path in dict.fromkeys(m.shot_path for m in members):
                group = [m for m in members if m.shot_path == shot_path and m.shot is not None]
                if args.wedge and group:
                    frame = args.sheet_frame
                    name = group[0].shot.name
                    label = frame if frame is not None else group[0].frames[1]
                    sheet = wedge_sheet(group, frame, args.out / name / f"{name}.wedge.{label}.png")
                    if sheet is not None:
                        sheets.append(str(sheet))
    finally:
        for m in locked:
            unlock_run(RunDirs(m.root))
    rows = summarise(members, runs)
    if args.json:
        print(json.dumps({"members": [r.to_json() for r in rows], "wedge_sheets": sheets}, indent=2))
    else:
        print(format_table(rows))
        for s in sheets:
            print(f"wedge sheet: {s}")
    if interrupted:
        return EXIT_INTERRUPTED
    if any(r.status in ("failed", "cancelled") for r in rows):
        return EXIT_FAILURE
    return EXIT_BAD_INPUT if any(r.status == "bad input" for r in rows) else EXIT_OK


def _run(args, members) -> tuple[dict, bool]:
    """Start the cluster, run every member's tasks, close the cluster; (runs, interrupted)."""
    from .cluster import dashboard_available, open_cluster
    from .display import Display
    from .driver import Batch

    batch_id = uuid.uuid4().hex[:12]
    tasks = {
        i: member_tasks(m, batch_id, args.chunk, args.arch, args.overwrite)
        for i, m in enumerate(members)
        if m.problem is None
    }
    cluster = open_cluster(args.scheduler, args.workers)
    print(f"tallow batch: {cluster.note}", file=sys.stderr)
    if cluster.dashboard:
        print(f"tallow batch: dashboard {cluster.dashboard}", file=sys.stderr)
    elif args.scheduler is None and not dashboard_available():
        print("tallow batch: no dashboard (it needs bokeh: pip install 'tallow[dashboard]')", file=sys.stderr)
    display = Display()
    batch = Batch(cluster, members, tasks, batch_id, display)
    interrupted = False
    previous = signal.signal(signal.SIGTERM, _interrupt)  # a farm's kill: the same clean stop as Ctrl-C
    try:
        try:
            batch.run()
        except KeyboardInterrupt:
            interrupted = True
            display.say("tallow batch: interrupted: cancelling the running tasks, closing the cluster")
            batch.cancel()
    finally:
        signal.signal(signal.SIGTERM, previous)
        display.close()
        cluster.close()
    return batch.runs, interrupted


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt
