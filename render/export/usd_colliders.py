"""Colliders as UsdGeom.Mesh, rebuilt from the shot's [[colliders]] shapes.

The cache holds colliders only as boundary particles; the surfaces artists want come from the shot.
Primitives are placed like the shot loader places them: `rotate_deg` (XYZ Euler, R = Rz Ry Rx) turns
a shape about its centre. Mesh files: scale, then translate, then rotate about the centre of the
scaled and translated bounds. Colliders do not move (the shot has no animated colliders).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh
from pxr import Gf, Usd, UsdGeom, Vt

from pipeline.shot import LoadedShot, rotation_matrix

from .usd_scene import prim_name

SPHERE_SUBDIVISIONS = 3  # 1280 triangles
CYLINDER_SECTIONS = 48
COLLIDER_COLOR = (0.45, 0.45, 0.5)

# trimesh builds cylinders along z; these turn z onto the shot's axis (the shape is symmetric)
_Z_TO_AXIS = {
    "z": np.eye(3),
    "y": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
    "x": np.array([[0, 0, 1.0], [0, 1, 0], [-1, 0, 0]]),
}


def collider_mesh(shape, asset: Path | None = None) -> trimesh.Trimesh:
    """A shot shape (box, sphere, cylinder, mesh) as a triangle mesh in world space (m)."""
    if shape.type == "box":
        lo, hi = np.array(shape.min), np.array(shape.max)
        mesh, centre = trimesh.creation.box(extents=hi - lo), (lo + hi) / 2
    elif shape.type == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=shape.radius)
        centre = np.array(shape.center)
    elif shape.type == "cylinder":
        mesh = trimesh.creation.cylinder(radius=shape.radius, height=shape.height, sections=CYLINDER_SECTIONS)
        mesh.vertices = mesh.vertices @ _Z_TO_AXIS[shape.axis].T
        centre = np.array(shape.center)
    elif shape.type == "mesh":
        mesh = trimesh.load(asset, force="mesh")
        mesh.vertices = mesh.vertices * np.asarray(shape.scale, dtype=float) + np.asarray(shape.translate)
        centre = mesh.bounds.mean(axis=0)
        mesh.vertices = mesh.vertices - centre
    else:  # the shot schema admits no other shapes
        raise ValueError(f"unknown collider shape {shape.type!r}")
    mesh.vertices = mesh.vertices @ rotation_matrix(shape.rotate_deg).T + centre
    return mesh


def author_collider(stage: Usd.Stage, path: str, mesh: trimesh.Trimesh, name: str) -> UsdGeom.Mesh:
    points = np.ascontiguousarray(mesh.vertices, dtype=np.float32)
    usd_mesh = UsdGeom.Mesh.Define(stage, path)
    usd_mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    usd_mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(mesh.faces), 3, dtype=np.int32)))
    usd_mesh.CreateFaceVertexIndicesAttr(
        Vt.IntArray.FromNumpy(np.ascontiguousarray(mesh.faces.ravel(), dtype=np.int32))
    )
    usd_mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # a hard collider, not a subdivision cage
    usd_mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)  # trimesh winds faces counter-clockwise, outward
    usd_mesh.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([points.min(0), points.max(0)])))
    usd_mesh.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*COLLIDER_COLOR)]))
    usd_mesh.GetPrim().SetDocumentation(f"tallow collider {name!r}, static, rebuilt from the shot's shape")
    return usd_mesh


def author_colliders(stage: Usd.Stage, parent: str, shot: LoadedShot) -> list[str]:
    """Define one Mesh per shot collider under `parent`; returns the prim paths."""
    paths = []
    for i, collider in enumerate(shot.spec.colliders):
        asset = shot.assets.get(f"colliders[{i}].shape.path")
        path = f"{parent}/{prim_name(collider.name)}"
        author_collider(stage, path, collider_mesh(collider.shape, asset), collider.name)
        paths.append(path)
    return paths
