"""The term protocol: a `Part` (solver/parts.py) that a shot switches on with `[terms.<name>]`.

A term class declares its parameter model (`Params`, taichi-free, in pipeline/shot/terms/),
its phase, roles, fields, services and cache attributes, and implements only the hooks it uses.
"""

from __future__ import annotations

from ..parts import Part


class Term(Part):
    Params: type = None  # the pydantic model of its [terms.<name>] table

    def __init__(self, params, ctx):
        self.params = params
        self.ctx = ctx
