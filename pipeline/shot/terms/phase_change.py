"""[terms.phase_change]: melting, setting and evaporation from the enthalpy."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from ..base import Spec


class PhaseChangeParams(Spec):
    """Enthalpy formulation with latent heat: solid -> liquid at the melting point once L is
    absorbed, liquid -> solid once it is released, liquid -> vapour (removed) at the flash point."""

    latent_heat: bool = True  # false: the seed's model (switch phase at T_m, no latent heat)
    evaporate: bool = True  # remove liquid particles that reach the flash point
    # K: a liquid sets once this far below the melting point. The hysteresis band that keeps a
    # particle at T_m from flipping phase every step (the seed's model has no latent heat to do it).
    set_below: Annotated[float, Field(ge=0.0, le=50.0)] = 0.5
