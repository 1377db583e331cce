"""The term protocol: a `Part` (solver/parts.py) that a shot switches on with `[terms.<name>]`.

A term class declares its parameter model (`Params`, taichi-free, in pipeline/shot/terms/),
its phase, roles, fields, services and cache attributes, and implements only the hooks it uses.
"""

from __future__ import annotations

import math

from ..parts import Part


class Term(Part):
    Params: type = None  # the pydantic model of its [terms.<name>] table

    def __init__(self, params, ctx):
        self.params = params
        self.ctx = ctx


def acceleration_step(ctx, max_accel_sq: float, name: str) -> tuple[float, str]:
    """The step limit of a term that adds an acceleration outside the pair sums (flow control), as
    the schemes limit theirs: dt ≤ force_factor √(spacing / max |a|), from the last substep's max |a|²."""
    a = math.sqrt(max(float(max_accel_sq), 0.0))
    if a <= 0.0:
        return float("inf"), name
    return float(ctx.solver.force_factor) * math.sqrt(ctx.min_spacing / a), name
