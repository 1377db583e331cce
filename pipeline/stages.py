"""Stages: the only place where the solver and the render/export side meet (through the cache).

Each stage reads the validated shot and the run's folders; the simulate stage writes the cache,
every other stage reads it. Stages import their implementation lazily so that `tallow check`
and `tallow info` never load taichi or GL.
"""

from __future__ import annotations

import atexit
import importlib
import json
import logging
import os
import socket
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from .errors import BadInput, RunFailure, StageUnavailable  # noqa: F401  (re-exported: solver and render import them from here)
from .shot import LoadedShot

log = logging.getLogger("tallow")


@dataclass(frozen=True)
class RunDirs:
    root: Path

    @property
    def cache(self) -> Path:
        return self.root / "cache"

    @property
    def render(self) -> Path:
        return self.root / "render"

    @property
    def usd(self) -> Path:
        return self.root / "usd"

    @property
    def vdb(self) -> Path:
        return self.root / "vdb"

    @property
    def vtk(self) -> Path:
        return self.root / "vtk"

    @property
    def logs(self) -> Path:
        return self.root / "logs"


@dataclass(frozen=True)
class RunOptions:
    frames: tuple[int, int]  # frames to produce; the simulation always starts at the shot's first
    resume: bool = False
    overwrite: bool = False
    arch: str = "auto"
    progress: object = None  # a callable(stage, done, total, detail) or None
    extra: dict = field(default_factory=dict)


# name -> (module, function). A stage function is f(shot, dirs, options) -> dict of figures.
STAGES: dict[str, tuple[str, str]] = {
    "simulate": ("solver.simulate", "simulate_stage"),
    "render": ("render.stage", "render_stage"),
    "usd": ("render.export.usd_points", "usd_stage"),
    "vdb": ("render.export.vdb_volume", "vdb_stage"),
    "vtk": ("render.export.vtk_series", "vtk_stage"),
}
# what `run` and `batch` do unless --stages says otherwise; vtk (ParaView / pyvista) runs when named
DEFAULT_STAGES = ("simulate", "render", "usd", "vdb")


def stage_function(name: str):
    module, func = STAGES[name]
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name and (exc.name == module or module.startswith(exc.name + ".")):
            raise StageUnavailable(f"stage {name!r}: not available in this build ({module} is missing)") from None
        raise
    return getattr(mod, func)


def stage_enabled(shot: LoadedShot, name: str) -> bool:
    spec = shot.spec
    return {
        "simulate": True,
        "render": spec.render.enabled,
        "usd": spec.export.usd.enabled,
        "vdb": spec.export.vdb.enabled,
        "vtk": spec.export.vtk.enabled,
    }[name]


def run_stages(shot: LoadedShot, dirs: RunDirs, stages: list[str], options: RunOptions) -> dict[str, dict]:
    """Run the stages in order under the run folder's lock (taken here unless `setup_run_log` took it)."""
    lock = lock_run(dirs)
    _log_recovered(lock)
    try:
        return _run_stages(shot, dirs, stages, options)
    finally:
        unlock_run(dirs)


def _run_stages(shot: LoadedShot, dirs: RunDirs, stages: list[str], options: RunOptions) -> dict[str, dict]:
    results: dict[str, dict] = {}
    for name in stages:
        if not stage_enabled(shot, name):
            log.info("stage %s: switched off in the shot", name)
            continue
        func = stage_function(name)
        t0 = time.perf_counter()
        log.info("stage %s: start", name)
        results[name] = func(shot, dirs, options) or {}
        results[name]["wall_s"] = round(time.perf_counter() - t0, 3)
        log.info(
            "stage %s: done in %.1f s %s",
            name,
            results[name]["wall_s"],
            {k: v for k, v in results[name].items() if k != "wall_s"},
        )
    return results


def setup_run_log(dirs: RunDirs, shot_name: str) -> Path:
    """The run's log file; takes the run folder's lock first (a run's first write to its folder),
    which `run_stages` gives back when the stages end."""
    lock = lock_run(dirs)
    dirs.logs.mkdir(parents=True, exist_ok=True)
    path = dirs.logs / f"{shot_name}.{time.strftime('%Y%m%d-%H%M%S')}.log"
    handler = logging.FileHandler(path)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.info("tallow run: %s", " ".join(sys.argv))
    _log_recovered(lock)
    return path


# ---------------------------------------------------------------- the run folder's lock
LOCK_NAME = ".lock"


class RunLocked(BadInput):
    """Another tallow run holds the run folder's lock (exit status 2): the message names lock and holder."""


