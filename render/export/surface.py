"""The wax surface of one frame: marching cubes on the splatted density, then Taubin smoothing.

The density is the VDB stage's field (splat.py, the same voxel size), so the mesh lies where the
volume does. The level is a fraction of the particles' rest density m / (2 r)^3 (a particle fills
a cube of its sampling spacing 2 r): the kernel splat smears the block's edge over a support, and
the level where the enclosed volume equals N x (2 r)^3 sits a little below half of it (the shot's
[export.usd].surface_iso). Taubin's lambda|mu passes smooth the voxel steps without shrinking the
body the way plain Laplacian passes do. Vertex temperature is the nearest particle's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree
from skimage.measure import marching_cubes

from .splat import VoxelBlock


@dataclass(frozen=True)
class Surface:
    vertices: np.ndarray  # (n, 3) float64, m
    faces: np.ndarray  # (f, 3) int, counter-clockwise seen from outside
    normals: np.ndarray  # (n, 3) unit, outward
    temperature: np.ndarray  # (n,) K, of the nearest particle

    @property
    def mesh(self) -> trimesh.Trimesh:
        if len(self.vertices) == 0:  # trimesh cannot hold normals of no vertices
            return trimesh.Trimesh(process=False)
        return trimesh.Trimesh(self.vertices, self.faces, vertex_normals=self.normals, process=False)

    @property
    def volume(self) -> float:
        """Enclosed volume in m^3 (the divergence theorem over the closed triangle mesh)."""
        return float(self.mesh.volume) if len(self.faces) else 0.0


def rest_density(mass: np.ndarray, radius: np.ndarray) -> float:
    """The particles' typical rest density (kg/m^3): the median of m / (2 r)^3."""
    return float(np.median(mass.astype(np.float64) / (2.0 * radius.astype(np.float64)) ** 3))


def particle_volume(radius: np.ndarray) -> float:
    """N x particle volume: the sum of (2 r)^3, m^3."""
    return float(((2.0 * radius.astype(np.float64)) ** 3).sum())


def extract_surface(
    block: VoxelBlock, level: float, smoothing: int, positions: np.ndarray, temperature: np.ndarray
) -> Surface:
    """The closed iso-surface density = `level` (kg/m^3) of `block`, smoothed `smoothing` times."""
    if block.density.size == 0 or float(block.density.max()) <= level or len(positions) == 0:
        empty = np.zeros((0, 3))
        return Surface(empty, np.zeros((0, 3), dtype=np.int64), empty, np.zeros(0))
    # a zero border closes the surface where the block's edge cuts the body
    density = np.pad(block.density, 1)
    dx = block.voxel_size
    verts, faces, _, _ = marching_cubes(density, level=level, spacing=(dx, dx, dx))
    verts += (np.asarray(block.origin, dtype=np.float64) - 1.0) * dx  # voxel (i, j, k) is centred at ijk * dx
    # marching_cubes winds faces clockwise seen from the denser side; USD's rightHanded wants outward CCW
    mesh = trimesh.Trimesh(verts, faces[:, ::-1], process=True)
    if smoothing:
        trimesh.smoothing.filter_taubin(mesh, iterations=smoothing)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    _, nearest = cKDTree(positions).query(vertices)
    return Surface(
        vertices,
        np.asarray(mesh.faces),
        np.asarray(mesh.vertex_normals, dtype=np.float64),
        np.asarray(temperature, dtype=np.float64)[nearest],
    )
