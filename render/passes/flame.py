"""Flames at flame lights (heat sources, or render lights with `flame = true`): flame.frag adds an
emissive teardrop billboard and its glow onto the beauty, after shading. The flame also lights the
scene as a point light and drives the translucent shadow map (shading.frag); this pass only makes
it visible. The quad is scissored to the flame's screen box, so it costs a few hundred pixels."""

from __future__ import annotations

import math

import moderngl
import numpy as np

from ..gpu import Target, set_uniform

GLOW_EXTENT = 3.0  # glow radii drawn: exp(-9) of the peak is below an 8-bit step


def billboard_frame(view: np.ndarray, position) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(centre, up, right, normal) in view space: upright (world +Y), turned to the camera."""
    c = (view @ np.append(np.asarray(position, float), 1.0))[:3]
    up = view[:3, :3] @ np.array([0.0, 1.0, 0.0])
    n = -c - np.dot(-c, up) * up
    n = n / np.linalg.norm(n) if np.linalg.norm(n) > 1e-9 else np.array([0.0, 0.0, 1.0])  # seen from above
    return c, up, np.cross(up, n), n


class FlamePass:
    def __init__(self, gl):
        self.ctx = gl.ctx
        self.program = gl.program("fullscreen.vert", "flame.frag")
        self.vao = gl.ctx.vertex_array(self.program, [])

    def screen_box(self, camera, centre: np.ndarray, reach: float) -> tuple[int, int, int, int] | None:
        """Pixels (x, y, w, h) that a sphere of radius `reach` around the view-space centre covers."""
        depth = -centre[2]
        if depth <= reach:
            return 0, 0, camera.width, camera.height  # the eye is inside: all of it
        tx, ty = camera.tan_half_fov
        spread = reach / math.sqrt(depth * depth - reach * reach)  # tan of the half angle it covers
        half = (spread / tx * camera.width / 2 + 1, spread / ty * camera.height / 2 + 1)
        cx = (centre[0] / depth / tx + 1) * camera.width / 2
        cy = (centre[1] / depth / ty + 1) * camera.height / 2
        x0, y0 = max(0, int(cx - half[0])), max(0, int(cy - half[1]))
        x1, y1 = min(camera.width, int(math.ceil(cx + half[0]))), min(camera.height, int(math.ceil(cy + half[1])))
        return (x0, y0, x1 - x0, y1 - y0) if x1 > x0 and y1 > y0 else None

    def run(self, flames, camera, spec, fluid_depth, opaque_depth, target: Target) -> Target:
        """Adds every flame in `flames` (PointLights) onto `target` (the beauty; not cleared)."""
        f = spec.flame
        if not f.enabled or not flames:
            return target
        target.fbo.use()
        ctx, prog = self.ctx, self.program
        ctx.disable(moderngl.DEPTH_TEST)
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD
        fluid_depth.use(location=0)
        opaque_depth.use(location=1)
        set_uniform(prog, "u_fluid_depth", 0)
        set_uniform(prog, "u_opaque_depth", 1)
        u = {
            "u_tan_half": camera.tan_half_fov,
            "u_half_height": f.height / 2,
            "u_half_width": f.width / 2,
            "u_taper": f.taper,
            "u_core": np.array(f.core_color),
            "u_edge": np.array(f.edge_color),
            "u_base": np.array(f.base_color),
            "u_radiance": f.radiance,
            "u_glow": f.glow,
            "u_glow_radius": f.glow_radius,
            "u_exposure": spec.shading.exposure,
        }
        reach = max(f.height / 2, GLOW_EXTENT * f.glow_radius)
        try:
            for light in flames:
                centre, up, right, normal = billboard_frame(camera.view, light.position)
                box = self.screen_box(camera, centre, reach)
                if box is None:
                    continue
                for name, value in {**u, "u_center": centre, "u_up": up, "u_right": right, "u_normal": normal}.items():
                    set_uniform(prog, name, value)
                ctx.scissor = box
                self.vao.render(moderngl.TRIANGLES, vertices=3)
        finally:
            ctx.scissor = None
            ctx.disable(moderngl.BLEND)
        return target
