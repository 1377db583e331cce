"""Submit a batch's tasks as their inputs become complete and collect what they did.

Dask runs a task once its input tasks have finished; a render chunk needs only some frames of a
simulation that is still running, so the driver holds the chunks back and submits each as soon
as the simulation reports (a Dask event from the worker, sent after the frame file is written)
that the chunk's last frame is in the cache. usd (one layer over the range) waits for the whole
simulation, the run's contact sheet for every render chunk. A failed task stops only the tasks
that need it; the others go on.
"""

from __future__ import annotations

import logging
import queue
import sys
import time
from dataclasses import dataclass, field

from .plan import CHUNKED, Member, TaskSpec
from .tasks import TASK_KEY_PREFIX, TaskFailed, cancel_event_name, progress_topic, run_task

log = logging.getLogger("tallow")
POLL_S = 0.2
CANCEL_WAIT_S = 10.0  # how long Ctrl-C waits for running tasks to stop before the cluster is closed
SIMULATE_PRIORITY = 10  # simulations first: they are the long serial chains, the chunks follow them


@dataclass
class Failure:
    task: str
    message: str
    log_path: str = ""
    bad_input: bool = False
    start: float | None = None
    end: float | None = None


@dataclass
class MemberRun:
    """One member's progress through its tasks."""

    member: Member
    waiting: list[TaskSpec]  # not yet submitted
    simulated_to: int  # the last frame known to be complete in the cache
    results: dict[str, dict] = field(default_factory=dict)  # task name -> its result
    failures: list[Failure] = field(default_factory=list)
    not_run: list[str] = field(default_factory=list)
    cancelled: bool = False

    @property
    def simulates(self) -> bool:
        return "simulate" in self.member.stages

    def ready(self, spec: TaskSpec, running: set[str]) -> bool:
        """Whether the task's inputs are complete (and none of the tasks it needs has failed)."""
        end = self.member.frames[1]
        if spec.kind == "simulate":
            return True
        if spec.kind in CHUNKED:
            return self.simulated_to >= spec.frames[1]
        if spec.kind in ("usd", "vtk"):  # one series over the whole range
            return self.simulated_to >= end
        if spec.kind == "sheet":  # every render chunk finished
            renders = [n for n in (*running, *(t.name for t in self.waiting)) if n.startswith("render ")]
            return not renders
        return True

    def blocked(self, spec: TaskSpec) -> str | None:
        """Why the task can no longer run (a task it needs failed), or None."""
        failed = {f.task.split(" ")[0] for f in self.failures}
        if "simulate" in failed and spec.kind != "simulate":
            return "simulate failed"
        if spec.kind == "sheet" and "render" in failed:
            return "a render chunk failed"
        return None


