"""Progress reporting: a rich bar on a terminal, plain log lines elsewhere (batch farms, CI)."""

from __future__ import annotations

import logging
import time

log = logging.getLogger("tallow")


class PlainProgress:
    """One log line per frame: stage, frame count, detail, ETA."""

    def __init__(self):
        self._t0: dict[str, float] = {}

    def __call__(self, stage: str, done: int, total: int, detail: str = "") -> None:
        t0 = self._t0.setdefault(stage, time.perf_counter())
        elapsed = time.perf_counter() - t0
        eta = elapsed / done * (total - done) if done else float("nan")
        log.info("%s %d/%d %s eta %.0fs", stage, done, total, detail, eta)

    def close(self) -> None:
        pass


class RichProgress:
    """A rich progress bar per stage with frames, detail (substeps) and ETA."""

    def __init__(self):
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self._progress = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[detail]}"),
            TimeRemainingColumn(),
            transient=False,
        )
        self._tasks: dict[str, int] = {}
        self._progress.start()

    def __call__(self, stage: str, done: int, total: int, detail: str = "") -> None:
        if stage not in self._tasks:
            self._tasks[stage] = self._progress.add_task(stage, total=total, detail="")
        self._progress.update(self._tasks[stage], completed=done, detail=detail)
        log.debug("%s %d/%d %s", stage, done, total, detail)

    def close(self) -> None:
        self._progress.stop()
