"""The term protocol. A term declares its parameters (from the shot), the extra particle fields
it needs, the stable time step it allows, and implements only the hooks it uses:

    begin_substep(dt)                 python, right after the neighbour build (heat: seed step 2)
    density_extra(i, rho) -> f32     added to ρ_i of liquid particles, given their pair sum (ti.func)
    after_density()                   python, may launch kernels (e.g. solid density)
    accel_pair(i, j, rij, r, grad) -> vec3  acceleration on liquid i from neighbour j, ∇W_ij given (ti.func)
    after_velocity(dt)                python, may launch kernels (ghost velocity, XSPH)
    end_substep(dt)                   python, after the position update (phase change, splitting)
    dt_limit() -> (seconds, reason)   python

The scheme composes the selected terms with ti.static loops, so a term that is not selected
compiles nothing.
"""


HOOKS = ("begin_substep", "density_extra", "after_density", "accel_pair", "after_velocity", "end_substep")


class Term:
    name = "term"
    fields: dict = {}  # name -> (taichi dtype, vector width or 0)
    changes_h = False  # a term that changes kernel sizes (splitting) turns the grid's uniform-h path off
    reads_kernel_values = False  # reads W_ij of the density pass from the grid (before positions move)

    def __init__(self, params, ctx):
        self.params = params
        self.ctx = ctx

    def has(self, hook: str) -> bool:
        return getattr(type(self), hook, None) is not getattr(Term, hook, None)

    def dt_limit(self) -> tuple[float, str]:
        return float("inf"), self.name

    # default no-op hooks (never compiled: the scheme only calls hooks a term overrides)
    def begin_substep(self, dt: float):
        pass

    def end_substep(self, dt: float):
        pass

    def density_extra(self, i, rho):  # pragma: no cover
        raise NotImplementedError

    def after_density(self):
        pass

    def accel_pair(self, i, j, rij, r, grad):  # pragma: no cover
        raise NotImplementedError

    def after_velocity(self, dt: float):
        pass
