"""Neighbour pairs from cache positions, for the pre-render steps (seed ellipsoids, Yu & Turk).

One scipy cKDTree `query_pairs` at the largest search radius gives every unordered pair once; the
pairs are made directed (i -> j and j -> i) and filtered by i's own radius. Per-particle sums over
neighbours are then `np.bincount` over the pair list: no fixed-width (N, k) padding, no cap on the
neighbour count, and the offsets x_j - x_i are computed once per unordered pair."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class NeighbourPairs:
    """Directed pairs (i, j), j != i, with |x_j - x_i| <= radius_i."""

    n: int  # particles
    i: np.ndarray  # (P,) the particle
    j: np.ndarray  # (P,) its neighbour
    offset: np.ndarray  # (3, P) float64, x_j - x_i (one contiguous row per axis: bincount weights)
    dist: np.ndarray  # (P,) float64, |x_j - x_i|

    def count(self) -> np.ndarray:
        """Neighbours per particle (itself not counted)."""
        return np.bincount(self.i, minlength=self.n)

    def sum(self, *values: np.ndarray) -> np.ndarray:
        """Per-particle sums of per-pair values: one (P,) array -> (n,); several -> (n, k)."""
        out = [np.bincount(self.i, weights=v, minlength=self.n) for v in values]
        return out[0] if len(out) == 1 else np.stack(out, axis=1)

    def weighted_sum(self, w: np.ndarray, *axes: tuple[int, ...]) -> np.ndarray:
        """(n, len(axes)): per particle, sum_j w_ij prod_{a in axes[k]} offset_ij[a], for each k.
        One scratch array serves every column: fresh large temporaries cost page faults that
        outweigh the arithmetic."""
        scratch = np.empty(len(self.i))
        out = np.empty((self.n, len(axes)))
        for k, factors in enumerate(axes):
            np.multiply(w, self.offset[factors[0]], out=scratch)
            for a in factors[1:]:
                scratch *= self.offset[a]
            out[:, k] = np.bincount(self.i, weights=scratch, minlength=self.n)
        return out


def neighbour_pairs(positions: np.ndarray, radius: np.ndarray | float) -> NeighbourPairs:
    """Every directed pair within the first particle's `radius` (scalar or per particle; a
    negative radius: that particle gets no pairs of its own but is still others' neighbour)."""
    x = np.asarray(positions, "f8")
    n = len(x)
    r = np.broadcast_to(np.asarray(radius, "f8"), (n,))
    if n < 2 or r.max() < 0:
        empty = np.zeros(0, np.intp)
        return NeighbourPairs(n, empty, empty, np.zeros((3, 0)), np.zeros(0))
    pairs = cKDTree(x).query_pairs(float(r.max()), output_type="ndarray")
    a, b = np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1])
    xt = np.ascontiguousarray(x.T)
    off = np.stack([xt[c][b] - xt[c][a] for c in range(3)])
    d = np.sqrt(np.einsum("cp,cp->p", off, off))
    i, j = np.concatenate([a, b]), np.concatenate([b, a])
    offset, dist = np.concatenate([off, -off], axis=1), np.concatenate([d, d])
    keep = dist <= r[i]  # per-particle radii below the global maximum
    if not keep.all():
        i, j, offset, dist = i[keep], j[keep], offset[:, keep], dist[keep]
    return NeighbourPairs(n, i, j, offset, dist)
