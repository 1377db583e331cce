"""A simulation's parts put together from the shot: the seeded layout, the particle state with
the fields every selected part declares, the neighbour grid, the context, the services the parts
request, the terms in hook order and the pressure scheme. Nothing here knows a term by name:
what the grid and the state must provide comes from the parts' declarations (solver/parts.py)."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from pipeline.constants import ZERO_CELSIUS
from pipeline.shot import LoadedShot

from . import loops, runtime
from .layout import Layout, build_layout, calibrate_relaxed, solid_normals
from .parts import Role, hook_order

log = logging.getLogger("tallow")


@dataclass
class Assembly:
    arch: str
    layout: Layout
    state: object
    grid: object
    ctx: object
    terms: list  # in hook order
    parts: list  # terms and services in hook order (what the scheme calls)
    scheme: object
    sound_speed: float


def declared_services(classes) -> list:
    """Every service class the parts list, with the services those list in turn, first come first."""
    out: list = []
    todo = [svc for cls in classes for svc in cls.services]
    while todo:
        svc = todo.pop(0)
        if svc not in out:
            out.append(svc)
            todo.extend(svc.services)
    return out


def _map_friction(spec, collider) -> float:
    """Eq. 16's α of a map collider: its own `friction`, else the ghost term's; no-slip (0) without
    the ghost term, as for particle colliders (viscosity.py)."""
    from .terms.ghost import collider_friction

    return 0.0 if spec.terms.ghost is None else collider_friction(collider, spec.terms.ghost.friction)


def assemble(shot: LoadedShot, arch: str = "cpu", restart: tuple[dict, dict] | None = None) -> Assembly:
    """Build every part of the shot's simulation; `restart` = (arrays, meta) of a cache frame."""
    from .boundary_map import BoundaryMaps
    from .context import Context
    from .kernels import KernelSet
    from .neighbors import NeighborGrid
    from .schemes.registry import SCHEMES
    from .state import ParticleState
    from .terms.registry import selected_classes
    from .wall_map import closed_faces

    arch = runtime.init(arch)
    spec = shot.spec
    sol = spec.solver
    layout = build_layout(shot, calibrate=False)  # calibrated below, once the maps exist
    arrays, meta = (layout.arrays, {}) if restart is None else restart
    n_boundary = int(np.count_nonzero(arrays["phase"] == 2))
    # before any of this simulation's kernels compiles; from the seeded count, so that a resumed run
    # (its count changed by splitting) makes the uninterrupted run's choice
    seeded_count = len(layout.arrays["id"])
    if loops.choose(sol.loops, arch, seeded_count):
        log.info("particle loops inline (%d particles seeded; [solver] loops = %r)", seeded_count, sol.loops)

    selected = [(n, cls.variant(getattr(spec.terms, n))) for n, cls in selected_classes(spec.terms.enabled())]
    term_classes = [cls for _, cls in selected]
    scheme_cls = SCHEMES[sol.scheme]
    services = declared_services([*term_classes, scheme_cls])
    declaring = [*services, *term_classes, scheme_cls]
    fields: dict = {}
    for cls in [*term_classes, *services, scheme_cls]:
        fields.update(cls.fields)
    cached = {a.name: a.dtype for cls in declaring for a in cls.attributes}
    # room for what the parts may add (splitting), from the seeded count: a resumed run gets the same
    seeded = len(layout.arrays["id"]) - layout.n_boundary
    room = max([seeded, *(cls.max_dynamic(getattr(spec.terms, name), seeded) for name, cls in selected)])
    state = ParticleState(n_boundary + max(room, len(arrays["id"]) - n_boundary), fields, cached)
    if not arrays["normal"].any():
        period = [float(b - a) if p else 0.0 for a, b, p in zip(spec.domain.min, spec.domain.max, spec.domain.periodic)]
        arrays = dict(arrays, normal=solid_normals(arrays, layout.max_h, period))

    dmin, dmax = np.asarray(spec.domain.min), np.asarray(spec.domain.max)
    periodic = np.asarray(spec.domain.periodic)
    # short periodic axes (the cell stencil would visit one cell twice) are refused by load_shot
    pad = np.where(periodic, 0.0, 2 * layout.max_h + layout.min_spacing)
    roles = set().union(*(cls.roles for cls in term_classes))
    h = arrays["h"]
    grid = NeighborGrid(
        state,
        dmin - pad,
        (dmax - dmin) + 2 * pad,
        layout.max_h,
        periodic=tuple(periodic),
        max_neighbors=max(
            [sol.max_neighbors, *(cls.max_neighbours(getattr(spec.terms, n), sol.max_neighbors) for n, cls in selected)]
        ),
        uniform_h=bool(np.all(h == np.float32(layout.max_h))) and Role.CHANGES_H not in roles,
        kernel_values=Role.READS_KERNEL_VALUES in roles,
        skin=sol.skin,
    )
    mixed = Role.CHANGES_H in roles
    kernels = KernelSet(sol.kernel, mixed=mixed)
    d = spec.domain
    box = None
    if d.walls == "map" and closed_faces(d.open_top, d.periodic):  # the walls take the ghost term's α
        box = (dmin, dmax, d.open_top, d.periodic, spec.terms.ghost.friction if spec.terms.ghost is not None else 0.0)
    map_colliders = [
        (
            c.shape,
            layout.collider_meshes.get(k),
            _map_friction(spec, c),
            c.conductivity if c.conductivity is not None and spec.terms.conduction is not None else 0.0,
            c.temperature_c + ZERO_CELSIUS,
        )
        for k, c in enumerate(spec.colliders)
        if c.boundary == "map"
    ]
    walls = None  # a shot without map boundaries builds no table
    if box is not None or map_colliders:
        walls = BoundaryMaps(kernels, state.capacity, sol.support_factor, box, map_colliders, layout.max_h)
    if restart is None:  # a resumed run reads its masses from the cache
        calibrate_relaxed(spec, layout, None if walls is None else walls.share_at)
    state.load(arrays, n_boundary)
    ctx = Context(
        state=state,
        grid=grid,
        kernels=kernels,
        shot=shot,
        layout=layout,
        selected=tuple(name for name, _ in selected),
        services_allowed=tuple(services),
        mixed_sizes=mixed,
        walls=walls,
    )
    terms = [cls(getattr(spec.terms, name), ctx) for name, cls in selected]
    for svc in services:  # a service no term touched yet (the scheme's) is built now, in declared order
        ctx.require(svc)
    parts = hook_order([*terms, *(ctx.services[svc] for svc in services)])
    sound_speed = scheme_cls.sound_speed_for(shot, layout)
    scheme = scheme_cls(
        getattr(sol, sol.scheme), ctx, parts, sound_speed=sound_speed, cfl=sol.cfl, force_factor=sol.force_factor
    )
    ctx.scheme = scheme
    for part in [*(ctx.services[svc] for svc in services), *terms, scheme]:
        if restart is None:
            part.begin_run()
        else:
            part.restore(meta)
    return Assembly(
        arch=arch,
        layout=layout,
        state=state,
        grid=grid,
        ctx=ctx,
        terms=terms,
        parts=parts,
        scheme=scheme,
        sound_speed=sound_speed,
    )
