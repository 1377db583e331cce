"""Pass 7a: translucent shadow map (Dachsbacher & Stamminger 2003; seed §3.6.3, fig. 26).

Seen from the flame light, each texel stores the irradiance that enters the surface,
E = I (1 - F(theta_i)) cos(theta_i) / d^2, and the world position where it enters. Shading then
gathers, for a visible exit point x_o, the samples around its projection:
    L_t(x_o) = (1/pi) sum_k E_k R_d(|x_o - x_k|) dA_k
with the dipole profile R_d of Jensen et al. 2001 (optics.glsl). The flame also lights the surface
directly (Phong "local light", shading.frag), which the seed adds to keep droplets crisp.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from ..camera import point_light_camera
from ..gpu import Target, set_uniform
from .sprites import SplatGeometry, set_camera, splat_program


class TranslucentShadowMapPass:
    def __init__(self, gl, kind: str):
        self.ctx = gl.ctx
        self.program = splat_program(gl, kind, "tsm.frag")

    @staticmethod
    def light_camera(light, bounds, resolution: int):
        return point_light_camera(light.position, bounds, resolution)

    @staticmethod
    def texel_scale(camera) -> float:
        """Texel width per metre of distance from the light."""
        return 2 * math.tan(math.radians(camera.fov_y_deg) / 2) / camera.width

    def run(self, fluid: SplatGeometry, light, camera, ior: float, target: Target) -> Target:
        target.use_and_clear()
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.BLEND)
        set_camera(self.program, camera)
        set_uniform(self.program, "u_view_inv", np.linalg.inv(camera.view))
        set_uniform(self.program, "u_intensity", np.asarray(light.intensity, float))
        set_uniform(self.program, "u_ior", ior)
        fluid.draw(self.program)
        return target


def tsm_target(ctx, resolution: int) -> Target:
    return Target(ctx, (resolution, resolution), {"irradiance": "vector", "position": "vector"}, depth=True)
