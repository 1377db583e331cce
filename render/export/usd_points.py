"""Cache -> USD: one UsdGeom.Points per fluid object, time-sampled by frame (and the static
collider meshes and flow-control curves, usd_colliders and usd_controls).

Per sample: points (m), velocities (m/s), widths (= 2 x radius, vertex), ids (int64, stable),
primvars:id (the same ids as int32: DCCs such as Blender drop the ids attribute but import int
primvars as point attributes), extent (including the widths) and the shot's vertex primvars.
The particle count may change from frame to frame (splitting, evaporation); each sample carries
its own arrays and ids.

Two layouts, one entry point `usd/<shot>.usdc`:
  single  every sample in that one file (short shots; the whole layer is held in memory)
  clips   one `usd/clips/<shot>.<frame>.usdc` per frame, stitched with value clips
          (UsdUtils.StitchClips: entry + `<shot>.topology.usdc` + `<shot>.manifest.usdc`)
`auto` picks single while the estimated size stays under [export.usd].single_max_mb.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
from pxr import Sdf, Usd, UsdGeom, UsdUtils, Vt

from pipeline.cache import CacheReader, Frame, WriteFailed
from pipeline.errors import RunFailure
from pipeline.shot import LoadedShot, ShotError, ShotProblem
from pipeline.shot.export import UsdSpec

from ..controls import ControlCurve, control_curves
from .fluid import FluidObject, fluid_objects, fluid_selection, frames_to_export, open_cache_of
from .usd_colliders import author_colliders
from .usd_controls import author_controls
from .usd_primvars import PrimvarError, PrimvarPlan, plan_primvars
from .usd_scene import COLLIDERS, CONTROLS, FLUID, define_skeleton, prim_name, set_metrics, set_provenance
from .usd_shot import FieldFigures, FieldPlan, author_fields, author_view
from .vdb_volume import default_voxel_size

STAGE = "usd"
BYTES_PER_POINT = 12 + 12 + 4 + 8 + 4  # points, velocities, widths, ids, primvars:id before primvars
ID_PRIMVAR = "id"
INT32_MAX = np.iinfo(np.int32).max


class PointsWriter:
    """One fluid object's UsdGeom.Points: defined once, then one sample per frame."""

    def __init__(self, stage: Usd.Stage, obj: FluidObject, plans: list[PrimvarPlan]):
        self.obj = obj
        self.points = UsdGeom.Points.Define(stage, f"{FLUID}/{prim_name(obj.name)}")
        prim = self.points.GetPrim()
        prim.SetDocumentation(f"tallow fluid object {obj.name!r} (material {obj.material or 'unknown'})")
        self.points.CreatePointsAttr()
        self.points.CreateVelocitiesAttr().SetDocumentation("velocity in m/s")
        self.points.CreateWidthsAttr().SetDocumentation("particle diameter in m (2 x radius)")
        self.points.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
        self.points.CreateIdsAttr().SetDocumentation("stable particle id; split particles get new ids")
        self.points.CreateExtentAttr()
        api = UsdGeom.PrimvarsAPI(prim)
        self.id_primvar = api.CreatePrimvar(ID_PRIMVAR, Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.vertex)
        self.id_primvar.GetAttr().SetDocumentation("the stable particle ids as int32, for DCCs that drop `ids`")
        self.primvars = []
        for plan in plans:
            primvar = api.CreatePrimvar(plan.name, plan.type_name, UsdGeom.Tokens.vertex)
            primvar.GetAttr().SetDocumentation(plan.doc)
            primvar.GetAttr().SetCustomDataByKey("tallow:unit", plan.unit)
            self.primvars.append((primvar, plan))

    def write(self, t: float, frame: Frame) -> int:
        """Author this object's sample at time code `t`; returns its point count."""
        sel = fluid_selection(frame, self.obj)

        def pick(name: str) -> np.ndarray:
            return frame[name][sel]

        points = Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(pick("position"), dtype=np.float32))
        widths = Vt.FloatArray.FromNumpy(2.0 * np.ascontiguousarray(pick("radius"), dtype=np.float32))
        g = self.points
        g.GetPointsAttr().Set(points, t)
        g.GetWidthsAttr().Set(widths, t)
        g.GetVelocitiesAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(pick("velocity"), dtype=np.float32)), t)
        ids = np.ascontiguousarray(pick("id"), dtype=np.int64)
        if len(ids) and int(ids.max()) > INT32_MAX:
            raise RunFailure(f"frame {int(t)}: particle id {int(ids.max())} does not fit primvars:id (int32)")
        g.GetIdsAttr().Set(Vt.Int64Array.FromNumpy(ids), t)
        self.id_primvar.Set(Vt.IntArray.FromNumpy(ids.astype(np.int32)), t)
        extent = UsdGeom.Points.ComputeExtent(points, widths) if len(points) else Vt.Vec3fArray(2)
        g.GetExtentAttr().Set(extent, t)
        for primvar, plan in self.primvars:
            primvar.Set(plan.to_vt(pick(plan.source)), t)
        return len(points)


