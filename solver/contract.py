"""What the solver adds to the cache contract (pipeline/cache/schema.py) beyond the core
attributes: the restart state of the solids. Terms, services and schemes add their own through
their `attributes` (solver/parts.py)."""

from __future__ import annotations

from pipeline.cache import CORE_ATTRIBUTES, Attribute

SOLVER_ATTRIBUTES = (
    Attribute("normal", "float32", (3,), "1", "outward colour-field normal of solid particles (0 for liquid)"),
    Attribute("depth", "float32", (), "m", "distance of a solid particle below its surface (0 for liquid)"),
)


def cache_attributes(parts) -> tuple[Attribute, ...]:
    """The whole attribute table of a run: core, solver, then each part's in hook order."""
    return CORE_ATTRIBUTES + SOLVER_ATTRIBUTES + tuple(a for p in parts for a in p.attributes)
