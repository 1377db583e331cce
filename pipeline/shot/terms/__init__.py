"""Every physics term by name: the one list of them. A shot switches a term on with its
`[terms.<name>]` table; none of them is a valid choice too (an empty `[terms]` runs the pressure
scheme and gravity only).

Each entry is the term's parameter model (its module here: what the shot file may say, no
solver and no Taichi, so that render and export can read shots) and where its implementation
lives (`solver/terms/`, imported only when a simulation is assembled; the order of the hooks
and the term's roles come from that class: `phase`, `roles`; within one phase, terms run in the
order listed here).
"""

from __future__ import annotations

from typing import NamedTuple

from .conduction import ConductionParams
from .control import PathControlParams, ShapeControlParams
from .elasticity import ElasticityParams
from .emission import EmissionParams
from .ghost import GhostParams
from .phase_change import PhaseChangeParams
from .radiation import RadiationParams
from .rigid import RigidRemnantsParams
from .splitting import SplittingParams
from .surface_tension import AdhesionParams, SurfaceTensionParams
from .viscoelasticity import ViscoelasticityParams
from .viscosity import ViscosityParams
from .xsph import XsphParams


class TermEntry(NamedTuple):
    params: type  # the pydantic model of [terms.<name>]
    implementation: str  # "module:Class" under solver.terms


TERMS: dict[str, TermEntry] = {
    "radiation": TermEntry(RadiationParams, "radiation:Radiation"),  # seed eq. 19, cube depth maps
    "emission": TermEntry(EmissionParams, "emission:Emission"),  # seed eqs. 20-21
    "conduction": TermEntry(ConductionParams, "conduction:Conduction"),  # seed eqs. 22-25, Cleary & Monaghan
    "phase_change": TermEntry(PhaseChangeParams, "phase_change:PhaseChange"),  # enthalpy, seed fig. 10
    "elasticity": TermEntry(ElasticityParams, "elasticity:Elasticity"),  # corotated linear SPH
    "rigid_remnants": TermEntry(RigidRemnantsParams, "rigid:RigidRemnants"),  # Akinci et al. 2012 coupling
    "ghost": TermEntry(GhostParams, "ghost:GhostSph"),  # seed section 3.2.2, Schechter & Bridson 2012
    "viscosity": TermEntry(ViscosityParams, "viscosity:Viscosity"),  # seed eqs. 9/29; Weiler et al. 2018
    # upper-convected Maxwell melt, G(T) and μ(T) (seed abstract); after the viscosity, whose solve it shares
    "viscoelasticity": TermEntry(ViscoelasticityParams, "viscoelasticity:Viscoelasticity"),
    "surface_tension": TermEntry(SurfaceTensionParams, "surface_tension:SurfaceTension"),  # Akinci et al. 2013
    "adhesion": TermEntry(AdhesionParams, "surface_tension:Adhesion"),  # Akinci et al. 2013
    "xsph": TermEntry(XsphParams, "xsph:Xsph"),  # seed eq. 14
    "splitting": TermEntry(SplittingParams, "splitting:AdaptiveSplitting"),  # seed section 3.4, eqs. 26-29
    "path_control": TermEntry(PathControlParams, "path_control:PathControl"),  # seed section 3.5.1, eqs. 30-35
    "shape_control": TermEntry(ShapeControlParams, "shape_control:ShapeControl"),  # seed section 3.5.2, eqs. 36-37
}
