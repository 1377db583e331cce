"""[terms.elasticity]: corotated linear SPH elasticity of solid particles."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from ..base import Spec
from ..shapes import BoxShape


class ElasticityParams(Spec):
    """Corotated linear SPH elasticity of solid particles (Becker et al. 2009; Peer et al. 2018),
    E and nu from the material, E fading to 0 over `softening_k` below the melting point."""

    objects: tuple[str, ...] | None = None  # names of the objects it acts on; None: every object
    softening_k: Annotated[float, Field(ge=0)] = 5.0  # E(T) = E0 for T <= Tm - this, linear to 0 at Tm
    damping: Annotated[float, Field(ge=0)] = 0.0  # 1/s, mass-proportional velocity damping of the solid
    anchor: BoxShape | None = None  # solid particles inside this box are held fixed (a clamp)
    # fixed: anchored particles stay put; mirror: a rigid clamp at the anchor face that the solid leaves
    # through, its particles following the odd reflection of the free ones (u(-x) = -u(x) about the face)
    clamp: Literal["fixed", "mirror"] = "fixed"
    youngs_modulus: Annotated[float, Field(ge=0)] | None = None  # Pa; overrides the material
    poisson_ratio: Annotated[float, Field(ge=0, lt=0.5)] | None = None  # overrides the material
    stabilization: Annotated[float, Field(ge=0, le=10)] = 0.1  # zero-energy mode control (Ganzenmueller 2015)
    cfl: Annotated[float, Field(gt=0, le=1.0)] = 0.5  # dt <= cfl spacing / elastic wave speed
