"""The render's view camera as a UsdGeom.Camera, so a DCC frames the shot as tallow's preview does.

Same placement (render.camera.view_camera: position/look_at or a preset framing the domain), same
vertical field of view and aspect (the render's resolution), same near/far. USD gives focal length
and apertures in tenths of a scene unit: at 1 m per unit, 0.5 is a 50 mm lens; only their ratio
sets the field of view, tan(fov/2) = aperture / (2 focal length).
"""

from __future__ import annotations

import math

import numpy as np
from pxr import Gf, Usd, UsdGeom

from ..camera import view_camera

FOCAL_LENGTH = 0.5  # tenths of a metre: a 50 mm lens; the aperture follows from the fov


def clipping_range(proj: np.ndarray) -> tuple[float, float]:
    """near, far of a GL perspective matrix (camera.perspective)."""
    a, b = proj[2, 2], proj[2, 3]
    return float(b / (a - 1.0)), float(b / (a + 1.0))


def author_camera(stage: Usd.Stage, path: str, shot) -> UsdGeom.Camera:
    spec = shot.spec.render
    domain = (np.array(shot.spec.domain.min), np.array(shot.spec.domain.max))
    cam = view_camera(spec.camera, spec.resolution, domain)
    width, height = spec.resolution
    usd_cam = UsdGeom.Camera.Define(stage, path)
    usd_cam.GetPrim().SetDocumentation(
        f"tallow's render camera: vertical fov {spec.camera.fov_deg} deg, {width}x{height} px, Y up, looks down -Z"
    )
    # USD matrices act on row vectors: the transpose of the camera-to-world matrix
    usd_cam.AddTransformOp().Set(Gf.Matrix4d(np.linalg.inv(cam.view).T.tolist()))
    usd_cam.CreateProjectionAttr(UsdGeom.Tokens.perspective)
    vertical = 2.0 * FOCAL_LENGTH * math.tan(math.radians(spec.camera.fov_deg) / 2)
    usd_cam.CreateFocalLengthAttr(FOCAL_LENGTH)
    usd_cam.CreateVerticalApertureAttr(vertical)
    usd_cam.CreateHorizontalApertureAttr(vertical * width / height)
    usd_cam.CreateClippingRangeAttr(Gf.Vec2f(*clipping_range(cam.proj)))
    usd_cam.GetPrim().SetCustomDataByKey("tallow:resolution", Gf.Vec2i(width, height))
    return usd_cam
