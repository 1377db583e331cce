"""The base of every shot section and the small types they share (no solver, no taichi)."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

Vec3 = tuple[float, float, float]
PositiveFloat = Annotated[float, Field(gt=0)]


class Spec(BaseModel):
    """Base of every shot section: immutable, no unknown keys, no coercion from strings."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)
