"""[terms.radiation]: radiation from the shot's [[heat_sources]] (seed eq. 19)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from ..base import Spec


class RadiationParams(Spec):
    """Radiation from [[heat_sources]] to the particles each source sees, seed eq. 19; visibility
    by a cube depth map rasterised from the particles around each source."""

    resolution: Annotated[int, Field(ge=16, le=2048)] = 256  # texels per cube face side
    splat: Annotated[float, Field(gt=0, le=4.0)] = 1.5  # splat sphere radius, in particle radii
    bias: Annotated[float, Field(ge=0, le=4.0)] = 0.5  # depth tolerance, in particle spacings
    max_splat_texels: Annotated[int, Field(ge=1, le=256)] = 32  # splat radius cap near a source
