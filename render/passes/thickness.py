"""Pass 3: additive thickness, sum of the splats' chords along each view ray (van der Laan et al.
2009), and the tint of the material near the front surface (weights exp(-depth below the front
surface / (tint_depth x r))), from which shading takes the solid / liquid / hot colour."""

from __future__ import annotations

import moderngl

from ..gpu import Target
from .sprites import SplatGeometry, set_camera, splat_program


class ThicknessPass:
    def __init__(self, gl, kind: str):
        self.ctx = gl.ctx
        self.program = splat_program(gl, kind, "thickness.frag")

    def run(
        self, geometry: SplatGeometry, camera, front_depth: moderngl.Texture, tint_depth: float, target: Target
    ) -> Target:
        target.use_and_clear()
        self.ctx.viewport = (0, 0, *target.size)
        self.ctx.disable(moderngl.DEPTH_TEST)
        self.ctx.enable(moderngl.BLEND)
        self.ctx.blend_func = moderngl.ONE, moderngl.ONE
        self.ctx.blend_equation = moderngl.FUNC_ADD
        set_camera(self.program, camera)
        front_depth.use(location=0)
        self.program["u_front_depth"].value = 0
        self.program["u_tint_depth"].value = tint_depth
        # the target may be smaller than the depth buffer (thickness is smooth: half size is enough)
        self.program["u_front_scale"].value = (front_depth.width / target.size[0], front_depth.height / target.size[1])
        geometry.draw(self.program)
        self.ctx.disable(moderngl.BLEND)
        return target


def thickness_target(ctx, size) -> Target:
    target = Target(ctx, size, {"thickness": "scalar", "tint": "vector"}, depth=False)
    for tex in target.textures.values():  # shading samples it bilinearly at full size
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    return target
