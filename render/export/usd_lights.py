"""The render's lights as UsdLux lights: the key light as a DistantLight (`<parent>/key`), each
[[render.lights]] entry (`<parent>/render/<name>`) and each heat source, a flame,
(`<parent>/heat_sources/<name>`) as a SphereLight; the two lists may share names.

Intensities are the render's own numbers (key: irradiance scale; local lights: radiant intensity,
the irradiance at 1 m), written as the lights' `intensity` with the colour apart; customData
`tallow:intensity_meaning` says which. A heat source's sphere has the source's radius and carries
its power (W) as `tallow:power_w`; render lights are points.
"""

from __future__ import annotations

import numpy as np
from pxr import Gf, Usd, UsdGeom, UsdLux

from ..camera import look_at
from ..lights import scene_lights
from .usd_scene import prim_name


def _color_and_intensity(radiance: np.ndarray) -> tuple[Gf.Vec3f, float]:
    """Split colour x intensity back into a colour with max 1 and the intensity."""
    peak = float(np.max(radiance))
    color = radiance / peak if peak > 0 else np.ones(3)
    return Gf.Vec3f(*map(float, color)), peak


def author_lights(stage: Usd.Stage, parent: str, shot) -> list[str]:
    """Define the shot's lights under `parent`; returns the prim paths."""
    rig = scene_lights(shot.spec.render, shot.spec.heat_sources)
    paths = []
    key = UsdLux.DistantLight.Define(stage, f"{parent}/key")
    # a DistantLight shines down its -Z axis: the inverse of a view matrix looking along the direction
    to_world = np.linalg.inv(look_at((0.0, 0.0, 0.0), rig.key.direction))
    UsdGeom.Xformable(key).AddTransformOp().Set(Gf.Matrix4d(to_world.T.tolist()))
    color, intensity = _color_and_intensity(rig.key.radiance)
    key.CreateColorAttr(color)
    key.CreateIntensityAttr(intensity)
    key.GetPrim().SetCustomDataByKey("tallow:intensity_meaning", "irradiance scale of the key light")
    paths.append(str(key.GetPath()))
    n_render = len(shot.spec.render.lights)
    for i, light in enumerate(rig.points):
        # scene_lights lists the render lights first, then one light per heat source
        source = shot.spec.heat_sources[i - n_render] if i >= n_render else None
        group = "heat_sources" if source is not None else "render"
        UsdGeom.Scope.Define(stage, f"{parent}/{group}")
        sphere = UsdLux.SphereLight.Define(stage, f"{parent}/{group}/{prim_name(light.name)}")
        UsdGeom.Xformable(sphere).AddTranslateOp().Set(Gf.Vec3d(*map(float, light.position)))
        color, intensity = _color_and_intensity(light.intensity)
        sphere.CreateColorAttr(color)
        sphere.CreateIntensityAttr(intensity)
        if source is not None:
            sphere.CreateRadiusAttr(float(source.radius))
            sphere.GetPrim().SetCustomDataByKey("tallow:power_w", float(source.power_w))
            sphere.GetPrim().SetDocumentation(f"heat source {light.name!r} (a flame), radius {source.radius} m")
        else:
            sphere.CreateRadiusAttr(0.0)
            sphere.CreateTreatAsPointAttr(True)
            sphere.GetPrim().SetDocumentation(f"render light {light.name!r}")
        sphere.GetPrim().SetCustomDataByKey("tallow:intensity_meaning", "radiant intensity: irradiance at 1 m")
        paths.append(str(sphere.GetPath()))
    return paths
