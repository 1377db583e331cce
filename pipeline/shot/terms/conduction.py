"""[terms.conduction]: heat conduction (Cleary & Monaghan 1999; seed eqs. 22-25)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from ..base import Spec


class ConductionParams(Spec):
    """Heat conduction, seed eqs. 22-25 in the Cleary & Monaghan 1999 form (harmonic mean of k
    across materials; exchange with colliders that set a conductivity)."""

    eta: Annotated[float, Field(gt=0, le=0.5)] = 0.1  # r^2 + (eta h)^2 regularisation (0.01 h^2)
