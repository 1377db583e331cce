"""The base of every shot section and the small types they share (no solver, no taichi)."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

ABSOLUTE_ZERO_C = -273.15  # 0 K in °C: the lowest temperature a shot may name

Vec3 = tuple[float, float, float]
PositiveFloat = Annotated[float, Field(gt=0)]
Celsius = Annotated[float, Field(ge=ABSOLUTE_ZERO_C)]  # a temperature in °C (keys ending `_c`)

# Every shot section's config: immutable, no unknown keys, no coercion from strings, and every
# number finite (NaN and ±inf are refused, in nested tuples too). pipeline/shot/render.py and
# export.py keep bases of their own with this same config.
SPEC_CONFIG = ConfigDict(frozen=True, extra="forbid", strict=True, allow_inf_nan=False)


class Spec(BaseModel):
    """Base of every shot section: immutable, no unknown keys, no coercion, finite numbers."""

    model_config = SPEC_CONFIG
