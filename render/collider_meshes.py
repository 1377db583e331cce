"""The shot's colliders as triangle meshes (trimesh), for the opaque collider pass.

Primitives rotate about their centre (XYZ Euler, as the shot schema says); mesh files are scaled,
translated, then rotated about their bounding-box centre. Boxes keep flat normals (one vertex per
face corner), round shapes smooth ones."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.shot import rotation_matrix

ROUND_SUBDIVISIONS = 3  # icosphere subdivisions
CYLINDER_SECTIONS = 48


@dataclass(frozen=True)
class TriangleMesh:
    name: str
    vertices: np.ndarray  # (3 T, 3) triangle soup
    normals: np.ndarray  # (3 T, 3)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.vertices.min(0), self.vertices.max(0)


def _soup(mesh, smooth: bool, name: str) -> TriangleMesh:
    faces = np.asarray(mesh.faces)
    verts = np.asarray(mesh.vertices)[faces].reshape(-1, 3)
    if smooth:
        normals = np.asarray(mesh.vertex_normals)[faces].reshape(-1, 3)
    else:
        normals = np.repeat(np.asarray(mesh.face_normals), 3, axis=0)
    return TriangleMesh(name, verts.astype("f4"), normals.astype("f4"))


def shape_mesh(shape, name: str = "", asset_path=None) -> TriangleMesh:
    import trimesh

    rot = rotation_matrix(shape.rotate_deg)
    if shape.type == "box":
        lo, hi = np.array(shape.min), np.array(shape.max)
        mesh = trimesh.creation.box(extents=hi - lo)
        centre, smooth = (lo + hi) / 2, False
    elif shape.type == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=ROUND_SUBDIVISIONS, radius=shape.radius)
        centre, smooth = np.array(shape.center), True
    elif shape.type == "cylinder":
        mesh = trimesh.creation.cylinder(radius=shape.radius, height=shape.height, sections=CYLINDER_SECTIONS)
        to_axis = {
            "x": trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]),
            "y": trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]),
            "z": np.eye(4),
        }[shape.axis]  # trimesh cylinders run along z
        mesh.apply_transform(to_axis)
        centre, smooth = np.array(shape.center), False
    elif shape.type == "mesh":
        mesh = trimesh.load(asset_path, force="mesh")
        mesh.apply_scale(shape.scale if isinstance(shape.scale, float) else np.array(shape.scale))
        mesh.apply_translation(shape.translate)
        centre = mesh.bounds.mean(axis=0)
        mesh.apply_translation(-centre)
        smooth = False
    else:
        raise ValueError(f"collider shape {shape.type!r}")
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rot, centre
    mesh.apply_transform(m)
    return _soup(mesh, smooth, name)


def shot_collider_meshes(shot) -> list[TriangleMesh]:
    """Meshes for every collider of a `LoadedShot`."""
    out = []
    for i, col in enumerate(shot.spec.colliders):
        asset = shot.assets.get(f"colliders[{i}].shape.path")
        out.append(shape_mesh(col.shape, col.name, asset))
    return out
