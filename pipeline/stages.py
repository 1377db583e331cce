"""Stages: the only place where the solver and the render/export side meet (through the cache).

Each stage reads the validated shot and the run's folders; the simulate stage writes the cache,
every other stage reads it. Stages import their implementation lazily so that `tallow check`
and `tallow info` never load taichi or GL.
"""

from __future__ import annotations

import importlib
import logging
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .errors import RunFailure, StageUnavailable  # noqa: F401  (re-exported: solver and render import them from here)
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
}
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
    }[name]


def run_stages(shot: LoadedShot, dirs: RunDirs, stages: list[str], options: RunOptions) -> dict[str, dict]:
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
    dirs.logs.mkdir(parents=True, exist_ok=True)
    path = dirs.logs / f"{shot_name}.{time.strftime('%Y%m%d-%H%M%S')}.log"
    handler = logging.FileHandler(path)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.info("tallow run: %s", " ".join(sys.argv))
    return path
