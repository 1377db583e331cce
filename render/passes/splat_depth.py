"""Passes 1-2: particle depth as ray-cast splats (Green 2010; seed §3.6.1-3.6.2).

Spheres: impostor point sprites whose fragments intersect the sphere and write `gl_FragDepth`, radius by
mass / split level (seed fig. 23). Ellipsoids: the same with the ray intersecting
{x : |M^-1 (x - c)| = 1}, M's columns the semi-axes (seed figs. 24-25; Yu & Turk 2010).
Output: eye depth (positive metres, 0 where nothing) and the hardware depth buffer.
"""

from __future__ import annotations

import moderngl

from ..gpu import Target
from .sprites import SplatGeometry, set_camera, splat_program


class SplatDepthPass:
    def __init__(self, gl, kind: str):
        self.ctx = gl.ctx
        self.kind = kind
        self.program = splat_program(gl, kind, "depth.frag")

    def draw(self, geometry: SplatGeometry, camera) -> None:
        """Draw into the bound target (callers also use it for shadow maps)."""
        if geometry.kind != self.kind:
            raise ValueError(f"{self.kind} depth pass given {geometry.kind} splats")
        self.ctx.enable(moderngl.DEPTH_TEST)
        self.ctx.disable(moderngl.BLEND)
        set_camera(self.program, camera)
        geometry.draw(self.program)

    def run(self, geometry: SplatGeometry, camera, target: Target) -> Target:
        target.use_and_clear()
        self.draw(geometry, camera)
        return target


def depth_target(ctx, size) -> Target:
    return Target(ctx, size, {"depth": "depth"}, depth=True)
