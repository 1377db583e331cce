"""What a worker runs: one stage of one member over a frame range (`run_task`).

The worker loads the shot itself (path and --set/--wedge overrides; the hash must be the one the
batch planned with), writes the task's log under the run's `logs/`, skips the task when its
outputs are complete (records.py), and reports progress as Dask events on the batch's topic.
A failure raises `TaskFailed` with the message, the log's path and its last lines; Dask marks
the task erred and the batch goes on with the tasks that do not need it.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from ..cache import CacheError, CacheReader
from ..errors import BadInput
from ..shot import LoadedShot, ShotError, load_shot
from ..stages import RunDirs, RunOptions, stage_function
from . import records
from .plan import TaskSpec

log = logging.getLogger("tallow")
LOG_TAIL_LINES = 20
CANCEL_POLL_S = 1.0  # how often a running task asks whether the batch was cancelled
TASK_KEY_PREFIX = "tallow-"  # the Dask keys of a batch's tasks (driver.py)


def progress_topic(batch_id: str) -> str:
    return f"tallow-batch-{batch_id}"


def cancel_event_name(batch_id: str) -> str:
    return f"tallow-batch-{batch_id}-cancel"


class TaskFailed(Exception):
    """A task that did not complete: message, its log file, the log's last lines, bad input or not."""

    def __init__(self, message: str, log_path: str, log_tail: str, bad_input: bool, start: float, end: float):
        super().__init__(message, log_path, log_tail, bad_input, start, end)
        self.message, self.log_path, self.log_tail, self.bad_input = message, log_path, log_tail, bad_input
        self.start, self.end = start, end

    def __str__(self) -> str:
        return self.message


class TaskCancelled(Exception):
    """The batch was cancelled (Ctrl-C) while this task ran."""


class _Reporter:
    """The stages' progress callback: a Dask event per call; raises TaskCancelled once the batch's
    cancel event is set (checked at most every CANCEL_POLL_S)."""

    def __init__(self, spec: TaskSpec):
        self.spec = spec
        self.worker, self.cancel = None, None
        try:
            from distributed import Event, get_worker

            self.worker = get_worker()
            self.cancel = Event(cancel_event_name(spec.batch_id))
        except (ImportError, ValueError):  # run outside a Dask worker: no events, no cancel
            pass
        self._polled = 0.0

    def check_cancelled(self) -> None:
        if self.cancel is not None and self.cancel.is_set():
            raise TaskCancelled(f"{self.spec.member} {self.spec.name}: cancelled")

    def send(self, **msg) -> None:
        if self.worker is not None:
            self.worker.log_event(
                progress_topic(self.spec.batch_id),
                {"member": self.spec.member, "task": self.spec.name, "time": time.time(), **msg},
            )

    def __call__(self, stage: str, done: int, total: int, detail: str = "") -> None:
        a, b = self.spec.frames
        frame = b - total + done if self.spec.kind == "simulate" else a + done - 1  # the frame just completed
        self.send(event="progress", done=done, total=total, frame=frame)
        now = time.monotonic()
        if now - self._polled > CANCEL_POLL_S:
            self._polled = now
            self.check_cancelled()


@contextmanager
def _task_log(dirs: RunDirs, spec: TaskSpec):
    """The task's log file; only this thread's records go into it."""
    dirs.logs.mkdir(parents=True, exist_ok=True)
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = dirs.logs / f"batch.{spec.kind}.{spec.frames[0]}-{spec.frames[1]}.{stamp}.log"
    handler = logging.FileHandler(path)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    me = threading.get_ident()
    handler.addFilter(lambda record: record.thread == me)
    log.addHandler(handler)
    level = log.level
    log.setLevel(logging.INFO)
    try:
        yield path
    finally:
        log.removeHandler(handler)
        log.setLevel(level)
        handler.close()


def _tail(path: Path) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-LOG_TAIL_LINES:])
    except OSError:
        return ""


def _ours_failed(record: logging.LogRecord) -> bool:
    """False for Dask's "Compute Failed" record of a tallow task (the batch reports it, with its log)."""
    args = record.args if isinstance(record.args, tuple) else ()
    return not (str(record.msg).startswith("Compute Failed") and args and str(args[0]).startswith(TASK_KEY_PREFIX))


