"""Pre-render step: anisotropic ellipsoids from the neighbourhood covariance (Yu & Turk 2010,
"Reconstructing Surfaces of Particle-Based Fluids Using Anisotropic Kernels", §3-4).

For particle i with search radius r_i (neighbour_radius x h_i) and weights w_ij = 1 - (d_ij/r_i)^3:
    x_w = sum_j w_ij x_j / sum_j w_ij                       (weighted mean, eq. 6)
    C   = sum_j w_ij (x_j - x_w)(x_j - x_w)^T / sum_j w_ij  (weighted covariance, eq. 5)
    C   = R diag(s1 >= s2 >= s3) R^T
    s~  = (s1, max(s2, s1/k_r), max(s3, s1/k_r)) with k_r = 4, or isotropic when i has fewer than
          N_eps = 25 neighbours                              (eq. 10)
The semi-axes are the columns of R scaled by s~_k / (s~1 s~2 s~3)^(1/3) x r_i: the ellipsoid keeps
the sphere's volume. Centres move to (1 - lambda) x_i + lambda x_w (Laplacian smoothing, eq. 11).
Sums run over each particle's neighbourhood block (render.neighbours), written with offsets
d_j = x_j - x_i: x_w = x_i + m, m = sum_j w_ij d_j / W, and C = sum_j w_ij d_j d_j^T / W - m m^T.
Only the particles asked for (`shaped`: the visible ones when interior culling is on) get an
ellipsoid; the rest stay spheres at their own position. Interior particles are drawn by the
thickness pass alone, which sums chord lengths: over the screen, a volume-keeping ellipsoid adds the
same thickness as its sphere.
"""

from __future__ import annotations

import numpy as np

from .neighbours import Neighbourhoods, neighbourhoods


def weighted_covariance(hoods: Neighbourhoods, search: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row particle: (x_w - x_i (R, 3), C (R, 3, 3)) with w_ij = 1 - (d_ij / search_i)^3 and the
    particle itself counted with weight 1 at offset 0."""
    w = np.where(hoods.valid, 1.0 - (hoods.dist / search[hoods.rows][:, None]) ** 3, 0.0)
    wsum = 1.0 + w.sum(axis=1)
    weighted = w[:, :, None] * hoods.offset
    mean = weighted.sum(axis=1) / wsum[:, None]
    second = np.matmul(weighted.transpose(0, 2, 1), hoods.offset) / wsum[:, None, None]  # sum_j w d d^T
    return mean, second - mean[:, :, None] * mean[:, None, :]


def yu_turk_ellipsoids(
    positions: np.ndarray, radii: np.ndarray, h: np.ndarray, spec, shaped: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(centres (N, 3), semi-axis rows (N, 3, 3)), float32. `shaped`: which particles get an
    ellipsoid (bool, N; None: all); the others are spheres of their radius."""
    x = positions.astype("f8")
    n = len(x)
    radii = np.asarray(radii, "f8")
    centres = x.copy()
    axes = np.eye(3)[None] * radii[:, None, None]
    rows = np.arange(n) if shaped is None else np.flatnonzero(shaped)
    search = spec.neighbour_radius * np.broadcast_to(np.asarray(h, "f8"), (n,))
    hoods = neighbourhoods(x, search, rows)
    anisotropic = hoods.count() >= spec.min_neighbours  # neighbours, not counting itself
    rows = rows[anisotropic]
    mean, cov = weighted_covariance(hoods, search)
    mean, cov = mean[anisotropic], cov[anisotropic]
    evals, evecs = np.linalg.eigh(cov)  # ascending
    evals, evecs = evals[:, ::-1], evecs[:, :, ::-1]
    s1 = np.maximum(evals[:, 0], 1e-30)
    sig = np.maximum(evals, (s1 / spec.k_r)[:, None])
    scale = sig / np.cbrt(np.prod(sig, axis=1))[:, None]
    axes[rows] = np.transpose(evecs * (scale * radii[rows, None])[:, None, :], (0, 2, 1))  # rows = axes
    centres[rows] += spec.position_smoothing * mean  # (1 - lambda) x_i + lambda x_w
    return centres.astype("f4"), axes.astype("f4")
