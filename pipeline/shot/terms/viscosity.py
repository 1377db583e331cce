"""[terms.viscosity]: explicit or implicit viscosity with μ(T) from the material table."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from ..base import PositiveFloat, Spec


class ViscosityParams(Spec):
    """Viscosity, mu from the material's table at T: explicit force (seed eq. 9 / eq. 29) or an
    implicit solve (matrix-free preconditioned CG); `auto` solves implicitly only in substeps whose
    dt exceeds the explicit diffusion limit."""

    method: Literal["explicit", "implicit", "auto"] = "explicit"
    # "weiler" (default, Weiler et al. 2018): the pair force along r_ij, conserving linear and angular
    # momentum; 30 % weak in shear on a lattice seeding at support 2 spacings, 5-9 % on a relaxed one
    # (docs/validation.md). "morris" (Morris et al. 1997): exact in shear on a lattice, brakes rotation.
    # "mcg03" (explicit only): the seed's eq. 9 kernel Laplacian, the seed's look; brakes rotation.
    laplacian: Literal["mcg03", "morris", "weiler"] = "weiler"
    viscosity: PositiveFloat | None = None  # Pa s; overrides the material table when set
    wall_beta_max: Annotated[float, Field(ge=1.0, le=4.0)] = 2.0  # Morris 1997 no-slip extrapolation cap
    tolerance: Annotated[float, Field(gt=0, lt=1)] = 1.0e-4  # implicit: CG relative residual
    max_iterations: Annotated[int, Field(ge=1, le=10000)] = 500  # implicit: CG iterations per substep
    # implicit: CG starts from v* plus the last substep's viscous change (Weiler et al. 2018's warm
    # start) instead of from v*: fewer iterations where viscosity balances the other forces (a
    # hanging thread: about half); off by default, as only the thread gains and the lamp gets a
    # 1.4 m/s spike with it (it blew up before DFSPH's factor was bounded; docs/method.md)
    warm_start: bool = False

    @model_validator(mode="after")
    def _laplacian(self) -> ViscosityParams:
        if self.method != "explicit" and self.laplacian == "mcg03":
            raise ValueError('laplacian "weiler" or "morris" with an implicit method')
        if self.method == "explicit" and self.warm_start:
            raise ValueError('warm_start = true needs method "implicit" or "auto" (it starts the CG solve)')
        return self

    @property
    def operator(self) -> str:
        return self.laplacian
