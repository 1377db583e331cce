"""The VDB stage's files in the stage: one UsdVol.Volume whose OpenVDBAsset fields (density,
temperature, vel) point at `vdb/<shot>.<frame>.vdb` by a path relative to the USD entry file,
time-sampled per frame, so a DCC loads points and volume in one import on the same frames.

The VDB stage splats every fluid object into one field, so the stage holds one Volume for the
shot's fluid. The paths are computed from the shot (vdb_volume.frame_path), not found on disk: the
USD stage may run before the VDB stage, and `tallow run` runs usd before vdb.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdVol, Vt

from .splat import VoxelBlock
from .vdb_volume import GRIDS, frame_path


class VolumeWriter:
    """A Volume at `path` with one OpenVDBAsset field per grid; `write` adds a frame."""

    def __init__(self, stage: Usd.Stage, path: str, grids: tuple[str, ...], usd_dir: Path, vdb_dir: Path, shot: str):
        self.volume = UsdVol.Volume.Define(stage, path)
        self.volume.GetPrim().SetDocumentation(
            f"the VDB stage's grids of shot {shot!r} ({', '.join(grids)}), one file per frame; units m, kg, s, K"
        )
        self.volume.CreateExtentAttr()
        self.usd_dir, self.vdb_dir, self.shot = usd_dir, vdb_dir, shot
        self.pending: list[int] = []  # frames whose .vdb is not on disk yet (the VDB stage runs later)
        self.fields = []
        for name in grids:
            asset = UsdVol.OpenVDBAsset.Define(stage, f"{path}/{name}")
            asset.CreateFieldNameAttr(name)
            asset.CreateFilePathAttr()
            unit = GRIDS[name][2]
            asset.GetPrim().SetDocumentation(f"VDB grid {name!r} [{unit}]: {GRIDS[name][3]}")
            self.volume.CreateFieldRelationship(name, asset.GetPath())
            self.fields.append(asset)

    def relative_path(self, frame: int) -> str:
        """The frame's .vdb relative to the USD entry file's folder, with forward slashes."""
        return Path(os.path.relpath(frame_path(self.vdb_dir, self.shot, frame), self.usd_dir)).as_posix()

    def write(self, t: float, frame: int, block: VoxelBlock) -> None:
        if not frame_path(self.vdb_dir, self.shot, frame).is_file():
            self.pending.append(frame)
        asset_path = Sdf.AssetPath(self.relative_path(frame))
        for asset in self.fields:
            asset.GetFilePathAttr().Set(asset_path, t)
        self.volume.GetExtentAttr().Set(block_extent(block), t)


def block_extent(block: VoxelBlock) -> Vt.Vec3fArray:
    """The bounds of the block's non-zero voxels (voxel boxes, not centres), m."""
    nonzero = np.argwhere(block.density > 0) if block.density.size else np.zeros((0, 3))
    if len(nonzero) == 0:
        return Vt.Vec3fArray(2)
    lo = (nonzero.min(0) + np.asarray(block.origin) - 0.5) * block.voxel_size
    hi = (nonzero.max(0) + np.asarray(block.origin) + 0.5) * block.voxel_size
    return Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))])
