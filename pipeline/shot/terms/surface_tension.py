"""[terms.surface_tension] and [terms.adhesion]: Akinci, Akinci & Teschner 2013, with coefficients
from each material's surface tension and contact angle (solver/terms/surface_tension.py)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from ..base import Spec


class SurfaceTensionParams(Spec):
    """Cohesion and curvature minimisation between liquid particles (Akinci et al. 2013)."""

    surface_tension: Annotated[float, Field(gt=0, le=1.0)] | None = None  # N/m; None: each material's


class AdhesionParams(Spec):
    """Attraction of liquid particles to solids, colliders and walls (Akinci et al. 2013)."""

    # degrees, of the melt on the solids it touches; None: each material's `contact_angle_deg`
    contact_angle_deg: Annotated[float, Field(ge=0, lt=180)] | None = None
