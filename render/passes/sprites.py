"""Splat geometry: one point sprite per particle (sprite_common.glsl), drawn into a viewport grown
by a guard band so that splats centred just off the target still show."""

from __future__ import annotations

import moderngl
import numpy as np

from ..gpu import set_uniform
from ..splats import SplatSet

LAYOUT = {  # per-vertex buffer layout by splat kind
    "sphere": ("3f 1f 3f", ("in_center", "in_radius", "in_tint")),
    "ellipsoid": ("3f 3f 3f 3f 3f", ("in_center", "in_axis0", "in_axis1", "in_axis2", "in_tint")),
}
VERTEX_SHADER = {"sphere": "sprite_sphere.vert", "ellipsoid": "sprite_ellipsoid.vert"}


def splat_program(gl, kind: str, fragment: str) -> moderngl.Program:
    defines = {"SPLAT_ELLIPSOID": "1"} if kind == "ellipsoid" else None
    return gl.program(VERTEX_SHADER[kind], fragment, defines)


def max_point_px(ctx: moderngl.Context) -> float:
    """The largest point size the driver draws (255 on llvmpipe): the guard band is half of it."""
    return float(ctx.info["GL_POINT_SIZE_RANGE"][1])


def set_camera(program: moderngl.Program, camera) -> None:
    set_uniform(program, "u_view", camera.view)
    set_uniform(program, "u_proj", camera.proj)
    set_uniform(program, "u_ortho", bool(camera.ortho))


class SplatGeometry:
    """A `SplatSet` uploaded once per frame; vertex arrays are made per program on first use."""

    def __init__(self, ctx: moderngl.Context, splats: SplatSet):
        self.ctx = ctx
        self.kind = splats.kind
        self.count = splats.count
        self._points = ctx.buffer(splats.instance_data().tobytes()) if self.count else None
        self._vaos: dict[int, moderngl.VertexArray] = {}
        self._max_px = max_point_px(ctx)

    def draw(self, program: moderngl.Program) -> None:
        """Into the bound framebuffer, all of it (callers keep its default viewport)."""
        if not self.count:
            return
        key = id(program)
        if key not in self._vaos:
            fmt, names = LAYOUT[self.kind]
            self._vaos[key] = self.ctx.vertex_array(program, [(self._points, fmt, *names)], skip_errors=True)
        ctx = self.ctx
        w, h = ctx.fbo.size
        guard = int(np.ceil(self._max_px / 2))
        set_uniform(program, "u_target_px", np.array([w, h], float))
        set_uniform(program, "u_guard", np.array([w / (w + 2 * guard), h / (h + 2 * guard)]))
        set_uniform(program, "u_max_point_px", self._max_px)
        ctx.enable(moderngl.PROGRAM_POINT_SIZE)
        ctx.viewport = (-guard, -guard, w + 2 * guard, h + 2 * guard)
        ctx.scissor = (0, 0, w, h)
        try:
            self._vaos[key].render(moderngl.POINTS, vertices=self.count)
        finally:
            ctx.viewport = (0, 0, w, h)
            ctx.scissor = None

    def release(self) -> None:
        for vao in self._vaos.values():
            vao.release()
        if self._points is not None:
            self._points.release()
