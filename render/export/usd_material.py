"""The wax as a UsdPreviewSurface material, bound to the fluid points and the surface mesh.

Colour, index of refraction and gloss come from the shot's [render.shading]: the solid wax colour
as diffuse, `ior`, and a roughness from the Phong exponent (the Blinn-Phong to microfacet match
roughness = sqrt(2 / (shininess + 2))).
"""

from __future__ import annotations

import math

from pxr import Gf, Sdf, Usd, UsdShade


def author_material(stage: Usd.Stage, path: str, shot) -> UsdShade.Material:
    shading = shot.spec.render.shading
    material = UsdShade.Material.Define(stage, path)
    material.GetPrim().SetDocumentation("tallow wax: the render's solid colour, ior and gloss ([render.shading])")
    shader = UsdShade.Shader.Define(stage, f"{path}/preview")
    shader.CreateIdAttr("UsdPreviewSurface")
    shader.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set(Gf.Vec3f(*shading.solid_color))
    shader.CreateInput("ior", Sdf.ValueTypeNames.Float).Set(float(shading.ior))
    shader.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(math.sqrt(2.0 / (shading.shininess + 2.0)))
    shader.CreateInput("opacity", Sdf.ValueTypeNames.Float).Set(1.0)
    material.CreateSurfaceOutput().ConnectToSource(shader.ConnectableAPI(), "surface")
    return material


def bind(prim: Usd.Prim, material: UsdShade.Material) -> None:
    UsdShade.MaterialBindingAPI.Apply(prim).Bind(material)
