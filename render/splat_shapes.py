"""Pre-render step (seed §3.6.2): particle render radii and the seed's stretched ellipsoids, from
cache attributes only.

Radius (fig. 23): r = radius_scale x ½ (m / rho)^(1/3), the half spacing a particle of mass m
occupies at density rho, so split particles (half the mass per split) draw smaller. The density is
clipped to [0.5, 1.5] x the median so that thin surface neighbourhoods do not inflate it.

Ellipsoids (figs. 24-25): the long axis follows the flow in thread middles (stretch
1 + (flow_stretch - 1) s) and the colour-field normal at droplet tips (tip_stretch), with
s = min(|v| / speed_ref, 1); the other two axes shrink by 1/sqrt(stretch) (volume kept). The
normal is the colour-field gradient n = -grad c, grad c_i = sum_j (m_j / rho_j) grad W(x_i - x_j, h)
(Müller et al. 2003, poly6 kernel). A particle is a tip when its neighbours lie behind it along the
flow (mean offset along the flow below -TIP_OFFSET h).
"""

from __future__ import annotations

import numpy as np

from .neighbours import Neighbourhoods, neighbourhoods

TIP_OFFSET = 0.15  # in units of h; the leading particle of a thread has its neighbours behind it
DENSITY_CLIP = (0.5, 1.5)


def render_radii(arrays: dict[str, np.ndarray], spec) -> np.ndarray:
    if spec.radius_from == "radius":
        r = arrays["radius"].astype("f8")
    else:
        rho = arrays["density"].astype("f8")
        med = np.median(rho[rho > 0]) if np.any(rho > 0) else 1.0
        rho = np.clip(rho, DENSITY_CLIP[0] * med, DENSITY_CLIP[1] * med)
        r = 0.5 * np.cbrt(arrays["mass"].astype("f8") / rho)
    return (spec.radius_scale * r).astype("f4")


