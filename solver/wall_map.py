"""Domain walls without particles: the walls' share of the SPH sums in closed form.

For a particle at x, the walls contribute to its density and to Σ_j V_j ∇W_ij

    Φ(x) = ∫_B W(x − y) dy,        G(x) = ∫_B ∇_x W(x − y) dy,

B the wall region: everything beyond the domain box's closed faces (a density map, Koschier &
Bender 2017, with G the pressure kernel's integral, so the mcg03 family's spiky gradient is
integrated as it is summed). B is a union of half-spaces H_f, one per closed face, and two
opposite half-spaces of a box never meet, so by inclusion–exclusion

    Φ = Σ_faces P1(a_f) − Σ_edges P2(a_f, a_g) + Σ_corners P3(a_f, a_g, a_k)

with a_f = the distance from x to face f over h (negative beyond the face) and P1, P2, P3 the
kernel's integral over a half-space, a quarter-space and an octant at those distances; G alike
with the vector integrals. This is exact for the box at any size and position (an edge or a
corner too), needs no grid over the walls and no memory per wall area. The tables depend on the
kernel family alone (h scales out: Φ is dimensionless, G ∝ 1/h), from a midpoint quadrature of
LATTICE³ cells over the support's cube and suffix sums; they are cached under
$TALLOW_CACHE_DIR/wall_maps by family, lattice and version. The surface sits `surface_offset`
beyond the face. Map colliders (collider_map.py) reuse the half-space table and the offset, and
boundary_map.py sums both kinds for the terms.

The walls are static and insulated: they give pressure (both schemes), contact and, with a
viscosity term, Morris et al.'s no-slip drag at the face (`drag`, a per-face table); no heat.
With the ghost term, its friction α of eq. 16 splits the drag (tangential (1 − α)) and the walls
take their share of XSPH's ghost sum (`ghost_share`), as wall particles do.
"""

import os
import tempfile

import numpy as np
import taichi as ti

from . import runtime, seeding

LATTICE = 128  # quadrature cells per axis over [−h, h]³ (h/64 each)
OCTANT_STRIDE = 2  # the octant table keeps every 2nd lattice plane: 65³ entries (h/32 apart)
TABLE_VERSION = 2  # raise when the quadrature changes: cached tables of another version are rebuilt
VISCOUS_SOFTENING = 0.01  # the ε h² of the viscous pair kernel r·∇W / (r² + ε h²) (viscosity.py)


def _distances(n: int) -> np.ndarray:
    """The distances (over h) at which the half-space and drag tables are kept: n from −1 to 1."""
    return np.linspace(-1.0, 1.0, n)


def closed_faces(open_top: bool, periodic) -> list[tuple[int, int]]:
    """(axis, side) of every wall face: side −1 the min face, +1 the max face; an open top has no
    +y face, a periodic axis no face."""
    faces = []
    for axis in range(3):
        if periodic[axis]:
            continue
        for side in (-1, 1):
            if not (open_top and axis == 1 and side == 1):
                faces.append((axis, side))
    return faces


@ti.kernel
def _samples(
    kernels: ti.template(),
    out: ti.types.ndarray(dtype=ti.math.vec4, ndim=3),
    viscous: ti.types.ndarray(dtype=ti.f32, ndim=3),
    n: ti.i32,
):
    # W(|y|) and ∇_x W(x − y) at x = 0, support 1, times the cell volume, at each cell's centre;
    # and the viscous pair kernel r·∇W / (r² + ε) of the walls' no-slip drag
    cell = 2.0 / n
    for i, j, k in ti.ndrange(n, n, n):
        y = (ti.math.vec3(i, j, k) + 0.5) * cell - 1.0
        r = y.norm()
        g = kernels.grad(-y, r, 1.0)
        out[i, j, k] = ti.math.vec4(kernels.w(r, 1.0), g[0], g[1], g[2]) * cell**3
        viscous[i, j, k] = (-y).dot(g) / (r * r + VISCOUS_SOFTENING) * cell**3


