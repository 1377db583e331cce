"""Shapes -> particles (numpy, deterministic).

Objects are sampled on a cubic lattice of the object's spacing (cell centres, so a box of
width w holds w/s particles per axis and its volume exactly). Colliders and the domain walls are
sampled the same way, keeping only the layers within the kernel support of their surface, as
static boundary particles. Particle masses are calibrated so that the lattice's SPH density is
the material's rest density exactly (the discrete Σ W of a lattice is not 1/s³).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pipeline.shot import ShotError, ShotProblem, rotation_matrix


@dataclass
class Sampled:
    points: np.ndarray  # (n, 3) float64
    normals: np.ndarray | None = None  # outward surface normals of boundary samples


def lattice(lo, hi, spacing: float, anchor=None) -> np.ndarray:
    """Cell-centre lattice points in the box [lo, hi]; `anchor` fixes the lattice phase."""
    return _grid(lattice_axes(lo, hi, spacing, anchor))


def lattice_axes(lo, hi, spacing: float, anchor=None) -> list[np.ndarray]:
    """The lattice's coordinates along each axis (the lattice is their product, x-major)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    anchor = lo if anchor is None else np.asarray(anchor, float)
    start = anchor + (np.ceil((lo - anchor) / spacing - 1e-9)) * spacing + spacing / 2
    axes = [np.arange(start[a], hi[a] - 1e-12, spacing) for a in range(3)]
    return [ax[ax > lo[a] - 1e-12] for a, ax in enumerate(axes)]


def _grid(axes) -> np.ndarray:
    g = np.meshgrid(*axes, indexing="ij")
    return np.stack([c.ravel() for c in g], axis=1)