def orthonormal_frame(first: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rows: `first` (unit), `hint` made orthogonal to it, and their cross product."""
    e0 = first / np.linalg.norm(first, axis=1, keepdims=True)
    e1 = hint - np.sum(hint * e0, axis=1, keepdims=True) * e0
    bad = np.linalg.norm(e1, axis=1) < 1e-6  # hint parallel to first: any perpendicular
    alt = np.where(np.abs(e0[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    e1[bad] = np.cross(e0[bad], alt[bad])
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    return np.stack([e0, e1, np.cross(e0, e1)], axis=1)


def colour_field_normals(hoods: Neighbourhoods, mass, density, h) -> np.ndarray:
    """(R, 3) unit outward normals -grad c / |grad c| of the row particles (zero where the field is flat)."""
    vol = mass / np.maximum(density, 1e-12)
    r2 = hoods.dist**2
    hh = (h[hoods.rows] ** 2)[:, None]
    # poly6 gradient: -945 / (32 pi h^9) r (h^2 - r^2)^2 with r = x_i - x_j = -offset; constants
    # cancel in the normalisation
    w = np.where(hoods.valid & (r2 < hh), (hh - r2) ** 2, 0.0) * vol[hoods.j]
    grad = np.einsum("rk,rkc->rc", w, hoods.offset)
    length = np.linalg.norm(grad, axis=1, keepdims=True)
    return np.where(length > 0, -grad / np.maximum(length, 1e-30), 0.0)


def seed_ellipsoids(
    arrays: dict[str, np.ndarray], radii: np.ndarray, spec, shaped: np.ndarray | None = None
) -> np.ndarray:
    """(N, 3, 3) semi-axis rows for the seed's stretched ellipsoids. `shaped`: the particles that may
    stretch (bool, N; None: all; the visible ones when interior culling is on); the rest are spheres."""
    x = arrays["position"].astype("f8")
    v = arrays["velocity"].astype("f8")
    h = arrays["h"].astype("f8")
    radii = np.asarray(radii, "f8")
    axes = np.eye(3)[None] * radii[:, None, None]
    speed = np.linalg.norm(v, axis=1)
    s = np.clip(speed / spec.speed_ref, 0.0, 1.0)
    s = np.where(arrays["phase"] == 1, s, 0.0)  # only liquid stretches
    # particles that do not stretch are spheres whatever their frame: only the others need neighbours
    stretching = (s > 0) if shaped is None else (s > 0) & shaped
    rows = np.flatnonzero(stretching)
    if len(rows) == 0:
        return axes.astype("f4")
    hoods = neighbourhoods(x, h, rows)
    normal = colour_field_normals(hoods, arrays["mass"].astype("f8"), arrays["density"].astype("f8"), h)
    flow = v[rows] / speed[rows, None]
    h_rows, s_rows = h[rows], s[rows]

    along = np.einsum("rkc,rc->rk", hoods.offset, flow)  # neighbour offsets along i's flow (0 for padding)
    mean_offset = along.sum(axis=1) / np.maximum(hoods.count(), 1)
    has_normal = np.linalg.norm(normal, axis=1) > 0
    tip = (mean_offset < -TIP_OFFSET * h_rows) & has_normal

    long_axis = np.where(tip[:, None], normal, flow)
    hint = np.where(tip[:, None], flow, np.where(has_normal[:, None], normal, [[0.0, 1.0, 0.0]]))
    frame = orthonormal_frame(long_axis, hint + 1e-9 * np.array([[0.3, 0.5, 0.7]]))
    stretch = 1.0 + np.where(tip, spec.tip_stretch - 1.0, spec.flow_stretch - 1.0) * s_rows
    lengths = np.stack([stretch, 1 / np.sqrt(stretch), 1 / np.sqrt(stretch)], axis=1) * radii[rows, None]
    axes[rows] = frame * lengths[:, :, None]
    return axes.astype("f4")


DENSE_CELLS_PER_PARTICLE = 64  # occupancy as a dense grid while it has at most this many cells per particle


def interior_mask(positions: np.ndarray, spacing: float) -> np.ndarray:
    """Particles that cannot be seen: all 26 cells around theirs (edge = the particle spacing) are
    occupied. Six face neighbours are not enough: on a lattice surface facing (1, 1, 1) the outer
    layer is a triangular grid of pitch sqrt(2) spacing whose holes lie 0.816 spacing from the
    nearest centre, beyond a 1.6 x half-spacing splat, and the view ray through a hole would pass
    culled particles all the way through the body (1-pixel depth holes that the normals turn into
    dark dots and streaks). With 26 the layer under such a surface is drawn too. Conservative: an
    empty cell anywhere around a particle keeps it. No tree: a dense occupancy grid where the
    particles fill their box well, else a sort of the cell keys."""
    if len(positions) == 0:
        return np.zeros(0, bool)
    cell = np.floor(positions / spacing).astype(np.int64)
    cell -= cell.min(0) - 1  # keep indices positive, with a free border for the neighbours
    dims = cell.max(0) + 2
    key = (cell[:, 0] * dims[1] + cell[:, 1]) * dims[2] + cell[:, 2]
    strides = np.array([dims[1] * dims[2], dims[2], 1])
    around = [int(np.dot(np.array(d) - 1, strides)) for d in np.ndindex(3, 3, 3) if d != (1, 1, 1)]
    inside = np.ones(len(positions), bool)
    if np.prod(dims) <= DENSE_CELLS_PER_PARTICLE * len(positions):
        occupied = np.zeros(int(np.prod(dims)), bool)
        occupied[key] = True
        for step in around:
            inside &= occupied[key + step]
        return inside
    occupied = np.unique(key)
    for step in around:
        k = key + step
        pos = np.searchsorted(occupied, k)
        inside &= occupied[np.minimum(pos, len(occupied) - 1)] == k
    return inside
