"""[terms.viscoelasticity]: the melt as an upper-convected Maxwell fluid, G(T) and μ(T) from the material."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from ..base import PositiveFloat, Spec

Strain = tuple[
    tuple[float, float, float],
    tuple[float, float, float],
    tuple[float, float, float],
]


class ViscoelasticityParams(Spec):
    """An elastic stress carried by each liquid particle and relaxed at λ = μ(T) / G(T): the melt
    springs back over λ and flows over longer times (docs/method.md, "Viscoelastic melt")."""

    # the objective stress rate: "corotational" (Jaumann: the stress turns with the melt's spin; stress
    # stays bounded in fast extension) or "upper_convected" (Oldroyd: stretched with the melt, whose
    # stress grows without bound once the extension rate passes 1/(2λ); docs/method.md)
    rate: Literal["corotational", "upper_convected"] = "corotational"
    # Pa; overrides every material's shear_modulus_table (a constant G)
    shear_modulus: PositiveFloat | None = None
    # s; instead of G: a constant relaxation time, G = μ(T) / λ
    relaxation_time: PositiveFloat | None = None
    # the elastic strain the liquid starts with (a pre-stretched thread; a step of shear); symmetric
    initial_strain: Strain | None = None
    # dt ≤ convected_cfl / max |∇v| (the upper-convected rate is integrated explicitly)
    convected_cfl: Annotated[float, Field(gt=0, le=1.0)] = 0.25
    # dt ≤ wave_cfl · spacing / √(a G / ρ): the shear waves of the stress carried explicitly
    wave_cfl: Annotated[float, Field(gt=0, le=1.0)] = 0.4

    @model_validator(mode="after")
    def _one_modulus(self) -> ViscoelasticityParams:
        if self.shear_modulus is not None and self.relaxation_time is not None:
            raise ValueError("shear_modulus or relaxation_time, not both (λ = μ / G fixes the other)")
        e = self.initial_strain
        if e is not None and any(abs(e[a][b] - e[b][a]) > 1e-12 for a in range(3) for b in range(3)):
            raise ValueError("a symmetric initial_strain (e[a][b] = e[b][a])")
        return self
