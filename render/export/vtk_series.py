"""Cache -> a VTK time series for ParaView and pyvista: one .vtp per frame and a .pvd that lists them.

    vtk/<shot>.pvd                      the series (ParaView's Collection file): per frame its simulated
                                        time (s) and its parts, named: 0 particles, 1 surface, 2... colliders
    vtk/<shot>.<frame:04d>.vtp          the frame's particles: points = `position` (m, float32, Y up),
                                        one vertex cell each, every other cache attribute as point data
                                        under its cache name and dtype (bit for bit), boundary particles
                                        (phase 2) included unless [export.vtk].boundary = false
    vtk/<shot>.surface.<frame:04d>.vtp  the wax surface (the USD stage's mesh), point data `temperature` (K)
                                        and `Normals`
    vtk/<shot>.collider.<name>.vtp      each collider's mesh, rebuilt from the shot, static

Each point-data array carries its unit in the VTK information key `vtkDataArray.UNITS_LABEL`, and each
particle file's field data holds `units` (strings "name=unit", one per array), `frame`, `time` (s),
`fps`, `shot` and `shot_hash`. The .vtp files are VTK's own XML PolyData writer's (appended raw
binary, compressed), the .pvd a small XML index beside them (VTK writes none).

Re-runs and damage: every frame of the range is checked before anything is written (a missing or
damaged one is bad input naming it); the files are written into a scratch folder under vtk/ and moved
into place once all are written, the .pvd last, so a failed export leaves the previous one as it was.
A scratch folder that a killed export left is removed by the next export into that folder.
"""

from __future__ import annotations

import logging
import os
import re
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonCore import VTK_ID_TYPE, vtkDataArray, vtkPoints, vtkStringArray
from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

from pipeline.cache import CacheReader, Frame
from pipeline.errors import RunFailure
from pipeline.shot import LoadedShot
from pipeline.shot.export import VtkSpec

from .fluid import fluid_selection, frames_to_export, open_cache_of
from .scratch import belongs_to_a_live_export, make_scratch, scratch_pattern
from .splat import splat
from .surface import extract_surface, rest_density
from .usd_colliders import collider_mesh
from .usd_scene import prim_name

log = logging.getLogger("tallow")

STAGE = "vtk"
SCRATCH_PREFIX = ".tallow-vtk-"
SCRATCH_NAME = scratch_pattern(SCRATCH_PREFIX)


@dataclass(frozen=True)
class SurfacePlan:
    """The wax surface as the USD stage makes it: the VDB voxel size, its iso level and smoothing."""

    voxel_size: float  # m
    iso: float  # fraction of the rest density
    smoothing: int  # Taubin passes


def series_path(out_dir: Path, shot: str) -> Path:
    return out_dir / f"{shot}.pvd"


def particles_path(out_dir: Path, shot: str, frame: int) -> Path:
    return out_dir / f"{shot}.{frame:04d}.vtp"


def surface_path(out_dir: Path, shot: str, frame: int) -> Path:
    return out_dir / f"{shot}.surface.{frame:04d}.vtp"


def collider_path(out_dir: Path, shot: str, name: str) -> Path:
    return out_dir / f"{shot}.collider.{prim_name(name)}.vtp"


def frame_time(frame: Frame) -> float:
    """The frame's simulated time in s: its metadata's, else (frame - frame_start) / fps."""
    m = frame.manifest
    t = frame.meta.get("time")
    return float(t) if isinstance(t, int | float) else (frame.frame - m.frame_start) / m.fps


# ---------------------------------------------------------------- VTK data
def _array(values: np.ndarray, name: str, unit: str | None, keep: list) -> vtkDataArray:
    values = np.ascontiguousarray(values)
    keep.append(values)  # the VTK array points at this memory until the file is written
    array = numpy_to_vtk(values, deep=False)
    array.SetName(name)
    if unit is not None:
        array.GetInformation().Set(vtkDataArray.UNITS_LABEL(), unit)
    return array


def _strings(name: str, values: list[str]) -> vtkStringArray:
    array = vtkStringArray()
    array.SetName(name)
    for v in values:
        array.InsertNextValue(v)
    return array


def _points(positions: np.ndarray, keep: list) -> vtkPoints:
    points = vtkPoints()
    points.SetData(_array(np.asarray(positions, dtype=np.float32), "Points", "m", keep))
    return points


def _vertex_cells(n: int) -> vtkCellArray:
    cells = vtkCellArray()
    offsets = numpy_to_vtk(np.arange(n + 1, dtype=np.int64), deep=True, array_type=VTK_ID_TYPE)
    connectivity = numpy_to_vtk(np.arange(n, dtype=np.int64), deep=True, array_type=VTK_ID_TYPE)
    cells.SetData(offsets, connectivity)
    return cells


def _triangles(faces: np.ndarray) -> vtkCellArray:
    cells = vtkCellArray()
    offsets = numpy_to_vtk(np.arange(0, 3 * len(faces) + 1, 3, dtype=np.int64), deep=True, array_type=VTK_ID_TYPE)
    connectivity = numpy_to_vtk(np.ascontiguousarray(faces, dtype=np.int64).ravel(), deep=True, array_type=VTK_ID_TYPE)
    cells.SetData(offsets, connectivity)
    return cells


