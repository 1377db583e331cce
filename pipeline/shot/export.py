"""The shot's [export] section. Owned by the exporters; read by render/export only.

[export.usd]
layout = "auto"            # auto | single | clips
single_max_mb = 1024       # auto: one .usdc up to this estimated size, value clips above
primvars = ["temperature", "temperature_c", "phase", "split_level"]
colliders = true           # collider meshes rebuilt from [[colliders]] shapes

[export.vdb]
voxel_size = 0.004         # m; default: the finest object spacing
python = "/usr/bin/python3"  # interpreter that has pyopenvdb (Debian python3-openvdb)
grids = ["density", "temperature", "vel"]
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


class ExportSpec(_Spec):
    usd: UsdSpec = UsdSpec()
    vdb: VdbSpec = VdbSpec()