class Batch:
    def __init__(self, cluster, members: list[Member], tasks: dict[int, list[TaskSpec]], batch_id: str, display):
        self.cluster, self.client, self.display, self.batch_id = cluster, cluster.client, display, batch_id
        self.runs: dict[str, MemberRun] = {}
        for i, m in enumerate(members):
            if m.problem is None:
                start = m.frames[0]
                simulated_to = start - 1 if "simulate" in m.stages else m.frames[1]
                self.runs[m.name] = MemberRun(m, list(tasks[i]), simulated_to)
        self.futures: dict[object, TaskSpec] = {}
        self.events: queue.Queue = queue.Queue()

    # ------------------------------------------------------------ the loop
    def run(self) -> None:
        """Until every task has finished or can no longer run; KeyboardInterrupt cancels (see cancel)."""
        self.client.subscribe_topic(progress_topic(self.batch_id), self.events.put)
        while True:
            self._submit_ready()
            if not self.futures:
                for run in self.runs.values():  # cannot happen by the rules in `ready`; said, not hung on
                    run.not_run += [f"{s.name} (its inputs never became complete)" for s in run.waiting]
                    run.waiting.clear()
                break
            self._drain_events()
            for fut in [f for f in self.futures if f.done()]:
                self._collect(fut, self.futures.pop(fut))

    def _running(self, run: MemberRun) -> set[str]:
        return {s.name for s in self.futures.values() if s.member == run.member.name}

    def _submit_ready(self) -> None:
        for run in self.runs.values():
            for spec in list(run.waiting):
                why = run.blocked(spec)
                if why is not None:
                    run.waiting.remove(spec)
                    run.not_run.append(f"{spec.name} ({why})")
                    self.display.say(f"batch: {run.member.name} {spec.name}: not run, {why}")
                elif run.ready(spec, self._running(run)):
                    run.waiting.remove(spec)
                    key = f"{TASK_KEY_PREFIX}{spec.kind}-{spec.frames[0]}-{spec.frames[1]}-{run.member.name}-{self.batch_id}"
                    priority = SIMULATE_PRIORITY if spec.kind == "simulate" else 0
                    fut = self.client.submit(run_task, spec, key=key, priority=priority, pure=False, retries=0)
                    self.futures[fut] = spec

    def _drain_events(self) -> None:
        try:
            event = self.events.get(timeout=POLL_S)
        except queue.Empty:
            return
        while True:
            self._event(event[1] if isinstance(event, tuple) else event)
            try:
                event = self.events.get_nowait()
            except queue.Empty:
                return

    def _event(self, msg: dict) -> None:
        run = self.runs.get(msg.get("member"))
        if run is None:
            return
        task = msg.get("task", "")
        if msg.get("event") == "start":
            self.display.start(run.member.name, task)
        elif msg.get("event") == "progress":
            self.display.progress(run.member.name, task, msg["done"], msg["total"], msg.get("frame"))
            if task == "simulate" and msg.get("frame") is not None:
                run.simulated_to = max(run.simulated_to, int(msg["frame"]))

    def _collect(self, fut, spec: TaskSpec) -> None:
        run = self.runs[spec.member]
        if fut.status == "finished":
            result = fut.result()
            run.results[spec.name] = result
            if spec.kind == "simulate":
                run.simulated_to = run.member.frames[1]
            self.display.finish(run.member.name, spec.name, result["status"])
            return
        if fut.status == "cancelled":
            run.cancelled = True
            self.display.finish(run.member.name, spec.name, "cancelled")
            return
        exc = fut.exception()
        if isinstance(exc, TaskFailed):
            failure = Failure(spec.name, exc.message, exc.log_path, exc.bad_input, exc.start, exc.end)
            tail = "".join(f"\n    | {line}" for line in exc.log_tail.splitlines())
            detail = f"\n  log: {exc.log_path}{tail}"
        else:  # the worker died (KilledWorker) or the task could not be sent: no log of ours
            failure = Failure(spec.name, f"{spec.name}: {type(exc).__name__}: {exc}")
            detail = ""
        run.failures.append(failure)
        self.display.finish(run.member.name, spec.name, "FAILED")
        print(f"tallow batch: {run.member.name}: {failure.message}{detail}", file=sys.stderr)

    # ------------------------------------------------------------ Ctrl-C
    def cancel(self) -> None:
        """Set the batch's cancel event: running tasks stop at their next progress call, tasks that
        start from now on stop at once; wait a little for them, then drop whatever is left."""
        from distributed import Event

        try:
            Event(cancel_event_name(self.batch_id), client=self.client).set()
        except Exception as exc:  # the scheduler may be gone already; closing the cluster ends the rest
            log.warning("batch: could not signal the workers to stop (%s)", exc)
        for run in self.runs.values():
            if run.waiting or self._running(run):
                run.cancelled = True
            if run.waiting:
                run.not_run.append(f"{len(run.waiting)} task(s) not started")
            run.waiting.clear()
        deadline = time.monotonic() + CANCEL_WAIT_S
        while any(not f.done() for f in self.futures) and time.monotonic() < deadline:
            time.sleep(POLL_S)
        self.client.cancel([f for f in self.futures if not f.done()], force=True)