def particles_polydata(frame: Frame, boundary: bool = True) -> tuple[vtkPolyData, int, list]:
    """The frame's particles as PolyData (points, vertex cells, every attribute as point data);
    returns it, its point count and the numpy arrays it points at (keep them until it is written)."""
    m = frame.manifest
    sel = slice(None) if boundary else fluid_selection(frame)
    keep: list = []
    data = vtkPolyData()
    position = frame["position"][sel]
    data.SetPoints(_points(position, keep))
    data.SetVerts(_vertex_cells(len(position)))
    point_data = data.GetPointData()
    units = []
    for attr in m.attributes:
        units.append(f"{attr.name}={attr.unit}")
        if attr.name == "position":
            continue  # the points themselves
        point_data.AddArray(_array(frame[attr.name][sel], attr.name, attr.unit, keep))
    if "temperature" in frame:
        point_data.SetActiveScalars("temperature")
    field = data.GetFieldData()
    field.AddArray(_strings("units", units))
    field.AddArray(_strings("shot", [m.shot_name]))
    field.AddArray(_strings("shot_hash", [m.shot_hash]))
    field.AddArray(_array(np.array([frame.frame], dtype=np.int64), "frame", None, keep))
    field.AddArray(_array(np.array([frame_time(frame)], dtype=np.float64), "time", "s", keep))
    field.AddArray(_array(np.array([m.fps], dtype=np.float64), "fps", "1/s", keep))
    return data, len(position), keep


def mesh_polydata(vertices: np.ndarray, faces: np.ndarray, point_arrays: dict[str, tuple[np.ndarray, str]]):
    """A triangle mesh as PolyData with point data {name: (values, unit)}; returns it and its arrays."""
    keep: list = []
    data = vtkPolyData()
    data.SetPoints(_points(vertices, keep))
    data.SetPolys(_triangles(faces))
    for name, (values, unit) in point_arrays.items():
        data.GetPointData().AddArray(_array(values, name, unit, keep))
    return data, keep


def write_polydata(data: vtkPolyData, path: Path, compression: str = "zlib", final: Path | None = None) -> None:
    """VTK's XML PolyData writer: appended raw binary, 64-bit headers, `compression`. `final`: where the
    file goes once written (named in the error)."""
    writer = vtkXMLPolyDataWriter()
    writer.SetInputData(data)
    writer.SetFileName(str(path))
    writer.SetDataModeToAppended()
    writer.EncodeAppendedDataOff()
    writer.SetHeaderTypeToUInt64()
    {
        "zlib": writer.SetCompressorTypeToZLib,
        "lz4": writer.SetCompressorTypeToLZ4,
        "none": writer.SetCompressorTypeToNone,
    }[compression]()
    if writer.Write() != 1 or writer.GetErrorCode() != 0:
        raise RunFailure(
            f"{final or path}: VTK's writer failed (error code {writer.GetErrorCode()}: a full disk or a file-size "
            "limit?); nothing was moved into place, the previous export is as it was"
        )


