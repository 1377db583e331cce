"""Static colliders without particles: volume maps sampled on a grid (Bender et al. 2019, with the
density map's channels of Koschier & Bender 2017).

For a collider C the map holds, at the nodes of a grid over its bounds padded by a kernel support,

    Φ(x) = ∫_C W(x − y) dy,    G(x) = ∫_C ∇_x W(x − y) dy,    φ(x),    n(x) = ∇φ / |∇φ|,

φ the collider's signed distance (seeding.signed_distance: analytic for the primitives, trimesh
for meshes). Φ and G are a quadrature over the support's cube (QUADRATURE³ cells of h/8) of the
solid's indicator, from φ evaluated at every quadrature point (they share one staggered lattice)
with a linear ramp one quadrature cell wide (the cut cell's fraction for a plane), so any shape
the shot can name gets a map: a rotated box, a cylinder, a mesh bowl. The grid holds Φ and G less the half-space's at the node's φ and n (the
flat-face part, exact from the table); particles read the channels trilinearly and add the flat
part back at the interpolated φ (`sample`). As for
the domain box's map (wall_map.py) the solid's surface sits `surface_offset` h inside φ = 0, so
that a lattice's first layer is at rest density, and the no-slip plane of the drag is φ = 0.

A map is built for one kernel support h (the layout's): a shot whose terms change h (splitting)
keeps particle colliders. Maps are cached under $TALLOW_CACHE_DIR/collider_maps by a hash of the
shape (and mesh), h, the kernel family, the surface offset and the resolution.

Map colliders give pressure (both schemes), contact, with a viscosity term the wall drag with the
collider's friction α of seed eq. 16 (tangential (1 − α), normal whole), and with a conductivity
the conduction at the collider's fixed temperature (`heat_integral`); for radiation their
`surface_samples` cast the shadow; with adhesion, its integral (`adhesion`). A map does not wrap
across periodic axes.
"""

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass

import numpy as np
import taichi as ti

from . import runtime, seeding
from .wall_map import table_lerp

NODES_PER_H = 4  # grid nodes per kernel support radius
# quadrature cells per axis over the support's cube [−h, h]³: h/8 each, half a node spacing, so
# every node's quadrature points lie on one staggered lattice where φ is evaluated exactly
QUADRATURE = 4 * NODES_PER_H
FINE = QUADRATURE // (2 * NODES_PER_H)  # quadrature cells per node spacing (2)
MAP_VERSION = 3  # raise when the construction changes: cached maps of another version are rebuilt


@dataclass(frozen=True)
class MapGrid:
    origin: tuple  # world position of node (0, 0, 0)
    cell: float
    dims: tuple  # nodes per axis


def grid_for(lo, hi, h: float) -> MapGrid:
    """Nodes over [lo, hi] padded by a support and two cells (the map is zero beyond)."""
    cell = h / NODES_PER_H
    pad = h + 2 * cell
    lo = np.asarray(lo, float) - pad
    dims = np.ceil((np.asarray(hi, float) + pad - lo) / cell).astype(int) + 1
    return MapGrid(tuple(float(v) for v in lo), float(cell), tuple(int(d) for d in dims))


