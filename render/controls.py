"""The cache's flow-control curves (manifest `controls`, seed §3.5) as the render and export stages
read them: numpy and the cache contract only, no GL, no USD, no solver.

Each manifest entry is {"name", "kind": "path" | "contour", "closed", "points": [[x, y, z], ...]
(m, world, Y up: the resampled nodes the run used), "ranges": {"influence": R} for a path,
{"inner": h1, "outer": h2} for a contour}. A closed curve's last node joins its first; the first
node is not repeated at the end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.cache import CacheError

KINDS = ("path", "contour")
RANGES = {"path": ("influence",), "contour": ("inner", "outer")}


@dataclass(frozen=True)
class ControlCurve:
    name: str
    kind: str  # "path" | "contour"
    closed: bool
    points: np.ndarray  # (n, 3) float32, m
    ranges: dict[str, float]  # m: {"influence"} for a path, {"inner", "outer"} for a contour

    def segments(self) -> np.ndarray:
        """(s, 2, 3) float32: each pair of consecutive nodes, and last -> first when closed."""
        p = self.points
        ends = np.roll(p, -1, axis=0) if self.closed else p[1:]
        return np.stack([p[: len(ends)], ends], axis=1)


def control_curves(entries: list | None) -> list[ControlCurve]:
    """The manifest's `controls` list, checked; a malformed entry is a `CacheError` naming it."""
    curves = []
    for i, entry in enumerate(entries or []):
        where = f"manifest controls[{i}]"
        try:
            name, kind, closed = entry["name"], entry["kind"], entry.get("closed", False)
            raw_points, raw_ranges = entry["points"], entry.get("ranges", {})
        except (KeyError, TypeError) as exc:
            raise CacheError(f"{where}: needs name, kind and points ({exc})") from None
        if not isinstance(name, str) or not name:
            raise CacheError(f"{where}: name {name!r} is not a non-empty string")
        if kind not in KINDS:
            raise CacheError(f"{where} ({name}): kind {kind!r}, expected one of {list(KINDS)}")
        if not isinstance(closed, bool):
            raise CacheError(f"{where} ({name}): closed {closed!r} is not true or false")
        points = np.asarray(raw_points, dtype=np.float64)
        least = 3 if closed else 2
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < least or not np.isfinite(points).all():
            raise CacheError(f"{where} ({name}): points must be at least {least} finite [x, y, z] rows (m)")
        ranges = {}
        for key in RANGES[kind]:
            value = raw_ranges.get(key) if isinstance(raw_ranges, dict) else None
            if value is not None:
                if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
                    raise CacheError(f"{where} ({name}): ranges.{key} {value!r} is not a finite number (m)")
                ranges[key] = float(value)
        curves.append(ControlCurve(name, kind, closed, points.astype(np.float32), ranges))
    return curves
