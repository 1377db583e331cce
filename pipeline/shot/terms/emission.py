"""[terms.emission]: Stefan-Boltzmann emission of surface particles (seed eqs. 20-21)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from ..base import Celsius, Spec


class EmissionParams(Spec):
    """Stefan-Boltzmann emission of surface particles to the ambient, seed eqs. 20-21; surface
    particles found with the colour field (Müller, Charypar & Gross 2003)."""

    ambient_c: Celsius = 20.0
    # "particle": A_i = V_i^(2/3) (1 - c_i) / (1 - c_flat), the share of the surface a particle
    # stands for (a flat face: V^(2/3) each); "seed": A_i = 4 pi h_i^2 (eq. 21 as written)
    area: Literal["particle", "seed"] = "particle"
    surface_threshold: Annotated[float, Field(gt=0, lt=1.0)] = 0.95  # colour c_i below this: surface