def node_positions(grid: MapGrid) -> np.ndarray:
    axes = [grid.origin[a] + grid.cell * np.arange(grid.dims[a]) for a in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def fine_positions(grid: MapGrid, h: float) -> tuple[tuple, np.ndarray]:
    """The staggered lattice of every node's quadrature points, (dims, points): spacing h/8, from
    half a cell beyond a support below node 0 to as far beyond the last node."""
    step = 2.0 * h / QUADRATURE
    dims = tuple(FINE * (d - 1) + QUADRATURE for d in grid.dims)
    axes = [grid.origin[a] - h + step * (0.5 + np.arange(dims[a])) for a in range(3)]
    return dims, np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


@ti.kernel
def _integrate(
    kernels: ti.template(),
    phi: ti.types.ndarray(dtype=ti.f32, ndim=3),
    fine: ti.types.ndarray(dtype=ti.f32, ndim=3),
    normal: ti.types.ndarray(dtype=ti.math.vec3, ndim=3),
    out: ti.types.ndarray(dtype=ti.math.vec4, ndim=3),
    h: ti.f32,
    cell: ti.f32,
    shift: ti.f32,
    n: ti.template(),
):
    # (Φ, G·h) of the solid {φ + shift < 0} less those of the half-space behind the node's tangent
    # plane, both by one quadrature over the support's cube in n³ cells with φ exact at each
    # point (`fine`), the indicators ramped over one cell (the fraction a plane cuts off it): on a
    # flat face the two cancel to the last digit and the exact table gives the rest
    nx, ny, nz = phi.shape[0], phi.shape[1], phi.shape[2]
    q = 2.0 / n  # quadrature cell over h
    norm = 0.0  # Σ W q³ over the full support: the full solid reads Φ = 1 exactly
    for a, b, c in ti.ndrange(n, n, n):
        y = (ti.math.vec3(a, b, c) + 0.5) * q - 1.0
        norm += kernels.w(y.norm(), 1.0) * q**3
    for i, j, k in ti.ndrange(nx, ny, nz):
        d0 = phi[i, j, k] + shift
        nrm = normal[i, j, k]
        acc = ti.math.vec4(0.0)
        if ti.abs(d0) < (1.0 + q) * h + cell:  # beyond, both are empty or both full
            for a, b, c in ti.ndrange(n, n, n):
                y = (ti.math.vec3(a, b, c) + 0.5) * q - 1.0
                r = y.norm()
                if r < 1.0:
                    d = fine[FINE * i + a, FINE * j + b, FINE * k + c] + shift
                    occ = ti.math.clamp(0.5 - d / (q * h), 0.0, 1.0)
                    occ -= ti.math.clamp(0.5 - (d0 + h * nrm.dot(y)) / (q * h), 0.0, 1.0)
                    if occ != 0.0:
                        g = kernels.grad(-y, r, 1.0)
                        acc += occ * q**3 * ti.math.vec4(kernels.w(r, 1.0), g[0], g[1], g[2])
        out[i, j, k] = acc / ti.math.vec4(norm, 1.0, 1.0, 1.0)


def _signed_distance(shape, pts: np.ndarray, mesh, chunk: int = 20000) -> np.ndarray:
    """seeding.signed_distance in chunks (trimesh's proximity query refuses large batches)."""
    if mesh is None:
        return seeding.signed_distance(shape, pts)
    return np.concatenate([seeding.signed_distance(shape, pts[k : k + chunk], mesh) for k in range(0, len(pts), chunk)])


def fine_distances(shape, mesh, grid: MapGrid, phi: np.ndarray, h: float) -> np.ndarray:
    """φ on the quadrature lattice: exact within 1.5 node cells of the surface, where the solid's
    indicator is decided, and trilinear from the nodes elsewhere (φ is 1-Lipschitz, so the sign
    there is right): a mesh's exact distance is a slow query."""
    from scipy.ndimage import map_coordinates

    dims, points = fine_positions(grid, h)
    t = (points - np.asarray(grid.origin)) / grid.cell  # node units; beyond the grid: the edge's value
    fine = map_coordinates(phi.astype(np.float64), t.T, order=1, mode="nearest")
    near = np.abs(fine) < 1.5 * grid.cell
    fine[near] = _signed_distance(shape, points[near], mesh)
    return fine.reshape(dims)


def build_map(kernels, phi: np.ndarray, fine: np.ndarray, grid: MapGrid, h: float, offset: float) -> np.ndarray:
    """The node channels as float32 (nx, ny, nz, 8): Φ and G less the tangent half-space's, φ and
    n = ∇φ / |∇φ| (central differences), from φ at the nodes and on the quadrature lattice."""
    phi = np.ascontiguousarray(phi.reshape(grid.dims), np.float32)
    fine = np.ascontiguousarray(fine, np.float32)
    normal = np.stack(np.gradient(phi.astype(np.float64), grid.cell), axis=-1)
    normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-12)
    normal = np.ascontiguousarray(normal, np.float32)
    out = np.zeros((*grid.dims, 4), np.float32)
    _integrate(kernels, phi, fine, normal, out, h, grid.cell, offset * h, QUADRATURE)
    out[..., 1:4] /= h  # G = ∫ ∇W: 1/h from the unit support
    return np.concatenate([out, phi[..., None], normal], axis=-1)


def _key(shape, mesh, h: float, family: str, offset: float) -> str:
    """A hash of what the map depends on: the shape as the shot gives it (and the mesh), h, the
    kernel family, the surface offset, the resolution and the version."""
    parts = {
        "shape": shape.model_dump(mode="json"),
        "h": round(h, 12),
        "family": family,
        "offset": round(offset, 9),
        "resolution": [NODES_PER_H, QUADRATURE, MAP_VERSION],
    }
    digest = hashlib.sha256(json.dumps(parts, sort_keys=True).encode())
    if mesh is not None:
        digest.update(np.ascontiguousarray(mesh.vertices, np.float64).tobytes())
        digest.update(np.ascontiguousarray(mesh.faces, np.int64).tobytes())
    return digest.hexdigest()[:24]