def build_tables(kernels, n: int = LATTICE) -> dict[str, np.ndarray]:
    """S[i, j, k] = ∫ (W, ∇W) over {y_x > u_i, y_y > u_j, y_z > u_k}, u_i = −1 + 2 i / n, as suffix
    sums of the cell samples; the half-space, quarter-space and octant tables are its faces."""
    cells = np.zeros((n, n, n, 4), np.float32)
    viscous = np.zeros((n, n, n), np.float32)
    _samples(kernels, cells, viscous, n)
    s = cells.astype(np.float64)
    for axis in range(3):
        s = np.flip(np.cumsum(np.flip(s, axis), axis), axis)
    s = np.pad(s, ((0, 1), (0, 1), (0, 1), (0, 0)))  # index n: nothing beyond
    return {
        "half": s[0, 0][:, [0, 3]].astype(np.float32),  # beyond z: Φ, G_z
        "quarter": s[:, 0][:, :, [0, 1, 3]].astype(np.float32),  # beyond x and z: Φ, G_x, G_z
        "octant": s[::OCTANT_STRIDE, ::OCTANT_STRIDE, ::OCTANT_STRIDE].astype(np.float32),  # Φ, G
        "viscous_slabs": viscous.astype(np.float64).sum(axis=(0, 1)),  # per z cell: ∫ r·∇W / (r² + ε)
    }


def cached_tables(kernels) -> dict[str, np.ndarray]:
    """The tables of this kernel family, from the disk cache or built and written there atomically."""
    folder = runtime.cache_root() / "wall_maps"
    path = folder / f"box-{kernels.family}-n{LATTICE}-s{OCTANT_STRIDE}-v{TABLE_VERSION}.npz"
    if path.is_file():
        try:
            with np.load(path, allow_pickle=False) as z:
                tables = {k: z[k] for k in ("half", "quarter", "octant", "viscous_slabs")}
            if tables["half"].shape == (LATTICE + 1, 2):
                return tables
        except (OSError, ValueError, KeyError):
            pass  # a damaged cache file is rebuilt
    tables = build_tables(kernels)
    folder.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **tables)
        os.replace(tmp, path)
    except OSError:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return tables


def surface_offset(kernels, tables: dict, support_factor: float) -> float:
    """How far (over h) the map's wall surface lies beyond the domain face, so that a lattice of
    the fluid's spacing seeded half a spacing from the face is at rest density in its first layer:
    the continuous integral there exceeds the lattice's own sum over the wall side (by ~5 % of ρ0
    for the cubic kernel at h = 2 s), which a first DFSPH step turned into a jet off every wall.
    The masses make the lattice's full sum ρ0 (layout.py), so the wall side's share is its part of it."""
    g = seeding.unit_lattice(support_factor)
    w = seeding.kernel_w(kernels.family, np.linalg.norm(g, axis=1), support_factor)
    missing = float(w[g[:, 2] < 0].sum() / w.sum())
    u = _distances(tables["half"].shape[0])
    at = float(np.interp(missing, tables["half"][::-1, 0], u[::-1]))  # Φ(u) falls with u
    return at - 0.5 / support_factor


def _lattice_drag(family: str, support: float, beta_max: float) -> float:
    """Σ β r·∇W / (r² + ε h²) V_j over the wall lattice (spacing 1, the calibrated volume 1 / Σ W)
    beyond a face at z = −½, for the particle at the origin: a first fluid layer's drag from wall
    particles (viscosity.py's wall form)."""
    g = seeding.unit_lattice(support)
    r = np.linalg.norm(g, axis=1)
    volume = 1.0 / seeding.kernel_w(family, r, support).sum()
    wall = g[:, 2] < 0
    beta = np.minimum(beta_max, 1.0 + (-g[wall, 2] - 0.5) / 0.5)
    rw = r[wall]
    f = rw * seeding.kernel_derivative(family, rw, support) / (rw**2 + VISCOUS_SOFTENING * support**2)
    return float(volume * np.sum(beta * f))


