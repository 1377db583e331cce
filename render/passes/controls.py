"""Pass 10: the flow-control curves (the cache manifest's `controls`) over the shaded frame, for
previews ([render.controls] show = true). controls.vert turns each segment into a quad widened in
screen space (`width_px` at any depth); controls.frag gives it round ends and an antialiased edge,
and hides it (down to `hidden_opacity`) where the smoothed fluid depth or the opaque depth lies in
front of it by more than `depth_bias`. Blended over the beauty; its alpha is left as it is."""

from __future__ import annotations

import moderngl
import numpy as np

from ..controls import ControlCurve
from ..gpu import Target, set_uniform

AA_MARGIN_PX = 1.0  # the quad reaches this far past the ribbon's edge: the antialiased fringe
# per segment, two triangles: (along 0 at a / 1 at b, side)
_CORNERS = np.array([(0, -1), (1, -1), (1, 1), (0, -1), (1, 1), (0, 1)], "f4")


def ribbon_vertices(curves: list[ControlCurve], colors: dict[str, tuple]) -> np.ndarray:
    """Rows of (a xyz, b xyz, corner xy, colour rgb), six per segment, float32."""
    rows = []
    for curve in curves:
        seg = curve.segments().astype("f4")
        if not len(seg):
            continue
        n = len(seg)
        a = np.repeat(seg[:, 0], 6, axis=0)
        b = np.repeat(seg[:, 1], 6, axis=0)
        corner = np.tile(_CORNERS, (n, 1))
        color = np.tile(np.asarray(colors[curve.kind], "f4"), (6 * n, 1))
        rows.append(np.hstack([a, b, corner, color]))
    return np.concatenate(rows) if rows else np.zeros((0, 11), "f4")


def near_plane(proj: np.ndarray) -> float:
    """Eye depth of a perspective projection's near plane."""
    return float(proj[2, 3] / (proj[2, 2] - 1.0))


class ControlsPass:
    def __init__(self, gl):
        self.ctx = gl.ctx
        self.program = gl.program("controls.vert", "controls.frag")

    def run(self, curves: list[ControlCurve], camera, spec, fluid_depth, opaque_depth, target: Target) -> Target:
        """Draws `curves` onto `target` (the beauty; not cleared) with the look of `spec.controls`."""
        c = spec.controls
        data = ribbon_vertices(curves, {"path": c.path_color, "contour": c.contour_color})
        if not len(data):
            return target
        ctx, prog = self.ctx, self.program
        buffer = ctx.buffer(np.ascontiguousarray(data, "f4").tobytes())
        vao = ctx.vertex_array(
            prog, [(buffer, "3f 3f 2f 3f", "in_a", "in_b", "in_corner", "in_color")], skip_errors=True
        )
        try:
            target.fbo.use()
            ctx.disable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
            ctx.enable(moderngl.BLEND)
            # colour: over; alpha: kept (the beauty's alpha is the shading pass's)
            ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA, moderngl.ZERO, moderngl.ONE
            ctx.blend_equation = moderngl.FUNC_ADD
            fluid_depth.use(location=0)
            opaque_depth.use(location=1)
            u = {
                "u_fluid_depth": 0,
                "u_opaque_depth": 1,
                "u_view": camera.view,
                "u_proj": camera.proj,
                "u_viewport": (float(camera.width), float(camera.height)),
                "u_near": near_plane(camera.proj),
                "u_half_width_px": c.width_px / 2,
                "u_reach_px": c.width_px / 2 + AA_MARGIN_PX,
                "u_depth_bias": c.depth_bias,
                "u_hidden_opacity": c.hidden_opacity,
            }
            for name, value in u.items():
                set_uniform(prog, name, value)
            vao.render(moderngl.TRIANGLES, vertices=len(data))
        finally:
            ctx.disable(moderngl.BLEND)
            vao.release()
            buffer.release()
        return target
