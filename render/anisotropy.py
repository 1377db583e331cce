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
Sums run over the neighbour pair list (render.neighbours), written with offsets d_j = x_j - x_i:
x_w = x_i + m, m = sum_j w_ij d_j / W, and C = sum_j w_ij d_j d_j^T / W - m m^T.
"""

from __future__ import annotations

import numpy as np

from .neighbours import neighbour_pairs

UPPER = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))  # the covariance's six distinct entries


def yu_turk_ellipsoids(positions: np.ndarray, radii: np.ndarray, h: np.ndarray, spec) -> tuple[np.ndarray, np.ndarray]:
    """(centres (N, 3), semi-axis rows (N, 3, 3)), float32."""
    x = positions.astype("f8")
    n = len(x)
    search = spec.neighbour_radius * np.broadcast_to(np.asarray(h, "f8"), (n,))
    pairs = neighbour_pairs(x, search)
    w = 1.0 - (pairs.dist / search[pairs.i]) ** 3
    wsum = 1.0 + pairs.sum(w)  # the particle itself: weight 1, offset 0
    mean = pairs.weighted_sum(w, (0,), (1,), (2,)) / wsum[:, None]  # x_w - x_i
    second = pairs.weighted_sum(w, *UPPER) / wsum[:, None]
    cov = np.empty((n, 3, 3))
    for c, (a, b) in enumerate(UPPER):  # sum w (d - m)(d - m)^T / W = sum w d d^T / W - m m^T
        cov[:, a, b] = cov[:, b, a] = second[:, c] - mean[:, a] * mean[:, b]
    evals, evecs = np.linalg.eigh(cov)  # ascending
    evals, evecs = evals[:, ::-1], evecs[:, :, ::-1]
    s1 = np.maximum(evals[:, 0], 1e-30)
    sig = np.maximum(evals, (s1 / spec.k_r)[:, None])
    isotropic = pairs.count() < spec.min_neighbours  # neighbours, not counting itself
    sig[isotropic] = 1.0
    scale = sig / np.cbrt(np.prod(sig, axis=1))[:, None]
    axes = np.transpose(evecs * (scale * radii[:, None])[:, None, :], (0, 2, 1))  # rows = axes
    lam = spec.position_smoothing
    centres = np.where(isotropic[:, None], x, x + lam * mean)  # (1 - lambda) x_i + lambda x_w
    return centres.astype("f4"), axes.astype("f4")