def drag_table(tables: dict, beta_max: float) -> np.ndarray:
    """K(u) = ∫ r·∇W / (r² + ε) β dy over the wall beyond one face at distance u (over h), h = 1,
    at the half-space table's distances; β = min(β_max, 1 + depth / u) is Morris et al.'s no-slip
    extrapolation with the depth below the face (viscosity.py's wall map; the face is the no-slip
    plane: from the offset surface instead, the plates of the Poiseuille case slipped by 0.08 h)."""
    slabs = tables["viscous_slabs"]
    n = len(slabs)
    dz = 2.0 / n
    z = -1.0 + (np.arange(n) + 0.5) * dz
    out = np.zeros(tables["half"].shape[0])
    for k, u in enumerate(_distances(len(out))):
        frac = np.clip((z + dz / 2 - u) / dz, 0.0, 1.0)
        beta = np.minimum(beta_max, 1.0 + (z - u) / u) if u > 0 else np.full(n, beta_max)
        out[k] = float(np.sum(slabs * frac * np.maximum(beta, 1.0)))
    return out.astype(np.float32)


def adhesion_table(n: int = LATTICE) -> np.ndarray:
    """J(u) = ∫ A(|y|) y_z/|y| dy over the half-space y_z > u at support 1, at the half-space
    table's distances: a wall's share of Akinci et al.'s adhesion sum Σ_k A(r) r̂_ik, per unit
    number density, along the face's normal (surface_tension.adhesion_shape). The continuous integral is the one the adhesion coefficient is calibrated with
    (Kirkwood–Buff), so no lattice scaling."""
    from .terms.surface_tension import adhesion_shape

    cell = 2.0 / n
    c = (np.arange(n) + 0.5) * cell - 1.0
    x, y = np.meshgrid(c, c, indexing="ij")
    slabs = np.zeros(n)
    for k, z in enumerate(c):
        r = np.sqrt(x * x + y * y + z * z)
        slabs[k] = float(np.sum(adhesion_shape(r) * z / r) * cell**3)
    out = np.zeros(n + 1)
    for i, u in enumerate(_distances(n + 1)):
        out[i] = float(np.sum(slabs * np.clip((c + cell / 2 - u) / cell, 0.0, 1.0)))
    return out.astype(np.float32)


def calibrated_drag_table(family: str, tables: dict, support_factor: float, beta_max: float) -> np.ndarray:
    """The no-slip drag table scaled so that a lattice's first layer, half a spacing from the face,
    feels the drag of the wall lattice the map replaces (the continuous integral is 11 % weaker
    there for the cubic kernel at h = 2 s, and the Poiseuille flow slipped by it: 2.2 % error
    against 1.4 %)."""
    table = drag_table(tables, beta_max)
    k = support_factor
    lattice = _lattice_drag(family, k, beta_max)
    return table * np.float32(lattice / (float(np.interp(0.5 / k, _distances(len(table)), table)) / k**2))


@ti.func
def table_cell(u: ti.f32, n: ti.template()) -> ti.math.vec2:
    """(index, fraction) of u ∈ [−1, 1] on a table of n intervals; clamped beyond."""
    t = ti.math.clamp((u + 1.0) * 0.5 * n, 0.0, float(n))
    i = ti.min(ti.cast(t, ti.i32), n - 1)
    return ti.math.vec2(i, t - i)


@ti.func
def table_lerp(table: ti.template(), u: ti.f32):
    """A table over the LATTICE + 1 distances, linearly interpolated at u."""
    c = table_cell(u, LATTICE)
    i = ti.cast(c[0], ti.i32)
    return table[i] * (1.0 - c[1]) + table[i + 1] * c[1]


