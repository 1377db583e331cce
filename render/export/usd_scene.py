"""The stage skeleton every tallow USD file shares: /World, its metrics and its provenance.

    /World            Xform, default prim, kind component
      /fluid          Scope: one UsdGeom.Points per fluid object (value clips anchor here)
      /colliders      Scope: one UsdGeom.Mesh per shot collider
      /controls       Scope: one UsdGeom.BasisCurves per flow-control curve of the cache manifest
                      (linear; wrap periodic when closed; tallow:kind, tallow:influence|inner|outer
                      in m); static; absent when the run had no controls (usd_controls)
      /volume         Scope: one UsdVol.Volume for the shot's fluid, OpenVDBAsset fields density,
                      temperature, vel whose filePath (../vdb/<shot>.<frame>.vdb) is time-sampled
                      (usd_volume); absent when the VDB stage or [export.usd].volume is off
      /surface        Scope: one UsdGeom.Mesh, the wax surface per frame (normals, primvars:temperature)
      /camera         UsdGeom.Camera: the render's view camera
      /lights         Scope: key (DistantLight), render/<light> and heat_sources/<source> (SphereLight)
      /looks/wax      UsdShade.Material (UsdPreviewSurface), bound to the points and the surface

Metrics follow the cache: metersPerUnit 1 (SI metres), upAxis Y, timeCodesPerSecond and
framesPerSecond = the cache's fps, time code = frame number (1001 ...).
"""

from __future__ import annotations

from pxr import Kind, Sdf, Tf, Usd, UsdGeom

from pipeline.cache import Manifest

WORLD = "/World"
FLUID = "/World/fluid"
COLLIDERS = "/World/colliders"
CONTROLS = "/World/controls"
VOLUME = "/World/volume"
SURFACE = "/World/surface"
CAMERA = "/World/camera"
LIGHTS = "/World/lights"
LOOKS = "/World/looks"


def prim_name(name: str) -> str:
    """A valid USD prim name for a shot/object name (which may hold '-' or '.')."""
    return Tf.MakeValidIdentifier(name)


def define_skeleton(stage: Usd.Stage) -> None:
    world = UsdGeom.Xform.Define(stage, WORLD).GetPrim()
    Usd.ModelAPI(world).SetKind(Kind.Tokens.component)
    stage.SetDefaultPrim(world)
    UsdGeom.Scope.Define(stage, FLUID)


def set_metrics(stage: Usd.Stage, fps: float, start: int, end: int) -> None:
    """Stage metrics DCCs read on open. StitchClips writes none of these but the time range."""
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.LinearUnits.meters)
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(start)
    stage.SetEndTimeCode(end)
    stage.SetDefaultPrim(stage.GetPrimAtPath(WORLD))


def set_provenance(layer: Sdf.Layer, manifest: Manifest, layout: str, frames: tuple[int, int]) -> None:
    layer.documentation = (
        f"tallow particle export of shot {manifest.shot_name}, frames {frames[0]}-{frames[1]} ({layout} layout). "
        "Units: m, kg, s, K (metersPerUnit 1, Y up). Fluid points per object under /World/fluid "
        "(widths = 2 x radius, velocities in m/s, ids stable across frames); collider meshes under "
        "/World/colliders; flow-control curves (BasisCurves, tallow:kind path|contour, ranges "
        "tallow:influence/inner/outer in m) under /World/controls when the run had any; the VDB frames "
        "(UsdVol.Volume) under /World/volume, the wax surface mesh under /World/surface, the render camera "
        "/World/camera, lights under /World/lights and the wax material /World/looks/wax when the shot has them."
    )
    layer.customLayerData = {
        "tallow": {
            "shot": manifest.shot_name,
            "shot_hash": manifest.shot_hash,
            "code_version": manifest.code_version,
            "cache_schema_version": manifest.schema_version,
            "layout": layout,
            "fps": manifest.fps,
            "first_frame": int(frames[0]),
            "last_frame": int(frames[1]),
        }
    }  # no lists: crate cannot pack them