def _process_start(pid: int) -> str | None:
    """The process's start time in clock ticks since boot (Linux), to tell a reused pid; None if unknown."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[-1].split()
    return fields[19] if len(fields) > 19 else None


def _alive(holder: dict) -> bool:
    """Whether the lock's holder may still run: True unless its pid on this host is provably gone."""
    pid, host = holder.get("pid"), holder.get("host")
    if not isinstance(pid, int) or pid <= 0 or host != socket.gethostname():
        return True  # an unreadable lock or another machine's: not ours to judge
    if pid == os.getpid():
        return False  # this process does not hold it (see _HELD): a killed run whose pid came back
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass  # another user's process: alive
    started = holder.get("process_start")
    return started is None or _process_start(pid) in (None, started)


def _read_holder(path: Path) -> dict | None:
    """The lock file's holder (pid, host, command, started); None if the file is gone."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return None
    except OSError as exc:
        return {"unreadable": str(exc)}
    try:
        holder = json.loads(text)
    except ValueError:
        holder = None
    return holder if isinstance(holder, dict) else {"unreadable": text[:200] or "empty (a run starting?)"}


def _describe(holder: dict) -> str:
    if "unreadable" in holder:
        return f"an unknown run (the lock reads {holder['unreadable']!r})"
    return (
        f"pid {holder.get('pid')} on host {holder.get('host')} "
        f"(`{holder.get('command', '?')}`, since {holder.get('started', '?')})"
    )


@dataclass
class RunLock:
    """`root/.lock`, created with O_EXCL, holding who took it; `recovered`: stale holders it replaced."""

    path: Path
    holder: dict
    recovered: list[dict] = field(default_factory=list)

    @staticmethod
    def acquire(root: Path) -> RunLock:
        root.mkdir(parents=True, exist_ok=True)
        path = root / LOCK_NAME
        me = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "process_start": _process_start(os.getpid()),
            "command": " ".join(["tallow", *sys.argv[1:]]),
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
            "token": uuid.uuid4().hex,
        }
        recovered = []
        for _ in range(10):
            try:
                fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                holder = _read_holder(path)
                if holder is None:
                    continue  # given back meanwhile: try again
                if _alive(holder):
                    raise RunLocked(
                        f"{path}: the run folder is locked by another tallow run, {_describe(holder)}; "
                        f"wait for it to end or choose another --out (if no run is going, remove {path})"
                    ) from None
                if _remove_stale(path, holder):
                    recovered.append(holder)
                continue
            try:
                with os.fdopen(fd, "w") as f:
                    f.write(json.dumps(me))
            except BaseException:  # a full disk, say: leave no empty lock behind
                path.unlink(missing_ok=True)
                raise
            return RunLock(path, me, recovered)
        raise RunLocked(f"{path}: could not take the run folder's lock (it kept changing hands)")

    def release(self) -> None:
        """Remove the lock if it is still this one's (and this is the process that took it, not a fork)."""
        if self.holder["pid"] != os.getpid():
            return
        holder = _read_holder(self.path)
        if holder is not None and holder.get("token") == self.holder["token"]:
            self.path.unlink(missing_ok=True)


def _remove_stale(path: Path, holder: dict) -> bool:
    """Take a stale lock away; False when another run took it first (or a live lock replaced it)."""
    grave = path.with_name(f"{path.name}.stale.{os.getpid()}")
    try:
        os.rename(path, grave)  # atomic: of two runs recovering the same lock, one moves it
    except FileNotFoundError:
        return False
    moved = _read_holder(grave)
    if moved != holder:  # a live run's lock replaced the stale one between the read and the rename
        try:
            os.link(grave, path)
        except FileExistsError:
            pass
        grave.unlink(missing_ok=True)
        return False
    grave.unlink(missing_ok=True)
    return True


_HELD: dict[Path, RunLock] = {}  # run folder -> the lock this process holds on it


def lock_run(dirs: RunDirs) -> RunLock:
    """The run folder's lock for this process (taken once; a second call returns it)."""
    dirs.root.mkdir(parents=True, exist_ok=True)
    key = dirs.root.resolve()
    if key not in _HELD:
        _HELD[key] = RunLock.acquire(key)
    return _HELD[key]


def unlock_run(dirs: RunDirs) -> None:
    lock = _HELD.pop(dirs.root.resolve(), None)
    if lock is not None:
        lock.release()


def _log_recovered(lock: RunLock) -> None:
    for holder in lock.recovered:
        log.warning("%s: removed a stale lock of %s: that process is no longer running", lock.path, _describe(holder))
    lock.recovered.clear()


@atexit.register
def _release_all() -> None:
    for lock in _HELD.values():
        lock.release()
    _HELD.clear()
