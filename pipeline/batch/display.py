"""A batch's progress: on a terminal one line per running task (member, task, frame, ETA),
redrawn in place; elsewhere a log line when a task starts or ends and at most one progress line
per task every PLAIN_EVERY_S."""

from __future__ import annotations

import logging
import sys
import time
from dataclasses import dataclass

log = logging.getLogger("tallow")
PLAIN_EVERY_S = 5.0


@dataclass
class Running:
    member: str
    task: str
    started: float
    done: int = 0
    total: int = 0
    frame: int | None = None
    logged: float = 0.0

    def line(self) -> str:
        if not self.total:
            return f"{self.member}  {self.task}  starting"
        elapsed = time.monotonic() - self.started
        eta = f"eta {elapsed / self.done * (self.total - self.done):.0f} s" if self.done else "eta -"
        return f"{self.member}  {self.task}  frame {self.frame}  {self.done}/{self.total}  {eta}"


class Display:
    def __init__(self, live: bool | None = None):
        self.running: dict[tuple[str, str], Running] = {}
        self._live = None
        if sys.stderr.isatty() if live is None else live:
            from rich.console import Console
            from rich.live import Live

            self._live = Live("", console=Console(stderr=True), refresh_per_second=4, transient=True)
            self._live.start()

    def start(self, member: str, task: str) -> None:
        self.running[(member, task)] = Running(member, task, time.monotonic())
        if self._live is None:
            log.info("batch: %s %s: started", member, task)
        self._redraw()

    def progress(self, member: str, task: str, done: int, total: int, frame: int | None) -> None:
        r = self.running.get((member, task))
        if r is None:
            r = self.running[(member, task)] = Running(member, task, time.monotonic())
        r.done, r.total, r.frame = done, total, frame
        now = time.monotonic()
        if self._live is None and now - r.logged >= PLAIN_EVERY_S:
            r.logged = now
            log.info("batch: %s", r.line())
        self._redraw()

    def finish(self, member: str, task: str, status: str) -> None:
        self.running.pop((member, task), None)
        self.say(f"batch: {member} {task}: {status}")

    def say(self, text: str) -> None:
        if self._live is not None:
            self._live.console.print(text)
        else:
            log.info("%s", text)
        self._redraw()

    def _redraw(self) -> None:
        if self._live is not None:
            from rich.text import Text

            self._live.update(Text("\n".join(r.line() for r in self.running.values())))

    def close(self) -> None:
        if self._live is not None:
            self._live.stop()
            self._live = None
