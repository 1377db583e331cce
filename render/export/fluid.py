"""What the exporters take from a cache: the frames asked for and each fluid object's particles.

Boundary particles (phase 2: collider and wall samples) are not fluid; they never become points or
density. Colliders are exported as meshes from the shot instead (usd_colliders).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.cache import PHASES, CacheError, CacheReader, Frame

BOUNDARY = PHASES["boundary"]


def frames_to_export(reader: CacheReader, frame_range: tuple[int, int] | None) -> list[int]:
    """Every frame of `frame_range` (default: the manifest's range), each validated before anything
    is written: a frame the cache lacks or holds damaged raises its `FrameError` (bad input)."""
    m = reader.manifest
    start, end = frame_range or (m.frame_start, m.frame_end)
    if start > end:
        raise CacheError(f"frame range {start}:{end} is empty")
    return reader.require(list(range(start, end + 1)))


@dataclass(frozen=True)
class FluidObject:
    index: int  # value of the `object` attribute
    name: str
    material: str


def fluid_objects(reader: CacheReader) -> list[FluidObject]:
    """The manifest's objects of kind "object" (colliders are left to the mesh export)."""
    return [
        FluidObject(i, o["name"], o.get("material", ""))
        for i, o in enumerate(reader.manifest.objects)
        if o.get("kind", "object") == "object"
    ]


def fluid_selection(frame: Frame, obj: FluidObject | None = None) -> slice | np.ndarray:
    """Indices of the frame's fluid particles (of one object, or of all).

    A slice when they form one run (one object, boundary particles before or after it): arrays
    indexed by a slice are views, so the exporters copy nothing they do not have to.
    """
    keep = frame["phase"] != BOUNDARY
    if obj is not None:
        keep &= frame["object"] == obj.index
    index = np.flatnonzero(keep)
    if len(index) == 0:
        return slice(0, 0)
    if index[-1] - index[0] + 1 == len(index):
        return slice(int(index[0]), int(index[-1]) + 1)
    return index


def open_cache_of(shot_name: str, folder) -> CacheReader:
    """The run's cache, refused when it belongs to another shot (the export settings may differ, the name not)."""
    reader = CacheReader(folder)
    if reader.manifest.shot_name != shot_name:
        raise CacheError(
            f"{reader.folder}: a cache of shot {reader.manifest.shot_name!r}, not {shot_name!r}; "
            "pass the matching shot or --out"
        )
    return reader
