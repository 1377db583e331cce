"""How big a shot's set-up gets, before anything is allocated: particles, seeding lattices, the
neighbour grid. Each has a stated limit; a shot past one is refused with the numbers.

Counted from the spec alone (numpy and the standard library): primitive shapes from their
dimensions, mesh shapes from the bounds, volume and area of the loaded mesh (`MeshStats`, given by
the preflight in pipeline/preflight.py, which loads meshes; without them a mesh counts as empty
and the estimate is a lower bound). The sizes follow solver/layout.py and solver/seeding.py (what
is sampled) and solver/assembly.py with solver/neighbors.py (the grid); keep them in step.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from .errors import ShotProblem
from .model import Shot

# particles in all: objects, collider shells and domain walls (the solver's state is ~0.3 kB each)
MAX_PARTICLES = 50_000_000
# the largest lattice that seeding builds at once (an object's or collider's bounds, or the walled
# domain box, at its spacing); ~100 bytes a point while it is sampled
MAX_LATTICE_POINTS = 200_000_000
# neighbour-grid cells of half the kernel support over the padded domain (int32 counts and offsets)
MAX_GRID_CELLS = 1 << 28


@dataclass(frozen=True)
class MeshStats:
    """A loaded, placed mesh: its bounds (m), volume (m³) and surface area (m²)."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    volume: float
    area: float


@dataclass(frozen=True)
class Estimate:
    objects: tuple[float, ...]  # particles per object
    colliders: tuple[float, ...]  # boundary particles per collider shell
    walls: float  # boundary particles of the domain walls
    lattices: dict[str, float] = field(default_factory=dict)  # key path -> lattice points seeding builds
    grid_cells: float = 0.0
    grid_dims: tuple[float, float, float] = (0.0, 0.0, 0.0)
    grid_cell_size: float = 0.0

    @property
    def particles(self) -> float:
        return sum(self.objects) + sum(self.colliders) + self.walls


def spacings(spec: Shot) -> tuple[float, float]:
    """(finest object spacing, largest kernel support): the walls' spacing and the grid's cell."""
    return (
        min(o.spacing for o in spec.objects),
        spec.solver.support_factor * max(o.spacing for o in spec.objects),
    )


def seeded_spacing(spec: Shot, obj) -> float:
    """An object's lattice spacing: its `spacing`, finer when it is seeded pre-split (eq. 27)."""
    split = spec.terms.splitting
    if not obj.split_level or split is None:
        return obj.spacing
    return obj.spacing * (split.children + 1) ** (-obj.split_level / 3.0)


def reserved_dynamic(spec: Shot, est: Estimate) -> float:
    """The dynamic particles the state holds room for: the seeded ones, or with splitting its
    max_particles (default 4 x the seeded; solver/terms/splitting.py)."""
    seeded = sum(est.objects)
    split = spec.terms.splitting
    if split is None:
        return seeded
    return max(seeded, split.max_particles if split.max_particles is not None else 4 * seeded)


def estimate(spec: Shot, meshes: Mapping[str, MeshStats] | None = None) -> Estimate:
    from .load import shape_bounds

    meshes = meshes or {}
    min_spacing, max_h = spacings(spec)
    lattices: dict[str, float] = {}

    objects = []
    for i, obj in enumerate(spec.objects):
        key, s = f"objects[{i}]", seeded_spacing(spec, obj)
        mesh = meshes.get(f"{key}.shape.path")
        b = _bounds(obj.shape, mesh, shape_bounds)
        objects.append(_volume(obj.shape, mesh) / s**3)
        if b is not None:
            lattices[key] = _lattice_points(b[0], b[1], s, pad=s)

    colliders = []
    for c, col in enumerate(spec.colliders):
        key = f"colliders[{c}]"
        s = col.spacing or min_spacing
        thickness = col.layers * s if col.layers else max_h
        mesh = meshes.get(f"{key}.shape.path")
        colliders.append(_shell_volume(col.shape, mesh, thickness) / s**3)
        b = _bounds(col.shape, mesh, shape_bounds)
        if b is not None:
            lattices[key] = _lattice_points(b[0], b[1], s, pad=thickness if col.shape.type == "plane" else 0.0)

    d = spec.domain
    walls = 0.0
    if d.walls == "particles":
        layers = max(1, math.ceil(max_h / min_spacing - 1e-9))
        lo = [a if p else a - layers * min_spacing for a, p in zip(d.min, d.periodic)]
        hi = [b if p else b + layers * min_spacing for b, p in zip(d.max, d.periodic)]
        if d.open_top:
            hi[1] = d.max[1]
        box = _prod(h - l for l, h in zip(lo, hi))
        inner = _prod(b - a for a, b in zip(d.min, d.max))
        walls = max(box - inner, 0.0) / min_spacing**3
        lattices["domain.walls"] = _lattice_points(lo, hi, min_spacing)

    cell = max_h / 2  # NeighborGrid(cells_per_support=2) over the domain padded by 2 h + s
    dims = tuple(
        max(math.floor(min((b - a + (0.0 if p else 2 * (2 * max_h + min_spacing))) / cell, 1e300)), 1)
        for a, b, p in zip(d.min, d.max, d.periodic)
    )
    return Estimate(tuple(objects), tuple(colliders), walls, lattices, _prod(dims), dims, cell)


