"""Splat sets: what the GPU draws for a group of particles (centres, radii or ellipsoid axes, tint)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SplatSet:
    """Particles as render primitives. `axes` (N, 3, 3): rows are the semi-axis vectors (world, m);
    None means spheres of `radii`."""

    centers: np.ndarray  # (N, 3) float32
    radii: np.ndarray  # (N,) float32, the sphere (or volume-equivalent) radius
    tint: np.ndarray  # (N, 3) float32, linear RGB
    axes: np.ndarray | None = None

    @property
    def count(self) -> int:
        return int(self.centers.shape[0])

    @property
    def kind(self) -> str:
        return "sphere" if self.axes is None else "ellipsoid"

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self.count == 0:
            return None
        reach = self.radii if self.axes is None else np.linalg.norm(self.axes, axis=2).max(axis=1)
        return (self.centers - reach[:, None]).min(0), (self.centers + reach[:, None]).max(0)

    def mean_radius(self) -> float:
        return float(np.mean(self.radii)) if self.count else 0.0

    def subset(self, mask: np.ndarray) -> SplatSet:
        return SplatSet(
            self.centers[mask], self.radii[mask], self.tint[mask], None if self.axes is None else self.axes[mask]
        )

    def instance_data(self) -> np.ndarray:
        """Interleaved float32 rows: sphere (c, r, tint), ellipsoid (c, a0, a1, a2, tint)."""
        if self.axes is None:
            cols = [self.centers, self.radii[:, None], self.tint]
        else:
            cols = [self.centers, self.axes.reshape(-1, 9), self.tint]
        return np.ascontiguousarray(np.hstack(cols).astype("f4"))


def empty_splats() -> SplatSet:
    z = np.zeros((0, 3), "f4")
    return SplatSet(z, np.zeros(0, "f4"), z)