@ti.data_oriented
class BoxWallMap:
    """The domain box's walls as a map: `sample(x, h)` gives (Φ, G) at a particle, `drag` the
    no-slip drag, `push_out` the contact, `solid` whether a point lies beyond a closed face."""

    def __init__(self, lo, hi, open_top: bool, periodic, tables: dict, offset: float, friction: float = 0.0):
        faces = closed_faces(open_top, periodic)
        self.faces = tuple((axis, side, float(hi[axis] if side > 0 else lo[axis])) for axis, side in faces)
        # (face index, axis, side) of every edge's two and every corner's three faces
        idx = [(f, axis, side) for f, (axis, side, _) in enumerate(self.faces)]
        self.edges = tuple((p, q) for p in idx for q in idx if p[0] < q[0] and p[1] != q[1])
        self.corners = tuple(
            (p, q, r) for p in idx for q in idx for r in idx if p[0] < q[0] < r[0] and len({p[1], q[1], r[1]}) == 3
        )
        self.offset = offset
        self.friction = float(friction)  # eq. 16's α of the walls (the ghost term's; 0: no-slip)
        self.half = ti.Vector.field(2, ti.f32, tables["half"].shape[0])
        self.quarter = ti.Vector.field(3, ti.f32, tables["quarter"].shape[:2])
        self.octant = ti.Vector.field(4, ti.f32, tables["octant"].shape[:3])
        self.half.from_numpy(tables["half"])
        self.quarter.from_numpy(tables["quarter"])
        self.octant.from_numpy(tables["octant"])
        self.drag_table = None  # the no-slip drag table, shared (boundary_map.py enable_drag)
        self.adhesion_table = None  # boundary_map.py enable_adhesion

    # ------------------------------------------------------------ table lookups (u: distance / h)
    @ti.func
    def _quarter(self, u: ti.f32, v: ti.f32) -> ti.math.vec3:
        a, b = table_cell(u, LATTICE), table_cell(v, LATTICE)
        i, j = ti.cast(a[0], ti.i32), ti.cast(b[0], ti.i32)
        lo = self.quarter[i, j] * (1.0 - b[1]) + self.quarter[i, j + 1] * b[1]
        hi = self.quarter[i + 1, j] * (1.0 - b[1]) + self.quarter[i + 1, j + 1] * b[1]
        return lo * (1.0 - a[1]) + hi * a[1]

    @ti.func
    def _octant(self, u: ti.math.vec3) -> ti.math.vec4:
        n = ti.static(LATTICE // OCTANT_STRIDE)
        c0, c1, c2 = table_cell(u[0], n), table_cell(u[1], n), table_cell(u[2], n)
        i, j, k = ti.cast(c0[0], ti.i32), ti.cast(c1[0], ti.i32), ti.cast(c2[0], ti.i32)
        out = ti.math.vec4(0.0)
        for d0 in ti.static(range(2)):
            for d1 in ti.static(range(2)):
                for d2 in ti.static(range(2)):
                    w0 = d0 * c0[1] + (1 - d0) * (1.0 - c0[1])  # d: 0 or 1, fixed at compile time
                    w1 = d1 * c1[1] + (1 - d1) * (1.0 - c1[1])
                    w2 = d2 * c2[1] + (1 - d2) * (1.0 - c2[1])
                    out += w0 * w1 * w2 * self.octant[i + d0, j + d1, k + d2]
        return out

    # ------------------------------------------------------------ the map
    @ti.func
    def sample(self, x: ti.math.vec3, h: ti.f32):
        """(Φ, G) at x for kernel support h: the walls' ∫ W and ∫ ∇W (G points into the walls)."""
        u = ti.Vector([0.0] * ti.static(len(self.faces)))
        for f in ti.static(range(len(self.faces))):
            d = ti.static(self.faces[f][1]) * (ti.static(self.faces[f][2]) - x[ti.static(self.faces[f][0])])
            u[f] = d / h + self.offset
        phi = 0.0
        grad = ti.math.vec3(0.0)
        for f in ti.static(range(len(self.faces))):
            if u[f] < 1.0:
                t = table_lerp(self.half, u[f])
                phi += t[0]
                grad[ti.static(self.faces[f][0])] += ti.static(self.faces[f][1]) * t[1]
        for e in ti.static(self.edges):
            if u[e[0][0]] < 1.0 and u[e[1][0]] < 1.0:
                t = self._quarter(u[e[0][0]], u[e[1][0]])
                phi -= t[0]
                grad[e[0][1]] -= e[0][2] * t[1]
                grad[e[1][1]] -= e[1][2] * t[2]
        for c in ti.static(self.corners):
            if u[c[0][0]] < 1.0 and u[c[1][0]] < 1.0 and u[c[2][0]] < 1.0:
                uv = ti.math.vec3(0.0)  # the octant table's axes are x, y, z: each face to its axis
                for m in ti.static(range(3)):
                    uv[c[m][1]] = u[c[m][0]]
                t = self._octant(uv)
                phi += t[0]
                for m in ti.static(range(3)):
                    grad[c[m][1]] += c[m][2] * t[1 + c[m][1]]
        return phi, grad / h

    @ti.func
    def _split(self, axis: ti.template()) -> ti.math.mat3:
        """(1 − α)(I − e eᵀ) + e eᵀ for the face normal e along `axis`: eq. 16's friction α on the
        tangential part, the normal part whole."""
        out = (1.0 - self.friction) * ti.Matrix.identity(ti.f32, 3)
        out[axis, axis] = 1.0
        return out

    @ti.func
    def drag(self, x: ti.math.vec3, h: ti.f32) -> ti.math.mat3:
        """Σ_faces K(u_f) / h² split by α: the walls' ∫ β r·∇W / (r² + ε h²) dy at x (negative: it
        brakes). Face by face: at an edge the two faces' overlap counts twice (a small region, and drag)."""
        out = ti.math.mat3(0.0)
        for f in ti.static(self.faces):
            u = f[1] * (f[2] - x[f[0]]) / h
            if u < 1.0:
                out += table_lerp(self.drag_table, u) / (h * h) * self._split(f[0])
        return out

    @ti.func
    def ghost_share(self, x: ti.math.vec3, h: ti.f32) -> ti.math.mat3:
        """Σ_faces Φ_f split by α: the walls' share of XSPH's solid-neighbour sum with eq. 16's ghost
        velocity α v_T (collider_map.py ghost_share), face by face as the drag."""
        out = ti.math.mat3(0.0)
        for f in ti.static(self.faces):
            u = f[1] * (f[2] - x[f[0]]) / h + self.offset
            if u < 1.0:
                out += table_lerp(self.half, u)[0] * self._split(f[0])
        return out

    @ti.func
    def adhesion(self, x: ti.math.vec3, h: ti.f32) -> ti.math.vec3:
        """Σ_faces J(u_f) along the face's normal into the domain (adhesion_table), face by face."""
        out = ti.math.vec3(0.0)
        for f in ti.static(self.faces):
            u = f[1] * (f[2] - x[f[0]]) / h
            if u < 1.0:
                out[f[0]] -= f[1] * table_lerp(self.adhesion_table, u)
        return out

    @ti.func
    def push_out(self, x: ti.math.vec3, v: ti.math.vec3):
        """Contact: the centre stays inside every closed face and loses its velocity into it. The
        map's pressure holds the fluid off the face; a larger gap (a particle radius, as for wall
        particles) pinned the first layer where the column's weight compresses it (0.19 % mean
        compression in the DFSPH column against 0.05 % with the centre free up to the face)."""
        for f in ti.static(self.faces):
            a = f[1] * (f[2] - x[f[0]])
            if a < 0.0:
                x[f[0]] += f[1] * a
                if f[1] * v[f[0]] > 0.0:
                    v[f[0]] = 0.0
        return x, v

    @ti.func
    def solid(self, x: ti.math.vec3) -> ti.i32:
        out = 0
        for f in ti.static(self.faces):
            if f[1] * (f[2] - x[f[0]]) < 0.0:
                out = 1
        return out