def choose_layout(spec: UsdSpec, reader: CacheReader, frames: list[int], plans: list[PrimvarPlan]) -> str:
    if spec.layout != "auto":
        return spec.layout
    return "single" if estimated_mb(reader, frames, plans) <= spec.single_max_mb else "clips"


def estimated_mb(reader: CacheReader, frames: list[int], plans: list[PrimvarPlan]) -> float:
    """Size of the points data: the larger of the first and last frame's count, times the frames."""
    per_point = BYTES_PER_POINT + sum(12 if "3" in str(p.type_name) else 4 for p in plans)
    counts = []
    for f in {frames[0], frames[-1]}:
        with reader.frame(f) as fr:
            counts.append(fr.count)
    return max(counts) * len(frames) * per_point / 2**20


def entry_path(out_dir: Path, shot_name: str) -> Path:
    return out_dir / f"{shot_name}.usdc"


def _clear_outputs(out_dir: Path, shot_name: str) -> None:
    """Remove a previous export of this shot, so a stale entry never points at missing clips."""
    for name in (f"{shot_name}.usdc", f"{shot_name}.topology.usdc", f"{shot_name}.manifest.usdc"):
        (out_dir / name).unlink(missing_ok=True)
    clips = out_dir / "clips"
    if clips.is_dir():
        for p in clips.glob(f"{shot_name}.*.usdc"):
            p.unlink()
    surface = out_dir / "surface"
    if surface.is_dir():
        for p in [*surface.glob(f"{shot_name}.*.obj"), *surface.glob(f"{shot_name}.*.ply")]:
            p.unlink()


def _export_layer(layer: Sdf.Layer, path: Path) -> None:
    """Write an in-memory layer so that readers see the old file or the whole new one."""
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        try:
            if not layer.Export(str(tmp)):
                raise OSError(f"USD could not write {tmp}")
            os.replace(tmp, path)
        except Exception as exc:  # a full or read-only disk: USD's own error (Tf) or the rename's
            raise WriteFailed(path, exc) from None
    finally:
        tmp.unlink(missing_ok=True)


def _write_frames(writers: list[PointsWriter], reader: CacheReader, frames: list[int], progress) -> int:
    total = 0
    for done, f in enumerate(frames, 1):
        with reader.frame(f) as frame:
            total += sum(w.write(float(f), frame) for w in writers)
        if progress is not None:
            progress(STAGE, done, len(frames), f"frame {f}")
    return total


def export_usd(
    reader: CacheReader,
    out_dir: Path,
    spec: UsdSpec,
    frame_range: tuple[int, int] | None = None,
    shot: LoadedShot | None = None,
    progress=None,
    fields: FieldPlan | None = None,
) -> dict:
    """Export the cache's fluid objects and control curves (and, given the shot, its colliders,
    camera, lights and material; given `fields`, the volume and the surface); returns the figures."""
    t0 = time.perf_counter()
    m = reader.manifest
    curves = control_curves(m.controls)  # a malformed entry stops the export before it writes
    frames = frames_to_export(reader, frame_range)
    plans = [p for p in plan_primvars(spec.primvars, m) if p.name != ID_PRIMVAR]  # written always, as int32
    objects = fluid_objects(reader)
    layout = choose_layout(spec, reader, frames, plans)
    out_dir.mkdir(parents=True, exist_ok=True)
    _clear_outputs(out_dir, m.shot_name)
    entry = entry_path(out_dir, m.shot_name)
    span = (frames[0], frames[-1])
    extra = _Extras(shot, fields, frames)
    if layout == "single":
        points = _export_single(reader, entry, frames, objects, plans, span, extra, curves, progress)
    else:
        points = _export_clips(reader, entry, frames, objects, plans, span, extra, curves, progress)
    wall = time.perf_counter() - t0
    files = [entry, *out_dir.glob(f"{m.shot_name}.*.usdc"), *(out_dir / "clips").glob(f"{m.shot_name}.*.usdc")]
    files += extra.figures.files
    return {
        **extra.figures.as_dict(),
        "layout": layout,
        "entry": str(entry),
        "frames": len(frames),
        "objects": len(objects),
        "points": points,
        "controls": len(curves),
        "points_per_s": round(points / wall) if wall > 0 else None,
        "mb": round(sum(p.stat().st_size for p in set(files) if p.exists()) / 2**20, 3),
    }