def problems(path: Path, spec: Shot, est: Estimate) -> list[ShotProblem]:
    """The limits an estimate breaks, each with its numbers."""
    out = []
    split = spec.terms.splitting
    if split is not None and split.max_particles is not None and split.max_particles < 0.9 * sum(est.objects):
        out.append(
            ShotProblem(
                path,
                "terms.splitting.max_particles",
                "at least the dynamic particles the objects seed (room for what splitting adds beyond them)",
                f"{split.max_particles:,} against about {_n(sum(est.objects))} seeded",
            )
        )
    reserved = reserved_dynamic(spec, est) + sum(est.colliders) + est.walls
    if split is not None and reserved > MAX_PARTICLES >= est.particles:
        out.append(
            ShotProblem(
                path,
                "terms.splitting.max_particles",
                f"at most {MAX_PARTICLES:,} particles in all, the room splitting reserves included",
                f"about {_n(reserved)}",
            )
        )
    if est.particles > MAX_PARTICLES:
        parts = [f"objects {_n(sum(est.objects))}", f"collider shells {_n(sum(est.colliders))}"]
        if spec.domain.walls == "particles":
            parts.append(f"domain walls {_n(est.walls)}")
        key = "domain.walls" if est.walls > max(sum(est.objects), sum(est.colliders)) else _largest_part(est)
        out.append(
            ShotProblem(
                path,
                key,
                f"at most {MAX_PARTICLES:,} particles in all (objects, collider shells and domain walls at their spacing)",
                f"about {_n(est.particles)}: {', '.join(parts)}",
            )
        )
    for key, points in est.lattices.items():
        if points > MAX_LATTICE_POINTS:
            what = "the walled domain box" if key == "domain.walls" else "its bounding box"
            out.append(
                ShotProblem(
                    path,
                    key,
                    f"at most {MAX_LATTICE_POINTS:,} lattice points sampled at once ({what} at its spacing)",
                    f"about {_n(points)}",
                )
            )
    if est.grid_cells > MAX_GRID_CELLS:
        dims = " x ".join(_n(x) for x in est.grid_dims)
        out.append(
            ShotProblem(
                path,
                "domain",
                f"at most {MAX_GRID_CELLS:,} neighbour-grid cells (the domain, padded by two kernel supports, "
                f"in cells of half the support, {est.grid_cell_size:.3g} m)",
                f"{dims} = about {_n(est.grid_cells)} cells",
            )
        )
    return out


def _largest_part(est: Estimate) -> str:
    if sum(est.colliders) > sum(est.objects):
        return f"colliders[{max(range(len(est.colliders)), key=est.colliders.__getitem__)}]"
    return f"objects[{max(range(len(est.objects)), key=est.objects.__getitem__)}]"


def _bounds(shape, mesh: MeshStats | None, shape_bounds):
    if shape.type == "mesh":
        return (mesh.lo, mesh.hi) if mesh is not None else None
    return shape_bounds(shape)


def _volume(shape, mesh: MeshStats | None) -> float:
    t = shape.type
    if t == "box":
        return _prod(b - a for a, b in zip(shape.min, shape.max))
    if t == "sphere":
        return 4.0 / 3.0 * math.pi * shape.radius**3
    if t == "cylinder":
        return math.pi * shape.radius**2 * shape.height
    if t == "mesh":
        return mesh.volume if mesh is not None else 0.0
    return 0.0


def _shell_volume(shape, mesh: MeshStats | None, t: float) -> float:
    """Volume within `t` inside the surface: where collider boundary particles go."""
    kind = shape.type
    if kind == "box":
        dims = [b - a for a, b in zip(shape.min, shape.max)]
        return _prod(dims) - _prod(max(x - 2 * t, 0.0) for x in dims)
    if kind == "sphere":
        return 4.0 / 3.0 * math.pi * (shape.radius**3 - max(shape.radius - t, 0.0) ** 3)
    if kind == "cylinder":
        r, h = shape.radius, shape.height
        return math.pi * (r * r * h - max(r - t, 0.0) ** 2 * max(h - 2 * t, 0.0))
    if kind == "plane":
        return shape.size[0] * shape.size[1] * t
    if kind == "mesh" and mesh is not None:
        return min(mesh.volume, mesh.area * t)
    return 0.0


def _lattice_points(lo, hi, s: float, pad: float = 0.0) -> float:
    return _prod(max((h - l + 2 * pad) / s, 0.0) + 1 for l, h in zip(lo, hi))


def _prod(values) -> float:
    out = 1.0
    for v in values:
        out *= float(v)
    return out


def _n(x: float) -> str:
    """A count for a message: 1,234,567 or 3.6e+12."""
    if not math.isfinite(x) or x >= 1e15:
        return f"{x:.2g}"
    return f"{round(x):,}"