def run_task(spec: TaskSpec) -> dict:
    """Run one task; its result {status: done | skipped, wall_s, log, frames, ...} or TaskFailed."""
    from solver import runtime

    runtime.quiet_taichi_import()  # a worker's stdout is the batch's: Taichi's banner goes to stderr
    worker_log = logging.getLogger("distributed.worker")
    if _ours_failed not in worker_log.filters:
        worker_log.addFilter(_ours_failed)
    t0 = time.time()
    dirs = RunDirs(Path(spec.root))
    reporter = _Reporter(spec)
    with _task_log(dirs, spec) as logfile:
        log.info("batch task %s %s on %s: frames %d-%d", spec.member, spec.name, _where(), *spec.frames)
        reporter.check_cancelled()  # queued when the batch was cancelled
        reporter.send(event="start", log=str(logfile))
        try:
            shot = load_shot(spec.shot_path, spec.overrides)
            if shot.hash != spec.shot_hash:
                raise BadInput(f"{spec.shot_path}: the shot (or a file it names) changed after the batch was planned")
            result = _RUNNERS[spec.kind](shot, dirs, spec, reporter)
        except TaskCancelled:
            raise
        except Exception as exc:
            bad = isinstance(exc, ShotError | BadInput | CacheError)
            log.exception("batch task %s %s failed: %s", spec.member, spec.name, exc)
            message = f"{spec.name}: {exc}"
            raise TaskFailed(message, str(logfile), _tail(logfile), bad, t0, time.time()) from None
        result.update(log=str(logfile), start=t0, end=time.time(), wall_s=round(time.time() - t0, 3))
        log.info("batch task %s %s: %s in %.1f s", spec.member, spec.name, result["status"], result["wall_s"])
        return result


def _where() -> str:
    import os
    import socket

    return f"{socket.gethostname()} pid {os.getpid()}"


def _options(spec: TaskSpec, reporter, **kw) -> RunOptions:
    return RunOptions(frames=spec.frames, arch=spec.arch, progress=reporter, **kw)


# ---------------------------------------------------------------- one function per task kind
def _simulate(shot: LoadedShot, dirs: RunDirs, spec: TaskSpec, reporter) -> dict:
    start, end = spec.frames
    resume = False
    if (dirs.cache / "manifest.json").is_file():
        try:
            reader = CacheReader(dirs.cache)
        except CacheError:
            if not spec.overwrite:
                raise
            reader = None  # an unreadable manifest, replaced with --overwrite
        if reader is not None and reader.manifest.shot_hash == shot.hash:
            last = reader.last_complete_frame()
            if last == end:
                log.info("simulate: %s is complete (frames %d-%d valid): skipped", dirs.cache, start, end)
                return {"status": "skipped", "frames": end - start + 1}
            resume = True  # the cache's resume rules: restart after the last valid frame
    try:
        figures = stage_function("simulate")(
            shot, dirs, _options(spec, reporter, resume=resume, overwrite=spec.overwrite)
        )
    finally:
        if "taichi" in sys.modules:  # the next simulation in this worker starts a fresh Taichi program, as a run does
            from solver import runtime

            runtime.reset()
    return {"status": "done", "frames": end - start + 1, "resumed": resume, "figures": figures}


def _stage_outputs(shot: LoadedShot, dirs: RunDirs, kind: str, frames: tuple[int, int]) -> list[Path]:
    if kind == "usd":
        return sorted(p for p in dirs.usd.rglob(f"{shot.name}.*usdc"))
    if kind == "vtk":
        return sorted([*dirs.vtk.glob(f"{shot.name}.*.vtp"), dirs.vtk / f"{shot.name}.pvd"])
    folder = dirs.render if kind == "render" else dirs.vdb
    return sorted(p for f in range(frames[0], frames[1] + 1) for p in folder.glob(f"{shot.name}.{f:04d}.*"))


def _export(shot: LoadedShot, dirs: RunDirs, spec: TaskSpec, reporter) -> dict:
    """render / vdb over a frame chunk, usd and vtk over the whole range."""
    inputs = records.cache_inputs(dirs.root, spec.frames)
    record = records.record_path(dirs.root, spec.kind, spec.frames)
    if records.is_done(record, shot.hash, inputs):
        log.info("%s: outputs complete (%s): skipped", spec.name, record)
        return {"status": "skipped", "frames": spec.frames[1] - spec.frames[0] + 1}
    extra = {"contact_sheet": False} if spec.kind == "render" else {}  # the sheet task makes the run's sheet
    figures = stage_function(spec.kind)(shot, dirs, _options(spec, reporter, extra=extra))
    records.write_record(record, shot.hash, inputs, _stage_outputs(shot, dirs, spec.kind, spec.frames))
    return {"status": "done", "frames": spec.frames[1] - spec.frames[0] + 1, "figures": figures}


def _sheet(shot: LoadedShot, dirs: RunDirs, spec: TaskSpec, reporter) -> dict:
    """The run's contact sheet over every frame, as `render_stage` makes it in one process."""
    from render.output import contact_sheet, frame_path

    out = shot.spec.render.output
    written = [(f, frame_path(dirs.render, shot.name, f, "png")) for f in range(spec.frames[0], spec.frames[1] + 1)]
    record = records.record_path(dirs.root, spec.kind, spec.frames)
    inputs = [p for _, p in written]
    if records.is_done(record, shot.hash, inputs):
        return {"status": "skipped", "frames": len(written)}
    sheet = contact_sheet(
        written, dirs.render / f"{shot.name}.contact_sheet.png", out.contact_sheet_columns, out.contact_sheet_max_frames
    )
    records.write_record(record, shot.hash, inputs, [sheet])
    return {"status": "done", "frames": len(written), "figures": {"contact_sheet": str(sheet)}}


_RUNNERS = {"simulate": _simulate, "render": _export, "usd": _export, "vdb": _export, "vtk": _export, "sheet": _sheet}
