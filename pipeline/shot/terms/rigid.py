"""[terms.rigid_remnants]: the solid particles of an object move as rigid bodies, one per connected
cluster (solver/terms/rigid.py)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from ..base import Spec


class RigidRemnantsParams(Spec):
    """Each connected cluster of an object's solid particles is one rigid body under gravity, the
    liquid's pressure and viscous forces on it, and contact with colliders and walls."""

    objects: tuple[str, ...] | None = None  # the objects whose solids move; None: every object
    # spacings: two solid particles of one object this close belong to one cluster
    link: Annotated[float, Field(gt=1.0, le=3.0)] = 1.5
    # passes of sequential impulses over a cluster's contacts with colliders and walls per substep
    contact_iterations: Annotated[int, Field(ge=1, le=50)] = 4
