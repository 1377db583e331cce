"""The static boundaries given by maps instead of particles, summed: the domain box's walls
(`[domain] walls = "map"`, wall_map.py, in closed form) and the map colliders (`boundary = "map"`
on a collider, collider_map.py, sampled on a grid). The terms that see walls read this one object
(`ctx.walls`): Φ and G per particle from the density pass (`phi`, `grad`), the no-slip drag as a
tensor (`drag`) and XSPH's share (`ghost_share`), each with the boundary's friction α, contact
(`push_out`), adhesion (`adhesion`) and `solid` (air ghosts do not fall inside a wall).

Where a map collider overlaps the box's walls or another map collider the overlap counts twice.
"""

import numpy as np
import taichi as ti

from . import loops, seeding
from .collider_map import ColliderMaps
from .wall_map import BoxWallMap, adhesion_table, cached_tables, calibrated_drag_table, surface_offset


@ti.data_oriented
class BoundaryMaps:
    def __init__(self, kernels, capacity: int, support_factor: float, box=None, colliders=(), h: float = 0.0):
        """`box`: (lo, hi, open_top, periodic, friction α) of the domain's walls, or None;
        `colliders`: (shape, mesh, friction α, conductivity or 0, temperature K) of every map
        collider, built for the kernel support h."""
        self.family = kernels.family
        self.support_factor = float(support_factor)
        self.tables = cached_tables(kernels)
        self.offset = surface_offset(kernels, self.tables, support_factor)
        self.box = None
        if box is not None:
            lo, hi, open_top, periodic, *friction = box
            self.box = BoxWallMap(lo, hi, open_top, periodic, self.tables, self.offset, *friction)
        self.colliders = (
            ColliderMaps(kernels, list(colliders), h, self.offset, self.tables["half"]) if colliders else None
        )
        self.has_box = self.box is not None  # Python bools for ti.static
        self.has_colliders = self.colliders is not None
        self.grad = ti.Vector.field(3, ti.f32, capacity)  # G per particle from the density pass
        self.phi = ti.field(ti.f32, capacity)  # Φ per particle from the density pass
        # the neighbours of a full lattice neighbourhood: the walls' Φ of it stands for the wall
        # particles a neighbour count would have seen (DFSPH's splash test)
        r = np.linalg.norm(seeding.unit_lattice(support_factor), axis=1)
        self.full_neighbours = float(np.count_nonzero((r > 0) & (r < support_factor)))  # lists leave i out
        self.has_drag = False

    @property
    def map_bytes(self) -> int:
        """The maps' memory: the box's tables (any box size) and the colliders' grids."""
        box = sum(int(self.tables[k].nbytes) for k in ("half", "quarter", "octant")) if self.has_box else 0
        return box + (self.colliders.bytes if self.has_colliders else 0)

    def enable_drag(self, beta_max: float) -> None:
        """The no-slip drag table, for a viscosity term: a shot without one allocates none."""
        table = calibrated_drag_table(self.family, self.tables, self.support_factor, beta_max)
        self.drag_table = ti.field(ti.f32, len(table))
        self.drag_table.from_numpy(table)
        for part in (self.box, self.colliders):
            if part is not None:
                part.drag_table = self.drag_table
        self.has_drag = True

    def enable_adhesion(self) -> None:
        """The adhesion table, for the adhesion term (wall_map.adhesion_table)."""
        table = adhesion_table()
        self.adhesion_table = ti.field(ti.f32, len(table))
        self.adhesion_table.from_numpy(table)
        for part in (self.box, self.colliders):
            if part is not None:
                part.adhesion_table = self.adhesion_table

    @ti.func
    def adhesion(self, x: ti.math.vec3, h: ti.f32) -> ti.math.vec3:
        """Σ J n over the boundaries: their share of the adhesion sum per unit number density,
        pointing away from them (surface_tension.py's accel_wall_map pulls against it)."""
        out = ti.math.vec3(0.0)
        if ti.static(self.has_box):
            out += self.box.adhesion(x, h)
        if ti.static(self.has_colliders):
            out += self.colliders.adhesion(x, h)
        return out

    def enable_conduction(self) -> None:
        """The colliders' conduction table, for the conduction term: the drag's integral without
        β (β ≡ 1), scaled to a wall lattice's first layer in the same way."""
        table = calibrated_drag_table(self.family, self.tables, self.support_factor, 1.0)
        self.colliders.heat_table = ti.field(ti.f32, len(table))
        self.colliders.heat_table.from_numpy(table)

    @ti.func
    def sample(self, x: ti.math.vec3, h: ti.f32):
        """(Φ, G) at x: the boundaries' ∫ W and ∫ ∇W (G points into them)."""
        phi = 0.0
        grad = ti.math.vec3(0.0)
        if ti.static(self.has_box):
            phi, grad = self.box.sample(x, h)
        if ti.static(self.has_colliders):
            p, g = self.colliders.sample(x)
            phi += p
            grad += g
        return phi, grad

    def share_at(self, positions: np.ndarray, h: float) -> np.ndarray:
        """Φ at each of `positions` (host arrays), for the seeding's mass calibration (layout.py)."""
        out = np.zeros(len(positions), np.float32)
        if len(positions):
            self._share_at(np.ascontiguousarray(positions, np.float32), h, out)
        return out

    @ti.kernel
    def _share_at(
        self, x: ti.types.ndarray(dtype=ti.math.vec3, ndim=1), h: ti.f32, out: ti.types.ndarray(dtype=ti.f32, ndim=1)
    ):
        ti.loop_config(serialize=loops.inline)
        for k in range(x.shape[0]):
            phi, _ = self.sample(x[k], h)
            out[k] = phi

    @ti.func
    def drag(self, x: ti.math.vec3, h: ti.f32) -> ti.math.mat3:
        """K ≤ 0 as a tensor: the boundaries' ∫ β r·∇W / (r² + ε h²) dy at x, each one's tangential
        part scaled by (1 − α)."""
        out = ti.math.mat3(0.0)
        if ti.static(self.has_box):
            out += self.box.drag(x, h)
        if ti.static(self.has_colliders):
            out += self.colliders.drag(x, h)
        return out

    @ti.func
    def ghost_share(self, x: ti.math.vec3, h: ti.f32) -> ti.math.mat3:
        """Σ Φ ((1 − α)(I − n nᵀ) + n nᵀ) over the boundaries: XSPH's solid-neighbour share (xsph.py)."""
        out = ti.math.mat3(0.0)
        if ti.static(self.has_box):
            out += self.box.ghost_share(x, h)
        if ti.static(self.has_colliders):
            out += self.colliders.ghost_share(x)
        return out

    @ti.func
    def push_out(self, x: ti.math.vec3, v: ti.math.vec3):
        if ti.static(self.has_colliders):
            x, v = self.colliders.push_out(x, v)
        if ti.static(self.has_box):
            x, v = self.box.push_out(x, v)
        return x, v

    @ti.func
    def solid(self, x: ti.math.vec3) -> ti.i32:
        out = 0
        if ti.static(self.has_box):
            out = self.box.solid(x)
        if ti.static(self.has_colliders):
            out = ti.max(out, self.colliders.solid(x))
        return out
