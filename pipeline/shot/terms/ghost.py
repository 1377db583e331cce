"""[terms.ghost]: Ghost SPH (Schechter & Bridson 2012; seed section 3.2.2)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from ..base import Spec


class GhostParams(Spec):
    """Ghost SPH (seed section 3.2.2, Schechter & Bridson 2012)."""

    friction: Annotated[float, Field(ge=0, le=1)] = 0.5  # eq. 16 alpha, colliders may override
    air: bool = True  # air ghosts sampled above the free surface
    # particles whose liquid + solid density sum is below this fraction of the rest density are
    # near the free surface and get the air-ghost test (deeper ones have no air in their support)
    air_below: Annotated[float, Field(gt=0, le=2)] = 0.995
