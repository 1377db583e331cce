"""Shapes of objects and colliders (metres, Y up); rotations are XYZ Euler about the centre."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from .base import PositiveFloat, Spec, Vec3


class _Shape(Spec):
    rotate_deg: Vec3 = (0.0, 0.0, 0.0)  # XYZ Euler, about the shape's centre


class BoxShape(_Shape):
    type: Literal["box"]
    min: Vec3
    max: Vec3

    @model_validator(mode="after")
    def _ordered(self) -> BoxShape:
        if any(b <= a for a, b in zip(self.min, self.max)):
            raise ValueError("box with max > min on every axis")
        return self


class SphereShape(_Shape):
    type: Literal["sphere"]
    center: Vec3
    radius: PositiveFloat


class CylinderShape(_Shape):
    type: Literal["cylinder"]
    center: Vec3  # centre of the axis segment
    radius: PositiveFloat
    height: PositiveFloat
    axis: Literal["x", "y", "z"] = "y"


class PlaneShape(_Shape):
    """A finite plane (colliders only): a `size` rectangle through `point`, solid below `normal`."""

    type: Literal["plane"]
    point: Vec3
    normal: Vec3 = (0.0, 1.0, 0.0)
    size: tuple[PositiveFloat, PositiveFloat]

    @field_validator("normal")
    @classmethod
    def _unit(cls, v: Vec3) -> Vec3:
        n = sum(c * c for c in v) ** 0.5
        if n < 1e-9:
            raise ValueError("a non-zero normal")
        return tuple(c / n for c in v)


class MeshShape(_Shape):
    type: Literal["mesh"]
    path: str  # relative to the shot file; resolved and checked at load
    scale: float | Vec3 = 1.0
    translate: Vec3 = (0.0, 0.0, 0.0)


Shape = Annotated[BoxShape | SphereShape | CylinderShape | PlaneShape | MeshShape, Field(discriminator="type")]
