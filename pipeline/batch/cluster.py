"""The Dask cluster a batch runs on: a LocalCluster sized to this machine, or a scheduler address.

Local workers are processes with one thread each: every task that simulates owns the Taichi
runtime of its process (Taichi keeps one program per process), and each of those runtimes uses
the machine's cores as `tallow run` does, so a batch's caches are the same as runs one by one.
"""

from __future__ import annotations

import importlib.util
import logging
import os
from dataclasses import dataclass

from ..errors import BadInput

log = logging.getLogger("tallow")
WORKER_MEMORY_BYTES = 2 * 2**30  # what one worker (a Taichi runtime, a GL context, a frame) is given at least


def default_workers() -> int:
    """One worker per core, fewer when memory would give each under WORKER_MEMORY_BYTES."""
    cores = os.cpu_count() or 1
    try:
        memory = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError):
        return cores
    return max(1, min(cores, memory // WORKER_MEMORY_BYTES))


def dashboard_available() -> bool:
    """Dask serves its dashboard only with bokeh installed (`pip install 'tallow[dashboard]'`)."""
    return importlib.util.find_spec("bokeh") is not None


@dataclass
class Cluster:
    client: object
    local: object | None  # the LocalCluster this batch started, closed with it
    workers: int
    dashboard: str | None
    note: str  # one line on where the batch runs, for the log

    def close(self) -> None:
        try:
            self.client.close()
        finally:
            if self.local is not None:
                self.local.close()


def open_cluster(address: str | None, workers: int | None) -> Cluster:
    from distributed import Client, LocalCluster

    logging.getLogger("distributed").setLevel(logging.WARNING)  # its start/stop chatter is not the batch's output
    if address:
        try:
            client = Client(address, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise BadInput(f"--scheduler {address}: cannot reach a Dask scheduler there ({exc})") from None
        n = len(client.nthreads())
        dashboard = client.dashboard_link if "dashboard" in client.scheduler_info().get("services", {}) else None
        return Cluster(client, None, n, dashboard, f"scheduler {address}, {n} worker(s)")
    n = workers or default_workers()
    serve = dashboard_available()
    local = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0" if serve else None,  # any free port
        silence_logs=logging.ERROR,
    )
    client = Client(local)
    return Cluster(client, local, n, client.dashboard_link if serve else None, f"local cluster, {n} worker process(es)")
