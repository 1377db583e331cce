"""What every part of a simulation shares: the state, the neighbour grid, the kernels, the shot
and its seeded layout, and the services the parts request (`require`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property


@dataclass
class Context:
    state: object
    grid: object
    kernels: object
    shot: object  # the LoadedShot
    layout: object  # the seeded Layout (solver/layout.py)
    selected: tuple  # names of the selected terms, in hook order
    services_allowed: tuple = ()  # the service classes whose fields the state holds
    services: dict = field(default_factory=dict)  # class -> instance, in the order first required
    mixed_sizes: bool = False  # particles of several kernel sizes (a part changes h: splitting)
    spacing_scale: float = 1.0  # the finest particle's spacing over the layout's (splitting sets it)
    scheme: object = None  # the pressure scheme, set once it is built (parts that read its pressure)
    walls: object = None  # the domain walls as a map (solver/wall_map.py) with `[domain] walls = "map"`

    @property
    def has_wall_map(self) -> bool:
        return self.walls is not None  # a Python bool for ti.static (Taichi scope has no `is not`)

    @property
    def solver(self):
        return self.shot.spec.solver  # the shot's [solver] section

    @property
    def gravity(self) -> tuple:
        return self.solver.gravity

    @property
    def min_spacing(self) -> float:
        """The finest particle spacing now (m): the step limits' length scale."""
        return self.layout.min_spacing * self.spacing_scale

    @property
    def max_h(self) -> float:
        return self.layout.max_h

    @cached_property
    def objects(self) -> tuple:
        """Per object index: {"name", "kind", "material"} (the manifest's objects)."""
        return tuple(self.layout.objects)

    @cached_property
    def materials(self) -> tuple:
        """Per object index: the resolved Material, None for colliders and walls."""
        return tuple(self.shot.materials.get(o["name"]) if o["kind"] == "object" else None for o in self.layout.objects)

    @property
    def rest(self) -> dict:
        """The seeded layout's arrays (by particle, boundary first): the rest state."""
        return self.layout.arrays

    def require(self, service_cls):
        """The shared service of this class, built on first request."""
        if service_cls not in self.services:
            if service_cls not in self.services_allowed:
                raise RuntimeError(f"{service_cls.__name__} is requested but no part declares it in `services`")
            self.services[service_cls] = service_cls(self)
        return self.services[service_cls]

    def service(self, service_cls):
        """The service of this class if some part requested it, else None."""
        return self.services.get(service_cls)

    @property
    def ghost_velocity(self):
        """The ghost term's per-solid velocity field (seed eq. 16), or None without that term."""
        return self.state.ghost_velocity if "ghost" in self.selected else None
