"""The flow-control curves as the run uses them: read (pipeline/shot/curves.py), moved onto the
surface they were drawn on, resampled into nodes, with each node's direction along the curve and,
for shape contours, the surface normal and the repulsion direction of the seed's fig. 18.

Projection onto an object or collider: Newton steps on its signed distance, x ← x − φ(x) ∇φ(x),
the gradient by central differences a tenth of a node spacing wide; resampled again afterwards, as
the projection stretches the curve where the surface bends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.shot.curves import read_polyline, resample

from .seeding import load_mesh, signed_distance

PROJECTION_STEPS = 4  # Newton steps on φ: a node a few spacings off a primitive lands within 1e-6 m
GRADIENT_STEP = 0.1  # of a node spacing: the central-difference step of ∇φ
DRAWN_QUANTUM = 1e-6  # m: drawn points are rounded to this (far below any particle spacing)


@dataclass(frozen=True)
class ControlCurve:
    name: str
    kind: str  # "path" | "contour"
    closed: bool
    nodes: np.ndarray  # (M, 3) m
    tangents: np.ndarray  # (M, 3) unit direction to the next node (the last open node: from the one before)
    normals: np.ndarray  # (M, 3) unit normal of the surface under each node (+Y, or `up`, without one)
    spacing: float  # m between nodes
    ranges: dict  # metres: {"influence": R} or {"inner": h1, "outer": h2}

    def manifest_entry(self) -> dict:
        """The cache's record of this curve (pipeline/cache/schema.py, Manifest.controls)."""
        return {
            "name": self.name,
            "kind": self.kind,
            "closed": self.closed,
            "points": [[float(c) for c in p] for p in self.nodes.astype(np.float32)],
            "ranges": {k: float(v) for k, v in self.ranges.items()},
        }


def surface_function(shot, name: str):
    """φ(points) of the object or collider `name` (negative inside)."""
    spec = shot.spec
    for section, items in (("objects", spec.objects), ("colliders", spec.colliders)):
        for i, item in enumerate(items):
            if item.name == name:
                mesh = None
                if item.shape.type == "mesh":
                    mesh = load_mesh(item.shape, shot.asset(f"{section}[{i}].shape.path"))
                return lambda pts, shape=item.shape, mesh=mesh: signed_distance(shape, pts, mesh)
    raise KeyError(name)  # load_shot refuses a project_onto that names nothing


def gradient(phi, pts: np.ndarray, step: float) -> np.ndarray:
    g = np.zeros_like(pts)
    for a in range(3):
        e = np.zeros(3)
        e[a] = step
        g[:, a] = (phi(pts + e) - phi(pts - e)) / (2 * step)
    return g


def project(phi, pts: np.ndarray, step: float) -> np.ndarray:
    x = np.asarray(pts, float).copy()
    for _ in range(PROJECTION_STEPS):
        g = gradient(phi, x, step)
        norm2 = np.maximum((g * g).sum(axis=1), 1e-12)
        x -= (phi(x) / norm2)[:, None] * g
    return x


def tangents_of(nodes: np.ndarray, closed: bool) -> np.ndarray:
    nxt = np.roll(nodes, -1, axis=0) - nodes
    if not closed:
        nxt[-1] = nodes[-1] - nodes[-2]
    return nxt / np.maximum(np.linalg.norm(nxt, axis=1, keepdims=True), 1e-12)


def build_curve(shot, source, kind: str, default_spacing: float, ranges) -> ControlCurve:
    """One curve of the shot as nodes; `ranges(spacing)` gives its ranges in metres."""
    closed = bool(getattr(source, "closed", False))
    spacing = float(source.node_spacing or default_spacing)
    # on a micrometre grid: an inline polyline and the same one drawn in a DCC (float32, other units
    # and axes, under transforms: off by rounding) give the same nodes bit for bit
    drawn = np.round(read_polyline(source, shot.path) / DRAWN_QUANTUM) * DRAWN_QUANTUM
    pts = resample(drawn, spacing, closed)
    phi = None
    if source.project_onto is not None:
        phi = surface_function(shot, source.project_onto)
        pts = project(phi, pts, GRADIENT_STEP * spacing)
        pts = project(phi, resample(pts, spacing, closed), GRADIENT_STEP * spacing)
    tangents = tangents_of(pts, closed)
    if phi is not None:
        normals = gradient(phi, pts, GRADIENT_STEP * spacing)
    else:
        up = np.asarray(getattr(source, "up", None) or (0.0, 1.0, 0.0), float)
        normals = np.broadcast_to(up, pts.shape).copy()
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    return ControlCurve(source.name, kind, closed, pts, tangents, normals, spacing, ranges(spacing))


def repulsion_directions(curve: ControlCurve) -> np.ndarray:
    """Fig. 18: n × t at each node (surface normal × direction to the next node). A closed contour is
    turned so that these point into its region whichever way it was drawn: the sign of its area about
    the mean normal, counter-clockwise seen from the normal's side, points n × t inwards."""
    d = np.cross(curve.normals, curve.tangents)
    if curve.closed:
        n = curve.normals.mean(axis=0)
        c = curve.nodes - curve.nodes.mean(axis=0)
        area = np.cross(c, np.roll(c, -1, axis=0)).sum(axis=0) @ n
        if area < 0:
            d = -d
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-12)
