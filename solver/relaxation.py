"""Relaxed seeding: an object's lattice points moved into an irregular, blue-noise-like arrangement.

A lattice seeds every object exactly, but its rows and columns stay visible: a rendered side shows
vertical fluting at the particle spacing. Relaxation keeps the lattice's count (so the object's
volume and mass) and moves the points apart from each other by a short-range repulsion until their
arrangement has no preferred direction, as in the particle relaxation of Colagrossi et al. 2012
and the blue-noise sampling of Jiang et al. 2015 (here a geometric repulsion, not an SPH pressure
solve: it needs no solver and runs before the particles exist).

Each iteration moves every point by Σ_j (1 - r_ij / R)² r̂_ij · step · s (R = reach · s), capped at
a quarter spacing, then projects it back to at least half a spacing inside its own shape and half a
spacing outside every collider. The surface layer settles at half a spacing below the surface, as
the lattice's cell centres do, but irregular within it. The start (`seeding.start`) is as many points
drawn uniformly in the shape (default) or the lattice itself, plus an optional uniform jitter; every
draw comes from the shot's seed and the object's index, so the result is deterministic.
"""

from __future__ import annotations

import numpy as np

from . import seeding

# one-sided finite difference for the gradient of a signed distance, in spacings
_GRADIENT_STEP = 1.0e-3
_PROJECTION_PASSES = 4


def relax(points: np.ndarray, spacing: float, params, rng: np.random.Generator, shape, mesh=None, obstacles=()):
    """`points` (the object's lattice, inside `shape`) relaxed; `obstacles` is a list of
    (shape, mesh) the points keep out of (the colliders). Same count and order of ids."""
    from scipy.spatial import cKDTree

    s = float(spacing)
    reach = params.reach * s
    x = _scatter(len(points), s, rng, shape, mesh, obstacles) if params.start == "random" else points
    x = x + rng.uniform(-0.5, 0.5, x.shape) * params.jitter * s
    x = _confine(x, s, shape, mesh, obstacles)
    for _ in range(params.iterations):
        pairs = cKDTree(x).query_pairs(reach, output_type="ndarray")
        push = np.zeros_like(x)
        if len(pairs):
            i, j = pairs[:, 0], pairs[:, 1]
            d = x[i] - x[j]
            r = np.linalg.norm(d, axis=1, keepdims=True)
            f = (1.0 - r / reach) ** 2 * d / np.maximum(r, 1e-12 * s)
            for axis in range(3):
                push[:, axis] = np.bincount(i, f[:, axis], len(x)) - np.bincount(j, f[:, axis], len(x))
        step = push * (params.step * s)
        length = np.linalg.norm(step, axis=1, keepdims=True)
        cap = 0.25 * s
        x = x + np.where(length > cap, step * (cap / np.maximum(length, 1e-30)), step)
        x = _confine(x, s, shape, mesh, obstacles)
    return x


def _scatter(count: int, s: float, rng, shape, mesh, obstacles) -> np.ndarray:
    """`count` points drawn uniformly in the shape's part half a spacing clear of its surface and the
    obstacles (rejection sampling from the bounds, in draws of at least the count)."""
    lo, hi = seeding.bounds(shape, mesh)
    found: list[np.ndarray] = []
    have = 0
    while have < count:
        y = rng.uniform(lo, hi, (max(count, 1024), 3))
        ok = seeding.signed_distance(shape, y, mesh) <= 0.0
        for obstacle, obstacle_mesh in obstacles:
            ok &= seeding.signed_distance(obstacle, y, obstacle_mesh) >= 0.0
        found.append(y[ok])
        have += int(ok.sum())
    return np.concatenate(found)[:count]


def _confine(x: np.ndarray, s: float, shape, mesh, obstacles) -> np.ndarray:
    """Points pulled back to half a spacing inside `shape` and pushed half a spacing out of every obstacle
    (alternating projections: where an obstacle meets the surface, one push can undo another)."""
    for _ in range(_PROJECTION_PASSES if obstacles else 1):
        x = _keep(x, s, shape, mesh, inside=True)
        for obstacle, obstacle_mesh in obstacles:
            x = _keep(x, s, obstacle, obstacle_mesh, inside=False)
    return x


def _keep(x: np.ndarray, s: float, shape, mesh, inside: bool) -> np.ndarray:
    sign = 1.0 if inside else -1.0
    d = sign * seeding.signed_distance(shape, x, mesh)  # > -s/2: too close to (or past) the surface
    bad = np.flatnonzero(d > -0.5 * s)
    if len(bad) == 0:
        return x
    y = x[bad]
    grad = np.empty_like(y)
    eps = _GRADIENT_STEP * s
    for axis in range(3):
        dy = np.zeros(3)
        dy[axis] = eps
        grad[:, axis] = sign * (seeding.signed_distance(shape, y + dy, mesh) - d[bad] * sign) / eps
    norm = np.linalg.norm(grad, axis=1, keepdims=True)
    grad = np.where(norm > 1e-12, grad / np.maximum(norm, 1e-12), 0.0)
    out = x.copy()
    out[bad] = y - (d[bad] + 0.5 * s)[:, None] * grad
    return out


def calibrated_masses(
    everything: np.ndarray,
    mine: np.ndarray,
    depth: np.ndarray,
    kernel: str,
    h: float,
    rest_density: float,
    boundary_share: np.ndarray | None = None,
) -> np.ndarray:
    """Masses for the relaxed particles `mine` (indices into `everything`, all particles' positions)
    so that none starts compressed: m_i = ρ0 min((1 − Φ_i) / S_i, 1 / S_ref), S_i = Σ_j W(r_ij, h)
    over every particle (solid and boundary neighbours carry the particle's own mass in the solver's
    sums, so an all-solid neighbourhood gives ρ_i = m_i S_i), S_ref the mean S_i of those deeper
    than h, Φ_i the map boundaries' ∫ W at the particle (`boundary_share`; their share of ρ_i is
    ρ0 Φ_i, so none without maps). An interior particle in a denser spot, or one that a map wall
    already fills, is lighter and at rest density exactly; the thinner spots and the surface take
    the typical mass. Without this a particle that melts inside a denser solid spot is compressed
    with nowhere to go, and the pressure solve chases it (faster every step)."""
    from scipy.spatial import cKDTree

    pairs = cKDTree(everything[mine]).sparse_distance_matrix(cKDTree(everything), h, output_type="ndarray")
    w = seeding.kernel_w(kernel, pairs["v"], h)
    sums = np.bincount(pairs["i"], w, len(mine))  # the self pair (r = 0) included
    deep = depth > h
    reference = float(sums[deep].mean()) if deep.any() else float(sums.max())
    # Φ ≥ 1/2 only on or past a boundary's surface, where contact pushes the particle out anyway
    free = 1.0 if boundary_share is None else np.clip(1.0 - boundary_share, 0.5, 1.0)
    return rest_density * np.minimum(free / sums, 1.0 / reference)
