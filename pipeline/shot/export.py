"""The shot's [export] section. Owned by the exporters; read by render/export only.

[export.usd]
layout = "auto"            # auto | single | clips
single_max_mb = 1024       # auto: one .usdc up to this estimated size, value clips above
primvars = ["temperature", "temperature_c", "phase", "split_level"]
colliders = true           # collider meshes rebuilt from [[colliders]] shapes
volume = true              # a UsdVol.Volume referencing the VDB stage's files (when [export.vdb] is on)
surface = true             # a time-sampled triangle mesh of the density field (marching cubes)
surface_iso = 0.45         # the surface's density level, as a fraction of the particles' rest density
surface_smoothing = 10     # Taubin smoothing passes on the surface (0: the raw marching-cubes mesh)
surface_files = []         # also write the surface per frame as "obj" and/or "ply" under usd/surface/
scene = true               # the render camera, lights (render lights, heat sources) and the wax material

[export.vdb]
voxel_size = 0.004         # m; default: the finest object spacing
python = "/usr/bin/python3"  # interpreter that has pyopenvdb (Debian python3-openvdb)
grids = ["density", "temperature", "vel"]

[export.vtk]               # run only when named: `--stages vtk` (ParaView / pyvista, docs/method.md Outputs)
boundary = true            # the boundary particles (phase 2) too, so each .vtp holds the whole cache frame
surface = true             # the wax surface per frame ([export.usd] surface_iso / surface_smoothing, VDB voxels)
colliders = true           # collider meshes rebuilt from [[colliders]] shapes, one static .vtp each
compression = "zlib"       # zlib | lz4 | none: VTK's XML appended-data compressor
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, Field, field_validator

from .base import SPEC_CONFIG


class _Spec(BaseModel):
    model_config = SPEC_CONFIG  # frozen, no unknown keys, strict, finite numbers


def _unique(values: tuple[str, ...]) -> tuple[str, ...]:
    if len(set(values)) != len(values):
        raise ValueError("names listed once each")
    return values


PrimvarName = Annotated[str, Field(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")]


class UsdSpec(_Spec):
    enabled: bool = True
    layout: Literal["auto", "single", "clips"] = "auto"
    # cache attributes written as vertex primvars; `temperature_c` is derived (°C) from `temperature` (K)
    primvars: tuple[PrimvarName, ...] = ("temperature", "temperature_c", "phase", "split_level")
    # auto layout: a single time-sampled .usdc while its estimated size stays below this, clips above
    single_max_mb: Annotated[float, Field(gt=0)] = 1024.0
    colliders: bool = True
    volume: bool = True  # UsdVol.Volume with the VDB stage's files (when that stage is on)
    surface: bool = True
    # density level of the surface as a fraction of the rest density m / (2 r)^3: the splat's profile
    # falls through 0.45 of it where the enclosed volume matches the particles' (docs/method.md)
    surface_iso: Annotated[float, Field(gt=0, lt=1)] = 0.45
    surface_smoothing: Annotated[int, Field(ge=0, le=200)] = 10  # Taubin passes (volume-preserving)
    surface_files: tuple[Literal["obj", "ply"], ...] = ()
    scene: bool = True  # camera, lights and material from the shot's [render] and [[heat_sources]]

    @field_validator("surface_files")
    @classmethod
    def _files_once(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        return _unique(v)

    @field_validator("primvars")
    @classmethod
    def _primvars_once(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        return _unique(v)


class VdbSpec(_Spec):
    enabled: bool = True
    voxel_size: Annotated[float, Field(gt=0)] | None = None  # m; None: the finest object spacing
    python: Annotated[str, Field(min_length=1)] = "/usr/bin/python3"  # interpreter that has pyopenvdb
    grids: Annotated[tuple[Literal["density", "temperature", "vel"], ...], Field(min_length=1)] = (
        "density",
        "temperature",
        "vel",
    )

    @field_validator("grids")
    @classmethod
    def _grids_once(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        return _unique(v)


class VtkSpec(_Spec):
    enabled: bool = True  # the stage runs when `--stages` names it (it is not in the default stages)
    boundary: bool = True  # write the boundary particles (phase 2) too: the .vtp holds every particle of the frame
    surface: bool = True  # the wax surface per frame (the USD stage's: its iso level and smoothing, the VDB voxels)
    colliders: bool = True  # collider meshes from the shot's [[colliders]] shapes
    compression: Literal["zlib", "lz4", "none"] = "zlib"


class ExportSpec(_Spec):
    usd: UsdSpec = UsdSpec()
    vdb: VdbSpec = VdbSpec()
    vtk: VtkSpec = VtkSpec()
