"""Every physics term by name: the one place that lists them. A shot switches a term on with its
`[terms.<name>]` table; none of them is a valid choice too (an empty `[terms]` runs the pressure
scheme and gravity only).

This module is taichi-free: the shot schema reads each term's parameter model from here. The
implementation (`module:Class`, relative to `solver.terms`) is imported only when a simulation
is assembled, and the hook order and roles come from the classes (`Part.phase`, `Part.roles`;
within one phase, terms run in the order listed here).
"""

from __future__ import annotations

import importlib
from typing import NamedTuple

from .conduction.params import ConductionParams
from .elasticity.params import ElasticityParams
from .emission.params import EmissionParams
from .ghost.params import GhostParams
from .phase_change.params import PhaseChangeParams
from .radiation.params import RadiationParams
from .viscosity.params import ViscosityParams
from .xsph.params import XsphParams


class TermEntry(NamedTuple):
    params: type  # the pydantic model of [terms.<name>]
    implementation: str  # "package.module:Class" under solver.terms


TERMS: dict[str, TermEntry] = {
    "radiation": TermEntry(RadiationParams, "radiation.term:Radiation"),  # seed eq. 19, cube depth maps
    "emission": TermEntry(EmissionParams, "emission.term:Emission"),  # seed eqs. 20-21
    "conduction": TermEntry(ConductionParams, "conduction.term:Conduction"),  # seed eqs. 22-25
    "phase_change": TermEntry(PhaseChangeParams, "phase_change.term:PhaseChange"),  # seed fig. 10
    "elasticity": TermEntry(ElasticityParams, "elasticity.term:Elasticity"),  # corotated linear SPH
    "ghost": TermEntry(GhostParams, "ghost.term:GhostSph"),  # seed section 3.2.2
    "viscosity": TermEntry(ViscosityParams, "viscosity.term:Viscosity"),  # seed eqs. 9/29, Weiler 2018
    "xsph": TermEntry(XsphParams, "xsph.term:Xsph"),  # seed eq. 14
}


def term_class(name: str) -> type:
    """The implementation of term `name` (imports Taichi)."""
    module, cls = TERMS[name].implementation.split(":")
    return getattr(importlib.import_module(f"{__package__}.{module}"), cls)


def selected_classes(names) -> list[tuple[str, type]]:
    """(name, class) of the selected terms in hook order: by declared phase, then as listed here."""
    listed = [n for n in TERMS if n in set(names)]
    classes = [(n, term_class(n)) for n in listed]
    return sorted(classes, key=lambda nc: nc[1].phase)  # stable: registry order within a phase
