"""[terms.splitting]: adaptive particle splitting where a thread forms (seed section 3.4), and
merging back where split particles come to rest in bulk."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from ..base import PositiveFloat, Spec


class MergeParams(Spec):
    """Merging back (after Winchenbach, Hochstetter & Kolb 2017): `children` + 1 particles of one
    level, calm and in bulk, become one particle of the level below (the inverse of a split)."""

    enabled: bool = True
    every: Annotated[int, Field(ge=1, le=10000)] = 10  # substeps between merge passes
    # a particle slower than this (m/s), with its partners moving within it of each other, is at rest
    max_speed: PositiveFloat = 0.02
    # neighbours at least this many: in bulk (a thread's particles have a handful)
    min_neighbours: Annotated[int, Field(ge=1, le=1000)] = 20


class SplittingParams(Spec):
    """Split liquid particle i into itself and `children` lighter particles placed behind it when
    the external force (gravity and the pressure of the ghost solid particles) outweighs the internal
    one (pressure and viscosity from liquid neighbours) and opposes it (seed §3.4):
    internal_floor ‖a_ext‖ ≤ ‖a_int‖ < ‖a_ext‖ / force_ratio and a_ext · a_int < −opposition ‖a_ext‖ ‖a_int‖.
    Masses and kernel sizes by seed eqs. 26-27, mixed sizes in every pair sum by eqs. 28-29."""

    children: Annotated[int, Field(ge=1, le=7)] = 2  # s, the seed's fig. 12: 2
    max_level: Annotated[int, Field(ge=1, le=6)] = 3  # the seed: 3 (deeper splits were unstable)
    force_ratio: Annotated[float, Field(ge=1.0, le=100.0)] = 1.25
    opposition: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.0  # cosine of the angle past 90°
    # an internal force below this fraction of the external one is no thread holding on (a falling
    # drop's pressure and viscosity are noise about zero, whose sign the opposition test would read)
    internal_floor: Annotated[float, Field(ge=0.0, lt=1.0)] = 0.1
    # only where the liquid is thin: the fill Σ_j (m_j / ρ0) W_ij over liquid and solid neighbours (the
    # density sum without air ghosts, over rest) is 1 in bulk and against a wall, 0.85 in a flat free
    # surface, 0.72 along an edge or a strand two particles thick, 0.48 along a single file (cubic
    # kernel, support 2 spacings). In bulk the children over-compress (the group's density rose
    # 30-50 % above rest in a lattice), a pressure kick that splashed a landing drop apart
    max_fill: Annotated[float, Field(gt=0.0, le=1.0)] = 0.75
    # the nearest liquid neighbour behind i (within 60° of −v̂ and the kernel radius) more than this many
    # of i's spacings away: the thread is stretched there and the children have room (closer, they
    # would crowd in; a seeded lattice is at exactly 1, and a split group at a third of its gap, so
    # neither splits again before it stretches)
    min_gap: Annotated[float, Field(ge=0.0, le=2.0)] = 1.2
    # slower particles never split: a resting pool's hydrostatic balance meets the force test at noise level
    min_speed: Annotated[float, Field(ge=0.0)] = 0.02
    # dynamic particles the run may hold at most (capacity is reserved for them up front; a split that
    # would need more stops the run with the number needed); None: 4 × the shot's dynamic particles
    max_particles: Annotated[int, Field(ge=1, le=50_000_000)] | None = None
    merge: MergeParams = MergeParams()