def cached_map(kernels, shape, mesh, h: float, offset: float) -> tuple[MapGrid, np.ndarray]:
    """The collider's grid and channels, from the disk cache or built and written there atomically."""
    lo, hi = seeding.bounds(shape, mesh)
    grid = grid_for(lo, hi, h)
    folder = runtime.cache_root() / "collider_maps"
    path = folder / f"{shape.type}-{_key(shape, mesh, h, kernels.family, offset)}.npy"
    if path.is_file():
        try:
            data = np.load(path, allow_pickle=False)
            if data.shape == (*grid.dims, 8) and data.dtype == np.float32:
                return grid, data
        except (OSError, ValueError):
            pass  # a damaged cache file is rebuilt
    phi = _signed_distance(shape, node_positions(grid), mesh).reshape(grid.dims)
    data = build_map(kernels, phi, fine_distances(shape, mesh, grid, phi, h), grid, h, offset)
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".npy.tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.save(f, data, allow_pickle=False)
        os.replace(tmp, path)
    except OSError:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return grid, data


def surface_samples(shape, mesh, spacing: float) -> np.ndarray:
    """One lattice layer of the collider just inside its surface: what casts its shadow for
    radiation (visibility.py), as the outer layer of a particle shell would."""
    return seeding.sample_shell(shape, spacing, spacing, mesh)


