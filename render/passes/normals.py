"""Pass 5: eye-space normals from the smoothed depth (seed §3.6.1, fig. 22), from positions
p(x, y) = (ndc * tan(fov/2) * z, -z): the cross product of the smaller one-sided differences in x
and y, turned towards the eye. Shading rebuilds the position from the depth the same way."""

from __future__ import annotations

from ..gpu import ScreenPass, Target


class NormalsPass:
    def __init__(self, gl):
        self.screen = ScreenPass(gl, "normals.frag")

    def run(self, depth, camera, target: Target) -> Target:
        self.screen.draw_covered(target, {"u_depth": depth}, {"u_tan_half": camera.tan_half_fov})
        return target


def normals_target(ctx, size, coverage: Target | None = None) -> Target:
    """`coverage`: the splat depth target: normals are computed only where the fluid is."""
    return Target(ctx, size, {"normal": "vector"}, depth=False, coverage=coverage)
