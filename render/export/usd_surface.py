"""The wax surface in the stage: one UsdGeom.Mesh whose topology, points, normals and temperature
primvar are time-sampled per frame (the triangle count changes as the wax flows), and on request
the same mesh per frame as OBJ/PLY files under usd/surface/ (surface.py extracts it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pxr import Gf, Sdf, Usd, UsdGeom, Vt

from pipeline.cache import atomic_write_bytes

from .surface import Surface


def surface_file(folder: Path, shot: str, frame: int, ext: str) -> Path:
    return folder / f"{shot}.{frame:04d}.{ext}"


class SurfaceWriter:
    """A Mesh at `path`; `write` adds a frame's triangles (an empty frame gets empty arrays)."""

    def __init__(self, stage: Usd.Stage, path: str, color: tuple[float, float, float] | None):
        self.mesh = UsdGeom.Mesh.Define(stage, path)
        m = self.mesh
        m.GetPrim().SetDocumentation(
            "tallow wax surface: marching cubes on the splatted density ([export.usd].surface_iso), "
            "Taubin-smoothed; one topology per frame"
        )
        m.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)  # already smooth triangles, not a subdivision cage
        m.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
        for create in (m.CreatePointsAttr, m.CreateFaceVertexCountsAttr, m.CreateFaceVertexIndicesAttr):
            create()
        m.CreateNormalsAttr()
        m.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        m.CreateExtentAttr()
        self.temperature = UsdGeom.PrimvarsAPI(m.GetPrim()).CreatePrimvar(
            "temperature", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex
        )
        self.temperature.GetAttr().SetDocumentation("temperature in kelvin (K) of the nearest particle")
        self.temperature.GetAttr().SetCustomDataByKey("tallow:unit", "K")
        if color is not None:
            m.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(*color)]))

    def write(self, t: float, surface: Surface) -> None:
        points = np.ascontiguousarray(surface.vertices, dtype=np.float32)
        m = self.mesh
        m.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(points), t)
        m.GetFaceVertexCountsAttr().Set(Vt.IntArray.FromNumpy(np.full(len(surface.faces), 3, dtype=np.int32)), t)
        m.GetFaceVertexIndicesAttr().Set(
            Vt.IntArray.FromNumpy(np.ascontiguousarray(surface.faces.ravel(), dtype=np.int32)), t
        )
        m.GetNormalsAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(surface.normals, dtype=np.float32)), t)
        extent = np.stack([points.min(0), points.max(0)]) if len(points) else np.zeros((2, 3), np.float32)
        m.GetExtentAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(extent)), t)
        self.temperature.Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(surface.temperature, dtype=np.float32)), t)


def write_surface_files(surface: Surface, folder: Path, shot: str, frame: int, formats: tuple[str, ...]) -> list[Path]:
    """The frame's mesh as OBJ and/or PLY (with vertex normals), each written atomically."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for ext in formats:
        path = surface_file(folder, shot, frame, ext)
        if ext == "obj" and len(surface.vertices) == 0:
            data = b"# no fluid in this frame\n"  # trimesh would write bare `v` and `f` lines
        else:
            data = surface.mesh.export(file_type=ext)
        atomic_write_bytes(path, data if isinstance(data, bytes) else data.encode())
        written.append(path)
    return written
