"""Neighbourhoods from cache positions, for the pre-render steps (seed ellipsoids, Yu & Turk).

Only the particles that need a shape are asked about (the `rows`: the visible ones when interior
culling is on), and each gets a fixed-width block of its K nearest particles within the largest
search radius: one scipy cKDTree k-nearest query over every core (`workers=-1`). Blocks that come
back full may have missed a neighbour and are asked again with twice the width, so no neighbour is
ever dropped. Per-particle sums are then plain sums along the block's axis (padding weighs 0): no
scatter, no sort, no per-pair Python."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

FIRST_WIDTH = 48  # neighbours per block at first: SPH neighbourhoods hold 30-40 at h = 2 spacings
# the tree's distance bound is strict and its distances may differ from ours in the last bit: it is
# asked this much farther out, and the pairs are then kept by our own |x_j - x_i| <= radius_i
BOUND_SLACK = 1e-9


@dataclass(frozen=True)
class Neighbourhoods:
    """For each row particle i (rows[k]), its neighbours j != i with |x_j - x_i| <= radius_i,
    in a (R, K) block; `valid` marks the real entries (padding has j = i, offset 0, dist 0)."""

    rows: np.ndarray  # (R,) the particles asked about
    j: np.ndarray  # (R, K) neighbour index
    valid: np.ndarray  # (R, K) bool
    offset: np.ndarray  # (R, K, 3) float64, x_j - x_i
    dist: np.ndarray  # (R, K) float64, |x_j - x_i|

    def count(self) -> np.ndarray:
        """(R,) neighbours per row particle (itself not counted)."""
        return self.valid.sum(axis=1)

    def pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """The directed pairs (i, j) as two flat arrays, in row order."""
        rows = np.broadcast_to(self.rows[:, None], self.j.shape)
        return rows[self.valid], self.j[self.valid]


def neighbourhoods(positions: np.ndarray, radius: np.ndarray | float, rows: np.ndarray | None = None) -> Neighbourhoods:
    """Neighbours of each particle in `rows` (indices; None: all) among all `positions`, within
    `radius` (scalar or per particle, read at the row particle)."""
    x = np.asarray(positions, "f8")
    n = len(x)
    rows = np.arange(n) if rows is None else np.asarray(rows, np.intp)
    r = np.broadcast_to(np.asarray(radius, "f8"), (n,))[rows]
    width = min(FIRST_WIDTH, n)
    if len(rows) == 0 or n < 2 or r.max() < 0:
        return _assemble(x, rows, r, np.zeros((len(rows), 1), np.intp) + rows[:, None])
    tree = cKDTree(x, balanced_tree=False, compact_nodes=False)  # builds in half the time, queries as fast
    bound = float(r.max()) * (1 + BOUND_SLACK)
    index = _nearest(tree, x[rows], width, bound, n)
    full = index[:, -1] < n  # the last slot is taken: there may be more neighbours beyond it
    while full.any() and width < n:
        width = min(2 * width, n)
        wider = _nearest(tree, x[rows[full]], width, bound, n)
        grown = np.full((len(rows), width), n, np.intp)
        grown[:, : index.shape[1]] = index
        grown[full] = wider
        index = grown
        full = index[:, -1] < n
    used = int(np.max(np.sum(index < n, axis=1), initial=1))  # nearest first: later columns are padding
    return _assemble(x, rows, r, index[:, :used])


def _nearest(tree: cKDTree, points: np.ndarray, width: int, bound: float, n: int) -> np.ndarray:
    """(len(points), width) indices of the nearest particles within `bound`, `n` where none."""
    _, index = tree.query(points, k=width, distance_upper_bound=bound, workers=-1)
    return np.asarray(index, np.intp).reshape(len(points), width)


def _assemble(x: np.ndarray, rows: np.ndarray, r: np.ndarray, index: np.ndarray) -> Neighbourhoods:
    n = len(x)
    missing = index >= n
    j = np.where(missing, rows[:, None], index)
    offset = x[j] - x[rows][:, None, :]
    dist = np.sqrt(np.einsum("rkc,rkc->rk", offset, offset))
    valid = ~missing & (j != rows[:, None]) & (dist <= r[:, None])
    offset[~valid] = 0.0
    dist[~valid] = 0.0
    return Neighbourhoods(rows, np.where(valid, j, rows[:, None]), valid, offset, dist)
