"""What the substep is made of: terms (physics the shot switches on), services (state several
terms share: the heat budget, the surface field, the per-object tables) and the pressure scheme.

A part declares, as class attributes, everything that is its own:

    phase       where its hooks run in the substep (`Phase`; within one phase terms run in the
                registry's order, then the services of that phase)
    roles       what the rest of the solver must know about it (`Role`)
    fields      per-particle Taichi fields it needs: name -> (dtype, vector width or 0)
    services    the shared services it requests from the context (their fields come along)
    attributes  cache attributes it writes (restart state), with units: `pipeline.cache.Attribute`

and implements only the hooks it uses (the scheme calls a Python hook of every part in phase
order; the `ti.func` hooks are compiled into the scheme's pair loops with `ti.static`, so a part
that is not there compiles nothing):

    begin_frame()                             python, at the start of each frame's substeps (a resumed
                                              run starts its first frame from the same state)
    begin_substep(dt)                         python, right after the neighbour build
    density_extra(i, rho) -> f32              ti.func, added to ρ_i of a liquid particle
    after_density()                           python, density known (solid density, μ)
    accel_pair(i, j, rij, r, grad) -> vec3    ti.func, acceleration on liquid i from neighbour j
    accel_wall_map(i) -> vec3                 ti.func, acceleration on liquid i from the domain walls
                                              when they are a map ([domain] walls = "map")
    absorption_scale(i) -> f32                ti.func, factor on the heat absorption δ of particle i
                                              (radiation multiplies every such part's in)
    after_velocity(dt)                        python, after v* = v + a Δt
    end_substep(dt)                           python, after the position update
    dt_limit() -> (seconds, reason)           python, the largest stable step it allows
A part with `on_heat_clock` (the heat sources, the budget, the surface field) may run at the heat
step of `[solver] heat_step = "own"`: several substeps long, bounded by the heat limits alone.

Classmethods: `variant(params)`, the class that implements the part for its parameters (the
viscosity's explicit force or implicit solve: the fields allocated are that class's); capacity,
`max_dynamic(params, dynamic)`, the most dynamic particles the part may make, and
`max_neighbours(params, base)`, the room each neighbour list needs with it.
Restart: `begin_run()` on a fresh run, `restore(meta)` on a resume, `restart_meta()` what the frame
carries for it, `stats()` what the run reports.
"""

from __future__ import annotations

import enum


class Phase(enum.IntEnum):
    """Where a part's hooks run within a substep (seed figs. 9 and 10: heat first)."""

    HEAT = 0  # heat sources add power, the budget turns it into enthalpy; phase change follows it
    SOLID = 1  # solids move (elasticity) before the boundary they form is read
    BOUNDARY = 2  # ghost densities and velocities of solid particles (seed eq. 16)
    VISCOSITY = 3  # viscous forces or the implicit viscous solve, which read ghost velocities
    SMOOTHING = 4  # XSPH, the last velocity correction before the position update


class Role(enum.Enum):
    HEAT_SOURCE = "adds power to the heat budget"
    SURFACE = "reads the colour-field surface (area, normal)"
    CHANGES_H = "changes kernel sizes (the grid's uniform-h path is off)"
    CHANGES_COUNT = "adds or removes particles"
    READS_KERNEL_VALUES = "reads W_ij of the density pass from the grid"
    RESTART_STATE = "carries restart state in the frame meta"


class Part:
    name = "part"
    phase: Phase = Phase.HEAT
    roles: frozenset = frozenset()
    fields: dict = {}
    services: tuple = ()
    attributes: tuple = ()
    # a heat part: with `[solver] heat_step = "own"` its begin/end_substep hooks run only on heat
    # steps, with the heat step's dt, and its dt_limit bounds the heat step, not the substep
    on_heat_clock: bool = False

    def has(self, hook: str) -> bool:
        """Whether this part implements `hook` (the scheme calls only those)."""
        return getattr(type(self), hook, None) is not getattr(Part, hook, None)

    # ------------------------------------------------------------ hooks (no-ops unless overridden)
    def begin_frame(self):
        pass

    def begin_substep(self, dt: float):
        pass

    def after_density(self):
        pass

    def after_velocity(self, dt: float):
        pass

    def end_substep(self, dt: float):
        pass

    def density_extra(self, i, rho):  # pragma: no cover - a ti.func where overridden
        raise NotImplementedError

    def accel_pair(self, i, j, rij, r, grad):  # pragma: no cover - a ti.func where overridden
        raise NotImplementedError

    def accel_wall_map(self, i):  # pragma: no cover - a ti.func where overridden
        raise NotImplementedError

    def absorption_scale(self, i):  # pragma: no cover - a ti.func where overridden
        raise NotImplementedError

    def dt_limit(self) -> tuple[float, str]:
        return float("inf"), self.name

    def manifest_controls(self) -> list[dict]:
        """The flow-control curves this part steers by, as the cache records them."""
        return []

    @classmethod
    def variant(cls, params) -> type:
        """The class that implements this part for these parameters: a term with several methods
        picks one, whose fields and attributes are then the ones allocated and cached."""
        return cls

    @classmethod
    def max_neighbours(cls, params, base: int) -> int:
        """Room in each neighbour list with this part, given solver.max_neighbors (`base`)."""
        return base

    @classmethod
    def max_dynamic(cls, params, dynamic: int) -> int:
        """The most dynamic particles a run of `dynamic` seeded ones may hold with this part (the
        state reserves the room up front: Taichi fields do not grow)."""
        return dynamic

    # ------------------------------------------------------------ restart and reporting
    def begin_run(self) -> None:
        """A fresh run begins (initial conditions that depend on the part)."""

    def restore(self, meta: dict) -> None:
        """A resumed run begins from a frame whose meta `restart_meta` wrote."""

    def restart_meta(self) -> dict:
        return {}

    def stats(self) -> dict:
        return {}


def hook_order(parts: list) -> list:
    """Parts in the order their Python hooks run: by phase, terms before the services of their
    phase, otherwise in the order given (the registry's)."""
    from .terms.base import Term

    return sorted(parts, key=lambda p: (p.phase, 0 if isinstance(p, Term) else 1))


class Service(Part):
    """State that several parts share, built once on the first `ctx.require(ServiceClass)`; the
    parts that use it list it in their `services` so its fields are allocated with the state."""

    def __init__(self, ctx):
        self.ctx = ctx