# ---------------------------------------------------------------- signed distance of primitives
def _local(shape, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    centre = _centre(shape)
    rot = rotation_matrix(shape.rotate_deg)
    return (pts - centre) @ rot, centre  # world -> local (R^T (x - c))


def _centre(shape) -> np.ndarray:
    if shape.type == "box":
        return (np.asarray(shape.min) + np.asarray(shape.max)) / 2
    return np.asarray(shape.center, float)


def signed_distance(shape, pts: np.ndarray, mesh=None) -> np.ndarray:
    """Negative inside. Primitives analytically; meshes through trimesh."""
    if shape.type == "plane":
        from pipeline.shot import plane_frame

        q = (pts - np.asarray(shape.point)) @ plane_frame(shape)  # local: y along the normal
        sx, sz = shape.size
        return np.maximum.reduce([q[:, 1], np.abs(q[:, 0]) - sx / 2, np.abs(q[:, 2]) - sz / 2])
    if shape.type == "mesh":
        import trimesh.proximity

        return -trimesh.proximity.signed_distance(mesh, pts)  # trimesh: positive inside
    q, _ = _local(shape, pts)
    if shape.type == "box":
        half = (np.asarray(shape.max) - np.asarray(shape.min)) / 2
        d = np.abs(q) - half
        outside = np.linalg.norm(np.maximum(d, 0), axis=1)
        inside = np.minimum(d.max(axis=1), 0)
        return outside + inside
    if shape.type == "sphere":
        return np.linalg.norm(q, axis=1) - shape.radius
    if shape.type == "cylinder":
        ax = {"x": 0, "y": 1, "z": 2}[shape.axis]
        radial = np.linalg.norm(np.delete(q, ax, axis=1), axis=1) - shape.radius
        axial = np.abs(q[:, ax]) - shape.height / 2
        d = np.stack([radial, axial], axis=1)
        return np.linalg.norm(np.maximum(d, 0), axis=1) + np.minimum(d.max(axis=1), 0)
    raise ValueError(shape.type)


def load_mesh(shape, path):
    mesh = read_mesh(path)
    if not mesh.is_watertight:
        raise ShotError([ShotProblem(path, "shape.path", "a watertight mesh (closed surface)")])
    return place_mesh(shape, mesh)


def read_mesh(path):
    """The mesh file as trimesh reads it (one mesh; no checks, no placement)."""
    import trimesh

    return trimesh.load(path, force="mesh")


def place_mesh(shape, mesh):
    """Scale, rotate (about the bounds' centre) and translate a mesh as its shape says, in place."""
    scale = np.broadcast_to(np.asarray(shape.scale, float), (3,))
    mesh.apply_scale(scale)
    centre = mesh.bounds.mean(axis=0)
    m = np.eye(4)
    m[:3, :3] = rotation_matrix(shape.rotate_deg)
    mesh.apply_translation(-centre)
    mesh.apply_transform(m)
    mesh.apply_translation(centre + np.asarray(shape.translate, float))
    return mesh


def bounds(shape, mesh=None, pad: float = 0.0):
    from pipeline.shot import shape_bounds

    if shape.type == "mesh":
        lo, hi = mesh.bounds
    else:
        lo, hi = (np.asarray(b) for b in shape_bounds(shape))
    return np.asarray(lo) - pad, np.asarray(hi) + pad


def sample_solid(shape, spacing: float, mesh=None, anchor=None) -> np.ndarray:
    """Lattice points inside a shape."""
    lo, hi = bounds(shape, mesh)
    pts = lattice(lo - spacing, hi + spacing, spacing, anchor=anchor if anchor is not None else lo)
    if shape.type == "mesh":
        inside = mesh.contains(pts)
    else:
        inside = signed_distance(shape, pts) <= 0
    return pts[inside]


def solid_chunks(shape, spacing: float, mesh=None, anchor=None, max_points: int = 1 << 18):
    """sample_solid's points (the same, in the same order), one slab of its lattice at a time:
    a caller that needs only a count or the first few never holds the whole lattice."""
    lo, hi = bounds(shape, mesh)
    ax, ay, az = lattice_axes(lo - spacing, hi + spacing, spacing, anchor=anchor if anchor is not None else lo)
    per_x = len(ay) * len(az)
    x_step = max(1, max_points // max(per_x, 1))
    y_step = len(ay) if per_x <= max_points else max(1, max_points // max(len(az), 1))
    for i in range(0, len(ax), x_step):
        for j in range(0, max(len(ay), 1), max(y_step, 1)):
            pts = _grid([ax[i : i + x_step], ay[j : j + y_step], az])
            if len(pts) == 0:
                continue
            inside = mesh.contains(pts) if shape.type == "mesh" else signed_distance(shape, pts) <= 0
            yield pts[inside]


def sample_shell(shape, spacing: float, thickness: float, mesh=None) -> np.ndarray:
    """Lattice points inside a shape within `thickness` of its surface (boundary particles)."""
    lo, hi = bounds(shape, mesh, pad=thickness if shape.type == "plane" else 0.0)
    pts = lattice(lo, hi, spacing, anchor=lo)
    d = signed_distance(shape, pts, mesh)
    return pts[(d <= 0) & (d >= -thickness)]


def sample_walls(dmin, dmax, spacing: float, thickness: float, open_top: bool, periodic) -> np.ndarray:
    """Boundary layers just outside the domain box (none on periodic axes, none on top if open)."""
    dmin, dmax = np.asarray(dmin, float), np.asarray(dmax, float)
    layers = max(1, math.ceil(thickness / spacing - 1e-9))
    pad = np.where(periodic, 0.0, layers * spacing)
    lo, hi = dmin - pad, dmax + pad
    if open_top:
        hi[1] = dmax[1]
    pts = lattice(lo, hi, spacing, anchor=dmin)
    inside = np.all((pts > dmin) & (pts < dmax), axis=1)
    return pts[~inside]


def outside_distance(dmin, dmax, pts: np.ndarray, periodic) -> np.ndarray:
    """Distance of points outside the domain box to the box (periodic axes ignored)."""
    c = (np.asarray(dmin, float) + np.asarray(dmax, float)) / 2
    half = (np.asarray(dmax, float) - np.asarray(dmin, float)) / 2
    d = np.abs(pts - c) - half
    d[:, np.asarray(periodic, bool)] = 0.0
    return np.linalg.norm(np.maximum(d, 0.0), axis=1)


def colour_field_normals(points: np.ndarray, support: float, period=None) -> np.ndarray:
    """Outward normals of a solid from the gradient of its colour field [MCG03].

    `period`: per-axis period length (0 for open axes), so that seams of periodic domains see
    their images."""
    from scipy.spatial import cKDTree

    normals = np.zeros_like(points)
    if period is not None and any(p > 0 for p in period):
        lo = points.min(0)
        span = points.max(0) - lo
        box = np.array([p if p > 0 else 4 * (span[a] + support) + 1.0 for a, p in enumerate(period)])
        shifted = np.mod(points - lo, box)
        tree = cKDTree(shifted, boxsize=box)
    else:
        box, shifted = None, points
        tree = cKDTree(points)
    pairs = tree.query_pairs(support, output_type="ndarray")
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        rij = shifted[i] - shifted[j]
        if box is not None:
            rij -= box * np.round(rij / box)
        r = np.linalg.norm(rij, axis=1, keepdims=True)
        w = (support - r) ** 2 * rij / np.maximum(r, 1e-12)  # −∇W (spiky), any positive radial profile works
        np.add.at(normals, i, w)
        np.add.at(normals, j, -w)
    norm = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.where(norm > 1e-12, normals / np.maximum(norm, 1e-12), 0.0)


def unit_lattice(support: float) -> np.ndarray:
    """The points of a cubic lattice of spacing 1 around the origin (included) that a kernel of
    this support (in spacings) can reach, as an (N, 3) array: the lattice sums' neighbourhood."""
    n = math.ceil(support) + 1
    ax = np.arange(-n, n + 1, dtype=float)
    return np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)


def lattice_density_sum(kernel: str, spacing: float, support: float) -> float:
    """Σ_j W(|x_j|, h) over an infinite cubic lattice, including j = 0 (numpy twin of kernels.py)."""
    g = unit_lattice(support / spacing) * spacing
    return float(kernel_w(kernel, np.linalg.norm(g, axis=1), support).sum())


def lattice_dfsph_factor(kernel: str, support: float) -> float:
    """DFSPH's factor α = 1 / Σ_j |V ∇W_ij|² of a particle inside a full cubic lattice of spacing 1
    (where Σ_j V ∇W_ij = 0), for a kernel of this support in spacings, with the volume V = 1 / Σ_j W_ij
    that the layout's mass calibration gives. α scales with the spacing squared: a particle of
    kernel support h has α = this × (h / support)²."""
    volume = 1.0 / lattice_density_sum(kernel, 1.0, support)
    r = np.linalg.norm(unit_lattice(support), axis=1)
    r = r[r > 0]  # ∇W_ii = 0 (the gradient's direction r̂ vanishes), whatever dW/dr is at r = 0
    return 1.0 / float(np.sum((volume * kernel_derivative(kernel, r, support)) ** 2))


def kernel_derivative(kernel: str, r: np.ndarray, h: float) -> np.ndarray:
    """dW/dr of the scheme's gradient kernel (numpy twin of kernels.py: spiky or cubic spline)."""
    if kernel == "mcg03":
        return np.where(r < h, -45.0 / (math.pi * h**6) * (h - r) ** 2, 0.0)
    q = r / h
    sigma = 8.0 / (math.pi * h**3)
    return np.where(
        q <= 0.5, sigma * 6 * (3 * q * q - 2 * q) / h, np.where(q <= 1.0, -sigma * 6 * (1 - q) ** 2 / h, 0.0)
    )


def kernel_w(kernel: str, r: np.ndarray, h: float) -> np.ndarray:
    if kernel == "mcg03":
        return np.where(r < h, 315.0 / (64.0 * math.pi * h**9) * np.clip(h * h - r * r, 0, None) ** 3, 0.0)
    q = r / h
    sigma = 8.0 / (math.pi * h**3)
    return np.where(q <= 0.5, sigma * (6 * (q**3 - q**2) + 1), np.where(q <= 1.0, sigma * 2 * (1 - q) ** 3, 0.0))
