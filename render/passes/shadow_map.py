"""Pass 6a: shadow map from the key light (Williams 1978; seed §3.6.1 "self-shadows" of solidified
particles). An orthographic camera along the light direction covers the scene; fluid splats and
colliders write their eye depth from the light. Shading compares with percentage-closer filtering
(`shadow_filter_radius` texels each side, each comparison bilinearly weighted) and a bias of
`shadow_bias` particle radii."""

from __future__ import annotations

from ..camera import directional_light_camera
from ..gpu import Target
from .colliders import ColliderGeometry, CollidersPass
from .splat_depth import SplatDepthPass
from .sprites import SplatGeometry


class ShadowMapPass:
    def __init__(self, fluid_depth: SplatDepthPass, colliders: CollidersPass):
        self.fluid_depth = fluid_depth
        self.colliders = colliders

    @staticmethod
    def light_camera(key_light, bounds):
        return directional_light_camera(key_light.direction, bounds, key_light.shadow_resolution)

    def run(self, fluid: SplatGeometry, colliders: ColliderGeometry, camera, target: Target) -> Target:
        target.use_and_clear()
        self.fluid_depth.draw(fluid, camera)
        self.colliders.draw(colliders, camera, (0.0, 0.0, 0.0))
        return target


def shadow_target(ctx, resolution: int) -> Target:
    return Target(ctx, (resolution, resolution), {"depth": "depth"}, depth=True)
