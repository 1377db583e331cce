"""Kernel launches and host synchronisations of a run, counted (`tallow bench shots`).

A small shot's substep costs what its launches cost: each launch pays Taichi's Python dispatch and
a wake of the CPU threads, whatever the particle count. Within `counting()` every kernel launch is
counted by kernel name with its wall time (on a CPU a launch returns when the kernel is done, so
this is the kernel's whole cost: Python dispatch, thread wake and work), and every host
synchronisation by kind: a Python-scope read or write of a field element (`f[None]`, `f[i]`), a
field's `to_numpy` / `from_numpy`, and a kernel launched with a numpy array (the host waits for it
to finish). A benchmark instrument: it wraps Taichi's own entry points for the duration and
restores them.
"""

from __future__ import annotations

import collections
import time
from contextlib import contextmanager
from dataclasses import dataclass, field


@dataclass
class LaunchCounts:
    launches: collections.Counter = field(default_factory=collections.Counter)  # kernel name -> launches
    syncs: collections.Counter = field(default_factory=collections.Counter)  # kind -> host synchronisations
    seconds: collections.Counter = field(default_factory=collections.Counter)  # kernel name -> wall seconds

    def per(self, substeps: int) -> dict:
        n = max(int(substeps), 1)
        return {
            "launches_per_substep": sum(self.launches.values()) / n,
            "host_syncs_per_substep": sum(self.syncs.values()) / n,
            "host_syncs_by_kind": dict(self.syncs.most_common()),
            "top_launches": {k: round(v / n, 2) for k, v in self.launches.most_common(8)},
            "kernel_ms_per_substep": 1e3 * sum(self.seconds.values()) / n,
            "top_kernel_ms": {k: round(1e3 * v / n, 3) for k, v in self.seconds.most_common(8)},
        }


@contextmanager
def counting():
    import numpy as np
    from taichi.lang import kernel_impl
    from taichi.lang.field import ScalarField
    from taichi.lang.matrix import MatrixField

    counts = LaunchCounts()
    saved = []

    def wrap(owner, name, on_call, timed=False):
        original = getattr(owner, name)

        def counted(self, *args, **kwargs):
            on_call(self, args)
            if not timed:
                return original(self, *args, **kwargs)
            t0 = time.perf_counter()
            try:
                return original(self, *args, **kwargs)
            finally:
                counts.seconds[self.func.__qualname__] += time.perf_counter() - t0

        saved.append((owner, name, original))
        setattr(owner, name, counted)

    def launch(kernel, args):
        counts.launches[kernel.func.__qualname__] += 1
        ours = not kernel.func.__module__.startswith("taichi.")  # to_numpy's own copy is counted there
        if ours and any(isinstance(a, np.ndarray) for a in args):
            counts.syncs["kernel with a numpy array"] += 1

    wrap(kernel_impl.Kernel, "__call__", launch, timed=True)
    for cls in (ScalarField, MatrixField):  # each defines its own
        wrap(cls, "__getitem__", lambda f, a: counts.syncs.update(["field element read"]))
        wrap(cls, "__setitem__", lambda f, a: counts.syncs.update(["field element write"]))
        wrap(cls, "to_numpy", lambda f, a: counts.syncs.update(["to_numpy"]))
        wrap(cls, "from_numpy", lambda f, a: counts.syncs.update(["from_numpy"]))
    try:
        yield counts
    finally:
        for owner, name, original in reversed(saved):
            setattr(owner, name, original)
