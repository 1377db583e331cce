"""Every validation case, by name, in the order `tallow validate` lists and runs them.

A case is `run(quick, arch) -> CaseResult`; its one-line description is the first line of that
function's docstring (nowhere else). `quick`: the case has a small variant, `run(True, arch)`,
the one the test suite and `tallow validate --quick` run.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from . import flow, heat, splitting, stability, viscoelastic, walls
from .common import CaseResult


@dataclass(frozen=True)
class Case:
    run: Callable[[bool, str], CaseResult]
    quick: bool

    def __post_init__(self):
        if not (self.run.__doc__ or "").strip():
            raise TypeError(f"validation case {self.run.__qualname__}: its docstring is its description")

    @property
    def description(self) -> str:
        return self.run.__doc__.strip().splitlines()[0]

    def __call__(self, quick: bool, arch: str) -> CaseResult:
        return self.run(quick and self.quick, arch)


CASES: dict[str, Case] = {
    # flow
    "hydrostatic": Case(flow.hydrostatic, quick=True),
    "poiseuille": Case(flow.poiseuille, quick=True),
    "dambreak": Case(flow.dambreak, quick=True),
    "stickiness": Case(flow.stickiness, quick=True),
    # the tank's walls as a map instead of particles (solver/wall_map.py)
    "hydrostatic_map": Case(flow.hydrostatic_map, quick=True),
    "poiseuille_map": Case(flow.poiseuille_map, quick=True),
    "dambreak_map": Case(flow.dambreak_map, quick=True),
    "hydrostatic_dfsph_map": Case(stability.hydrostatic_dfsph_map, quick=True),
    # colliders as volume maps instead of particles (solver/collider_map.py)
    "stickiness_map": Case(flow.stickiness_map, quick=True),
    "bowl_map": Case(walls.bowl_map, quick=True),
    "stefan_map": Case(heat.stefan_map, quick=True),
    "point_source_map": Case(heat.point_source_map, quick=True),
    # walls and rotation
    "film_flow": Case(walls.film_flow, quick=True),
    "spinning_blob": Case(walls.spinning_blob, quick=True),
    "falling_remnant": Case(walls.falling_remnant, quick=True),
    # heat
    "gaussian_conduction": Case(heat.gaussian_conduction, quick=True),
    "stefan": Case(heat.stefan, quick=True),
    "radiative_cooling": Case(heat.radiative_cooling, quick=True),
    "point_source": Case(heat.point_source, quick=True),
    # stability
    "hydrostatic_dfsph": Case(stability.hydrostatic_dfsph, quick=True),
    "poiseuille_implicit": Case(stability.poiseuille_implicit, quick=True),
    "cantilever": Case(stability.cantilever, quick=True),
    "viscosity_sweep": Case(stability.viscosity_sweep, quick=True),
    # the viscoelastic melt ([terms.viscoelasticity])
    "maxwell_relaxation": Case(viscoelastic.maxwell_relaxation, quick=True),
    "maxwell_poiseuille": Case(viscoelastic.maxwell_poiseuille, quick=True),
    "maxwell_newtonian_limit": Case(viscoelastic.maxwell_newtonian_limit, quick=True),
    "viscoelastic_sweep": Case(viscoelastic.viscoelastic_sweep, quick=True),
    # adaptive splitting
    "split_mass": Case(splitting.split_mass, quick=True),
    "hydrostatic_band": Case(splitting.hydrostatic_band, quick=True),
}
