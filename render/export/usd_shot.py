"""What the stage holds beside the points: the VDB volume and the wax surface per frame, the render
camera, the lights and the wax material (usd_volume, usd_surface, usd_camera, usd_lights,
usd_material). Authored on the entry layer in both layouts, after the points.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

from pxr import Usd, UsdGeom

from pipeline.cache import CacheReader

from .fluid import fluid_selection
from .splat import splat
from .surface import extract_surface, particle_volume, rest_density
from .usd_camera import author_camera
from .usd_lights import author_lights
from .usd_material import author_material, bind
from .usd_scene import CAMERA, FLUID, LIGHTS, LOOKS, SURFACE, VOLUME, prim_name
from .usd_surface import SurfaceWriter, write_surface_files
from .usd_volume import VolumeWriter
from .vdb_volume import frame_path

log = logging.getLogger("tallow")

STAGE = "usd"


@dataclass(frozen=True)
class FieldPlan:
    """What the per-frame fields pass writes: the volume (when the VDB stage runs), the surface.
    Every value comes from the shot (usd_points.field_plan)."""

    voxel_size: float  # m, the VDB stage's
    volume_grids: tuple[str, ...]  # empty: no volume
    vdb_dir: Path
    surface: bool
    surface_iso: float  # fraction of the rest density
    surface_smoothing: int  # Taubin passes
    surface_files: tuple[str, ...]  # "obj", "ply"
    color: tuple[float, float, float] | None  # the surface's displayColor

    @property
    def wanted(self) -> bool:
        return bool(self.volume_grids) or self.surface


@dataclass
class FieldFigures:
    surface_volume_m3: dict[int, float] = field(default_factory=dict)
    particle_volume_m3: dict[int, float] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)
    vdb_pending: list[int] | None = None  # volume frames whose .vdb did not exist at export time

    def as_dict(self) -> dict:
        out = {} if self.vdb_pending is None else {"vdb_pending": len(self.vdb_pending)}
        if not self.surface_volume_m3:
            return out
        frames = sorted(self.surface_volume_m3)
        ratios = {
            f: self.surface_volume_m3[f] / self.particle_volume_m3[f] for f in frames if self.particle_volume_m3[f]
        }
        return {
            **out,
            "surface_volume_ratio_first": round(ratios.get(frames[0], 0.0), 4),
            "surface_volume_ratio_last": round(ratios.get(frames[-1], 0.0), 4),
            "surface_volume_ratio_worst": round(max(ratios.values(), key=lambda r: abs(r - 1.0)), 4)
            if ratios
            else None,
            "surface_files": len(self.files),
        }


def author_fields(
    stage: Usd.Stage, reader: CacheReader, frames: list[int], plan: FieldPlan, usd_dir: Path, progress=None
) -> FieldFigures:
    """Splat each frame once (as the VDB stage does) for the volume's extent and the surface."""
    shot = reader.manifest.shot_name
    volume = surface = None
    if plan.volume_grids:
        UsdGeom.Scope.Define(stage, VOLUME)
        volume = VolumeWriter(stage, f"{VOLUME}/{prim_name(shot)}", plan.volume_grids, usd_dir, plan.vdb_dir, shot)
    if plan.surface:
        UsdGeom.Scope.Define(stage, SURFACE)
        surface = SurfaceWriter(stage, f"{SURFACE}/{prim_name(shot)}", plan.color)
    figures = FieldFigures()
    for done, f in enumerate(frames, 1):
        with reader.frame(f) as fr:
            sel = fluid_selection(fr)
            pos, mass, radius = fr["position"][sel], fr["mass"][sel], fr["radius"][sel]
            block = splat(pos, mass, fr["h"][sel], plan.voxel_size)
            if volume is not None:
                volume.write(float(f), f, block)
            if surface is not None:
                level = plan.surface_iso * rest_density(mass, radius) if len(mass) else 0.0
                mesh = extract_surface(block, level, plan.surface_smoothing, pos, fr["temperature"][sel])
                surface.write(float(f), mesh)
                figures.surface_volume_m3[f] = mesh.volume
                figures.particle_volume_m3[f] = particle_volume(radius)
                if plan.surface_files:
                    figures.files += write_surface_files(mesh, usd_dir / "surface", shot, f, plan.surface_files)
        if progress is not None:
            progress(STAGE, done, len(frames), f"surface, volume: frame {f}")
    if volume is not None:
        figures.vdb_pending = volume.pending
        if volume.pending:
            log.info(
                "usd: the volume names %d VDB files the VDB stage has not written yet (%s ...); "
                "run it (`tallow export SHOT --stages vdb`) before opening the stage",
                len(volume.pending),
                frame_path(plan.vdb_dir, shot, volume.pending[0]),
            )
    return figures


def author_view(stage: Usd.Stage, shot) -> None:
    """Camera, lights and the wax material, bound to every fluid Points and the surface."""
    author_camera(stage, CAMERA, shot)
    UsdGeom.Scope.Define(stage, LIGHTS)
    author_lights(stage, LIGHTS, shot)
    UsdGeom.Scope.Define(stage, LOOKS)
    material = author_material(stage, f"{LOOKS}/wax", shot)
    for parent in (FLUID, SURFACE):
        root = stage.GetPrimAtPath(parent)
        if root:
            for child in root.GetChildren():
                bind(child, material)