def pvd_text(entries: list[tuple[float, int, str, str]]) -> str:
    """The Collection file: (time s, part, name, file relative to the .pvd) per dataset."""
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="1.0" byte_order="LittleEndian" header_type="UInt64">',
        "  <Collection>",
    ]
    for t, part, name, file in entries:
        lines.append(
            f'    <DataSet timestep="{float(t)!r}" part="{part}" name={quoteattr(name)} file={quoteattr(file)}/>'
        )
    lines += ["  </Collection>", "</VTKFile>", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------- scratch folders
def remove_stale_scratch(out_dir: Path) -> list[Path]:
    """Remove the scratch folders of exports that were killed (their process on this host is gone)."""
    removed = []
    if not out_dir.is_dir():
        return removed
    for p in sorted(out_dir.iterdir()):
        m = SCRATCH_NAME.match(p.name)
        if not (m and p.is_dir()):
            continue
        if belongs_to_a_live_export(m):
            continue  # a running export's (here or on another host)
        shutil.rmtree(p, ignore_errors=True)
        log.info("vtk: removed %s, left by an export that was killed", p)
        removed.append(p)
    return removed


def _stale_outputs(out_dir: Path, shot: str, keep: set[str]) -> list[Path]:
    """This shot's .vtp files of an earlier export that the new series does not list."""
    pattern = re.compile(rf"^{re.escape(shot)}\.(\d{{4,}}|surface\.\d{{4,}}|collider\.[^/]+)\.vtp$")
    return [p for p in out_dir.iterdir() if pattern.match(p.name) and p.name not in keep and p.is_file()]


# ---------------------------------------------------------------- the export
def export_vtk(
    reader: CacheReader,
    out_dir: Path,
    spec: VtkSpec | None = None,
    frame_range: tuple[int, int] | None = None,
    shot: LoadedShot | None = None,
    surface: SurfacePlan | None = None,
    progress=None,
) -> dict:
    """Write the series (the colliders given the shot, the surface given `surface`); returns the figures."""
    t0 = time.perf_counter()
    spec = spec or VtkSpec()
    m = reader.manifest
    frames = frames_to_export(reader, frame_range)  # every frame checked before anything is written
    out_dir.mkdir(parents=True, exist_ok=True)
    remove_stale_scratch(out_dir)
    scratch = make_scratch(out_dir, SCRATCH_PREFIX)
    entries: list[tuple[float, int, str, str]] = []
    names: list[str] = []
    particles, frame_s = 0, []
    try:
        colliders = []
        if shot is not None and spec.colliders:
            for i, collider in enumerate(shot.spec.colliders):
                mesh = collider_mesh(collider.shape, shot.assets.get(f"colliders[{i}].shape.path"))
                data, _keep = mesh_polydata(np.asarray(mesh.vertices), np.asarray(mesh.faces), {})
                path = collider_path(out_dir, m.shot_name, collider.name)
                write_polydata(data, scratch / path.name, spec.compression, path)
                colliders.append((collider.name, path.name))
                names.append(path.name)
        for done, f in enumerate(frames, 1):
            ts = time.perf_counter()
            with reader.frame(f) as fr:
                t = frame_time(fr)
                data, count, _keep = particles_polydata(fr, spec.boundary)
                path = particles_path(out_dir, m.shot_name, f)
                write_polydata(data, scratch / path.name, spec.compression, path)
                particles += count
                entries.append((t, 0, "particles", path.name))
                names.append(path.name)
                if surface is not None and spec.surface:
                    path = surface_path(out_dir, m.shot_name, f)
                    write_polydata(_surface_polydata(fr, surface)[0], scratch / path.name, spec.compression, path)
                    entries.append((t, 1, "surface", path.name))
                    names.append(path.name)
            for k, (name, file) in enumerate(colliders):
                entries.append((t, 2 + k, f"collider {name}", file))
            frame_s.append(time.perf_counter() - ts)
            if progress is not None:
                progress(STAGE, done, len(frames), f"frame {f}")
        nbytes = {n: (scratch / n).stat().st_size for n in names}
        for n in names:  # all written: into place (each rename atomic), the series last
            os.replace(scratch / n, out_dir / n)
        series = series_path(out_dir, m.shot_name)
        (scratch / series.name).write_text(pvd_text(entries))
        os.replace(scratch / series.name, series)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    for p in _stale_outputs(out_dir, m.shot_name, set(names)):
        p.unlink(missing_ok=True)
    particle_files = [particles_path(out_dir, m.shot_name, f).name for f in frames]
    surface_files = [surface_path(out_dir, m.shot_name, f).name for f in frames if surface is not None and spec.surface]
    wall = time.perf_counter() - t0
    return {
        "series": str(series),
        "frames": len(frames),
        "particles": particles,
        "colliders": len(colliders),
        "surface": bool(surface_files),
        "s_per_frame": round(sum(frame_s) / len(frame_s), 4),
        "particle_bytes_per_frame": round(sum(nbytes[n] for n in particle_files) / len(frames)),
        "surface_bytes_per_frame": round(sum(nbytes[n] for n in surface_files) / len(frames)) if surface_files else 0,
        "mb": round((sum(nbytes.values()) + series.stat().st_size) / 2**20, 3),
        "wall_s": round(wall, 3),
    }


def _surface_polydata(frame: Frame, plan: SurfacePlan):
    sel = fluid_selection(frame)
    pos, mass, radius = frame["position"][sel], frame["mass"][sel], frame["radius"][sel]
    block = splat(pos, mass, frame["h"][sel], plan.voxel_size)
    level = plan.iso * rest_density(mass, radius) if len(mass) else 0.0
    mesh = extract_surface(block, level, plan.smoothing, pos, frame["temperature"][sel])
    arrays = {
        "temperature": (mesh.temperature.astype(np.float32), "K"),
        "Normals": (mesh.normals.astype(np.float32), "1"),
    }
    data, keep = mesh_polydata(mesh.vertices, mesh.faces, arrays)
    data.GetPointData().SetNormals(data.GetPointData().GetArray("Normals"))
    return data, keep


def surface_plan(shot: LoadedShot) -> SurfacePlan:
    """The USD stage's surface settings and the VDB stage's voxel size, so the three surfaces agree."""
    from .vdb_volume import default_voxel_size

    usd = shot.spec.export.usd
    return SurfacePlan(default_voxel_size(shot), usd.surface_iso, usd.surface_smoothing)


def vtk_stage(shot: LoadedShot, dirs, options) -> dict:
    """The `vtk` stage: the run's cache -> dirs.vtk, frames options.frames."""
    reader = open_cache_of(shot.name, dirs.cache)
    spec = shot.spec.export.vtk
    return export_vtk(
        reader,
        dirs.vtk,
        spec,
        options.frames,
        shot=shot,
        surface=surface_plan(shot) if spec.surface else None,
        progress=options.progress,
    )
