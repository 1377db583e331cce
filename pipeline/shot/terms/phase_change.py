"""[terms.phase_change]: melting, setting and evaporation from the enthalpy."""

from __future__ import annotations

from ..base import Spec


class PhaseChangeParams(Spec):
    """Enthalpy formulation with latent heat: solid -> liquid at the melting point once L is
    absorbed, liquid -> solid once it is released, liquid -> vapour (removed) at the flash point."""

    latent_heat: bool = True  # false: the seed's model (switch phase at T_m, no latent heat)
    evaporate: bool = True  # remove liquid particles that reach the flash point
