"""Particles -> voxels: kernel-weighted, mass-conserving splat (vectorised numpy and one sparse product).

Voxel (i, j, k) is centred at (i, j, k) * dx, the OpenVDB convention for a linear transform with
voxel size dx, so frames share one lattice. Particle p with support s_p = max(h_p, dx) gives voxel v
the weight

    w_pv = W(|x_v - x_p| / s_p) / sum_u W(|x_u - x_p| / s_p),   W(q) = (1 - q^2)^3 for q < 1,

so each particle deposits exactly its mass (sum_v w_pv = 1; s_p >= dx keeps at least its nearest
voxel, at q <= sqrt(3)/2, in reach). Then

    density_v     = sum_p m_p w_pv / dx^3                          kg/m^3
    temperature_v = sum_p m_p w_pv T_p / sum_p m_p w_pv            K, mass-weighted mean
    velocity_v    = sum_p m_p w_pv u_p / sum_p m_p w_pv            m/s, mass-weighted mean

and sum_v density_v dx^3 = sum_p m_p to rounding. The grid is dense over the particles' bounding
box (plus the support); empty voxels hold 0 and become inactive in the VDB.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse

MAX_DENSE_VOXELS = 60_000_000  # ~2.4 GB of accumulators; a larger box wants a coarser voxel
CHUNK_ENTRIES = 2_000_000  # particle x stencil entries per vectorised batch (bounds the memory)


@dataclass(frozen=True)
class VoxelBlock:
    """A dense block of voxels starting at index `origin` (voxel centres at index * voxel_size)."""

    origin: tuple[int, int, int]
    voxel_size: float
    density: np.ndarray  # (nx, ny, nz) float32, kg/m^3
    temperature: np.ndarray | None  # (nx, ny, nz) float32, K; 0 where empty
    velocity: np.ndarray | None  # (nx, ny, nz, 3) float32, m/s; 0 where empty

    @property
    def mass(self) -> float:
        return float(self.density.sum(dtype=np.float64) * self.voxel_size**3)


class SplatTooLarge(ValueError):
    pass


def splat(
    position: np.ndarray,
    mass: np.ndarray,
    h: np.ndarray,
    voxel_size: float,
    temperature: np.ndarray | None = None,
    velocity: np.ndarray | None = None,
    chunk_entries: int = CHUNK_ENTRIES,
) -> VoxelBlock:
    """Splat particles (positions in m, masses in kg, supports h in m) onto voxels of `voxel_size` m."""
    dx = float(voxel_size)
    n = len(position)
    if n == 0:
        empty = np.zeros((0, 0, 0), np.float32)
        return VoxelBlock(
            (0, 0, 0),
            dx,
            empty,
            None if temperature is None else empty,
            None if velocity is None else np.zeros((0, 0, 0, 3), np.float32),
        )
    scaled = np.asarray(position, dtype=np.float64) / dx
    base = np.rint(scaled).astype(np.int64)  # each particle's nearest voxel
    frac = (scaled - base).astype(np.float32)  # in voxels, within +-0.5
    support = np.maximum(np.asarray(h, dtype=np.float64) / dx, 1.0).astype(np.float32)  # in voxels
    k = int(np.ceil(support.max()))
    lo = base.min(0) - k
    shape = base.max(0) + k - lo + 1
    nvox = int(np.prod(shape))
    if nvox > MAX_DENSE_VOXELS:
        raise SplatTooLarge(
            f"the particles span {shape.tolist()} voxels of {dx} m ({nvox:,} > {MAX_DENSE_VOXELS:,}); "
            "set a larger [export.vdb].voxel_size"
        )
    # the stencil is the (2k+1)^3 cube around each particle's voxel; q^2 is separable per axis
    r = np.arange(-k, k + 1)
    s0, s1 = int(shape[1] * shape[2]), int(shape[2])
    flat_base = (base[:, 0] - lo[0]) * s0 + (base[:, 1] - lo[1]) * s1 + (base[:, 2] - lo[2])
    flat_off = (r[:, None, None] * s0 + r[None, :, None] * s1 + r[None, None, :]).ravel()  # ascending
    flat_off32 = flat_off.astype(np.int32)
    r = r.astype(np.float32)
    inv_s2 = 1.0 / support**2

    # per particle the quantities it carries: mass, and mass times temperature and velocity
    m = np.asarray(mass, dtype=np.float64)
    carried = [m]
    if temperature is not None:
        carried.append(m * temperature)
    if velocity is not None:
        carried += [m * velocity[:, c] for c in range(3)]
    carried = np.stack(carried, axis=1)
    sums = np.zeros((nvox, carried.shape[1]))
    per_particle = len(flat_off)
    step = max(1, chunk_entries // per_particle)
    indptr = np.arange(0, step * per_particle + 1, per_particle, dtype=np.int32)
    for a in range(0, n, step):
        b = min(n, a + step)
        axis_q2 = [(r[None, :] - frac[a:b, c, None]) ** 2 * inv_s2[a:b, None] for c in range(3)]
        q2 = axis_q2[0][:, :, None, None] + axis_q2[1][:, None, :, None] + axis_q2[2][:, None, None, :]
        w = q2.reshape(b - a, -1)
        np.subtract(1.0, w, out=w)
        np.maximum(w, 0.0, out=w)
        cube = w * w
        cube *= w
        w = cube / cube.sum(1, dtype=np.float64)[:, None]  # each particle's weights sum to one
        # column p of W holds particle p's weights at its stencil voxels: W @ carried scatters them all;
        # rows are counted from this batch's first voxel, so they fit int32
        first = int(flat_base[a:b].min() + flat_off[0])
        last = int(flat_base[a:b].max() + flat_off[-1]) + 1
        rows = ((flat_base[a:b] - first).astype(np.int32)[:, None] + flat_off32[None, :]).ravel()
        W = scipy.sparse.csc_matrix((w.ravel(), rows, indptr[: b - a + 1]), shape=(last - first, b - a))
        sums[first:last] += W @ carried[a:b]
    grid_mass = sums[:, 0]
    filled = grid_mass > 0
    inv = np.zeros(nvox)
    inv[filled] = 1.0 / grid_mass[filled]
    dims = tuple(int(x) for x in shape)
    density = (grid_mass / dx**3).astype(np.float32).reshape(dims)
    temp = vel = None
    col = 1
    if temperature is not None:
        temp = (sums[:, col] * inv).astype(np.float32).reshape(dims)
        col += 1
    if velocity is not None:
        vel = (sums[:, col : col + 3] * inv[:, None]).astype(np.float32).reshape(*dims, 3)
    return VoxelBlock(tuple(int(x) for x in lo), dx, density, temp, vel)