@ti.data_oriented
class ColliderMaps:
    """Every map collider's grid in one field; `sample`, `distance` and `push_out` visit each
    collider whose grid holds x (a loop unrolled at compile time over the shot's map colliders)."""

    def __init__(self, kernels, colliders: list, h: float, offset: float, half: np.ndarray):
        """`colliders`: (shape, mesh, friction α, conductivity or 0, temperature K) of each map
        collider; `half` the half-space table (wall_map.py) of the plane part."""
        blocks, specs, self.grids = [], [], []
        self.heat = []  # (collider, conductivity, temperature K) of the conductive ones
        base = 0
        for shape, mesh, friction, conductivity, temperature in colliders:
            grid, data = cached_map(kernels, shape, mesh, h, offset)
            blocks.append(data.reshape(-1, 8))
            specs.append((base, grid.origin, 1.0 / grid.cell, grid.dims, float(friction)))
            if conductivity > 0.0:
                self.heat.append((len(specs) - 1, float(conductivity), float(temperature)))
            self.grids.append(grid)
            base += len(blocks[-1])
        self.specs = tuple(specs)
        self.drag_table = None  # the walls' drag table (boundary_map.py enable_drag), shared
        self.heat_table = None  # ∫ F without β (boundary_map.py enable_conduction)
        self.adhesion_table = None  # boundary_map.py enable_adhesion
        self.data = ti.Vector.field(8, ti.f32, base)
        self.data.from_numpy(np.concatenate(blocks))
        self.half = ti.Vector.field(2, ti.f32, len(half))
        self.half.from_numpy(half)
        self.h, self.offset = float(h), float(offset)
        self.bytes = int(base * 8 * 4)

    @ti.func
    def _channels(self, c: ti.template(), x: ti.math.vec3):
        """(inside the grid, the 8 channels at x, trilinear)."""
        base, origin, inv_cell, dims = ti.static(self.specs[c][0], self.specs[c][1], self.specs[c][2], self.specs[c][3])
        t = (x - ti.math.vec3(origin[0], origin[1], origin[2])) * inv_cell
        out = ti.Vector([0.0] * 8)
        inside = t.min() >= 0.0 and t[0] < dims[0] - 1 and t[1] < dims[1] - 1 and t[2] < dims[2] - 1
        if inside:
            i0 = ti.cast(t, ti.i32)
            f = t - i0
            for d0 in ti.static(range(2)):
                for d1 in ti.static(range(2)):
                    for d2 in ti.static(range(2)):
                        w = (d0 * f[0] + (1 - d0) * (1.0 - f[0])) * (d1 * f[1] + (1 - d1) * (1.0 - f[1]))
                        w *= d2 * f[2] + (1 - d2) * (1.0 - f[2])
                        node = base + ((i0[0] + d0) * dims[1] + i0[1] + d1) * dims[2] + i0[2] + d2
                        out += w * self.data[node]
        return inside, out

    @ti.func
    def _normal(self, ch) -> ti.math.vec3:
        n = ti.math.vec3(ch[5], ch[6], ch[7])
        return n / ti.max(n.norm(), 1e-12)

    @ti.func
    def _unpack(self, ch):
        """(Φ, G, n) of one collider from its interpolated channels: the stored rest plus the plane
        part at the interpolated φ, along the unit normal."""
        n = self._normal(ch)
        t = table_lerp(self.half, ch[4] / self.h + self.offset)
        return ch[0] + t[0], ti.math.vec3(ch[1], ch[2], ch[3]) - n * (t[1] / self.h), n

    @ti.func
    def _split(self, n: ti.math.vec3, alpha: ti.template()) -> ti.math.mat3:
        """(1 − α)(I − n nᵀ) + n nᵀ: eq. 16's friction on the tangential part, the normal part whole."""
        nn = n.outer_product(n)
        return (1.0 - alpha) * (ti.Matrix.identity(ti.f32, 3) - nn) + nn

    @ti.func
    def sample(self, x: ti.math.vec3):
        """(Φ, G) of all map colliders at x."""
        phi = 0.0
        grad = ti.math.vec3(0.0)
        for c in ti.static(range(len(self.specs))):
            inside, ch = self._channels(c, x)
            if inside:
                p, g, _ = self._unpack(ch)
                phi += p
                grad += g
        return phi, grad

    @ti.func
    def drag(self, x: ti.math.vec3, h: ti.f32) -> ti.math.mat3:
        """Σ_c K(φ_c / h) / h² ((1 − α_c)(I − n nᵀ) + n nᵀ): the wall drag of every collider within
        a support, its tangential part scaled by the collider's friction α (eq. 16)."""
        out = ti.math.mat3(0.0)
        for c in ti.static(range(len(self.specs))):
            inside, ch = self._channels(c, x)
            u = ch[4] / h
            if inside and u < 1.0:
                n = self._normal(ch)
                out += table_lerp(self.drag_table, u) / (h * h) * self._split(n, ti.static(self.specs[c][4]))
        return out

    @ti.func
    def heat_integral(self, c: ti.template(), x: ti.math.vec3, h: ti.f32) -> ti.f32:
        """∫_C r·∇W / (r² + η² h²) dy over collider c at x (≤ 0): Σ_j V_j F_ij of conduction's pair
        sum over the collider's particles (conduction.py), from φ_c as the drag's, without β."""
        out = 0.0
        inside, ch = self._channels(c, x)
        u = ch[4] / h
        if inside and u < 1.0:
            out = table_lerp(self.heat_table, u) / (h * h)
        return out

    @ti.func
    def adhesion(self, x: ti.math.vec3, h: ti.f32) -> ti.math.vec3:
        """Σ_c J(φ_c / h) n_c: the colliders' share of the adhesion sum (wall_map.adhesion_table),
        along each one's outward normal."""
        out = ti.math.vec3(0.0)
        for c in ti.static(range(len(self.specs))):
            inside, ch = self._channels(c, x)
            u = ch[4] / h
            if inside and u < 1.0:
                n = self._normal(ch)
                out += table_lerp(self.adhesion_table, u) * n
        return out

    @ti.func
    def ghost_share(self, x: ti.math.vec3) -> ti.math.mat3:
        """Σ_c Φ_c ((1 − α_c)(I − n nᵀ) + n nᵀ): with v_ghost = α v_T (eq. 16, the collider at rest,
        the particle's own tangential velocity for its nearest liquid's), Σ_c Φ_c (v_ghost − v) =
        −ghost_share v: the colliders' share of XSPH's solid-neighbour sum (xsph.py)."""
        out = ti.math.mat3(0.0)
        for c in ti.static(range(len(self.specs))):
            inside, ch = self._channels(c, x)
            if inside:
                p, _, n = self._unpack(ch)
                out += p * self._split(n, ti.static(self.specs[c][4]))
        return out

    @ti.func
    def solid(self, x: ti.math.vec3) -> ti.i32:
        """1 where x lies inside a map collider (φ < 0)."""
        out = 0
        for c in ti.static(range(len(self.specs))):
            inside, ch = self._channels(c, x)
            if inside and ch[4] < 0.0:
                out = 1
        return out

    @ti.func
    def push_out(self, x: ti.math.vec3, v: ti.math.vec3):
        """Contact: a centre inside a collider (φ < 0) moves out along n to its surface and loses
        its velocity into it; as for the box map, the map's pressure keeps the gap."""
        for c in ti.static(range(len(self.specs))):
            inside, ch = self._channels(c, x)
            if inside and ch[4] < 0.0:
                n = self._normal(ch)
                x -= ch[4] * n
                vn = v.dot(n)
                if vn < 0.0:
                    v -= vn * n
        return x, v