class _Extras:
    """The entry layer's prims beyond the points: the shot's colliders and view, the fields."""

    def __init__(self, shot: LoadedShot | None, fields: FieldPlan | None, frames: list[int]):
        self.shot, self.fields, self.frames = shot, fields, frames
        self.figures = FieldFigures()


def _finish_root(
    stage: Usd.Stage,
    reader: CacheReader,
    layout: str,
    span: tuple[int, int],
    extra: _Extras,
    curves: list[ControlCurve],
    usd_dir: Path,
    progress,
) -> None:
    """Metrics, provenance, collider meshes, control curves, the volume and surface, camera, lights
    and material on the entry layer (the stitched one included), so the per-frame clips carry the
    points only."""
    m, shot = reader.manifest, extra.shot
    set_metrics(stage, m.fps, *span)
    set_provenance(stage.GetRootLayer(), m, layout, span)
    if shot is not None and shot.spec.export.usd.colliders and shot.spec.colliders:
        UsdGeom.Scope.Define(stage, COLLIDERS)
        author_colliders(stage, COLLIDERS, shot)
    author_controls(stage, CONTROLS, curves)
    if extra.fields is not None and extra.fields.wanted:
        extra.figures = author_fields(stage, reader, extra.frames, extra.fields, usd_dir, progress)
    if shot is not None and shot.spec.export.usd.scene:
        author_view(stage, shot)


def _export_single(reader, entry, frames, objects, plans, span, extra, curves, progress) -> int:
    stage = Usd.Stage.CreateInMemory()
    define_skeleton(stage)
    writers = [PointsWriter(stage, obj, plans) for obj in objects]
    points = _write_frames(writers, reader, frames, progress)
    _finish_root(stage, reader, "single", span, extra, curves, entry.parent, progress)
    _export_layer(stage.GetRootLayer(), entry)
    return points


def _export_clips(reader, entry, frames, objects, plans, span, extra, curves, progress) -> int:
    m = reader.manifest
    clip_dir = entry.parent / "clips"
    clip_dir.mkdir(exist_ok=True)
    clip_files: list[str] = []
    points = 0
    for done, f in enumerate(frames, 1):
        stage = Usd.Stage.CreateInMemory()
        define_skeleton(stage)
        set_metrics(stage, m.fps, f, f)  # StitchClips reads each clip's time range from these
        writers = [PointsWriter(stage, obj, plans) for obj in objects]
        with reader.frame(f) as frame:
            points += sum(w.write(float(f), frame) for w in writers)
        path = clip_dir / f"{m.shot_name}.{f:04d}.usdc"
        _export_layer(stage.GetRootLayer(), path)
        clip_files.append(str(path))
        if progress is not None:
            progress(STAGE, done, len(frames), f"frame {f}")
    root = _fresh_layer(entry)
    if not UsdUtils.StitchClips(root, clip_files, Sdf.Path(FLUID), float(span[0]), float(span[1])):
        raise RuntimeError(f"UsdUtils.StitchClips failed for {entry}")
    stage = Usd.Stage.Open(root)
    _finish_root(stage, reader, "clips", span, extra, curves, entry.parent, progress)
    root.Save()
    return points


def _fresh_layer(path: Path) -> Sdf.Layer:
    """A new empty layer at `path`; reuses (and clears) one this process still holds open."""
    layer = Sdf.Layer.Find(str(path))
    if layer is not None:
        layer.Clear()
        return layer
    return Sdf.Layer.CreateNew(str(path))


def usd_stage(shot: LoadedShot, dirs, options) -> dict:
    """The `usd` stage: the run's cache -> dirs.usd, frames options.frames."""
    reader = open_cache_of(shot.name, dirs.cache)
    try:
        return export_usd(
            reader, dirs.usd, shot.spec.export.usd, options.frames, shot, options.progress, field_plan(shot, dirs)
        )
    except PrimvarError as exc:  # the shot asks for a primvar this cache cannot give: bad input
        raise ShotError([ShotProblem(shot.path, "export.usd.primvars", str(exc).split(": ", 1)[-1])]) from None


def field_plan(shot: LoadedShot, dirs) -> FieldPlan:
    """The volume and surface the shot asks for. The volume names the VDB stage's files by the paths
    that stage writes (vdb_volume.frame_path), whether or not it has run yet."""
    usd, vdb = shot.spec.export.usd, shot.spec.export.vdb
    return FieldPlan(
        voxel_size=default_voxel_size(shot),
        volume_grids=tuple(vdb.grids) if (usd.volume and vdb.enabled) else (),
        vdb_dir=dirs.vdb,
        surface=usd.surface,
        surface_iso=usd.surface_iso,
        surface_smoothing=usd.surface_smoothing,
        surface_files=tuple(usd.surface_files),
        color=tuple(shot.spec.render.shading.solid_color),
    )
