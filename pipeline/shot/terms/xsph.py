"""[terms.xsph]: XSPH velocity smoothing (Monaghan 1989; seed eq. 14)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from ..base import Spec


class XsphParams(Spec):
    """XSPH velocity smoothing, seed eq. 14."""

    epsilon: Annotated[float, Field(ge=0, le=1)] = 0.5
