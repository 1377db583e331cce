"""Pass 4: depth smoothing, separable 1-D passes (x then y) repeated `iterations` times.

- gaussian: the seed's filter (§3.6.1, fig. 21), background taps skipped;
- bilateral: Gaussian in space x Gaussian in depth difference (Tomasi & Manduchi 1998);
- narrow_range: Truong & Yuksel 2018, "A Narrow-Range Filter for Screen-Space Fluid Rendering":
  nearer samples (z_j < z_i - delta) dropped, farther ones (z_j > z_i + delta) clamped to
  z_i + mu, so depth discontinuities survive while surfaces are smoothed.
The kernel radius is `radius` particle radii in world space, projected at each pixel's depth.
Both ping-pong targets carry the splat depth buffer, so only pixels the fluid covers are filtered.
"""

from __future__ import annotations

from ..gpu import ScreenPass, Target

FRAGMENTS = {
    "gaussian": "smooth_gaussian.frag",
    "bilateral": "smooth_bilateral.frag",
    "narrow_range": "smooth_narrow_range.frag",
}


class SmoothingPass:
    def __init__(self, gl, filter_name: str):
        self.filter = filter_name
        self.screen = ScreenPass(gl, FRAGMENTS[filter_name]) if filter_name in FRAGMENTS else None

    def uniforms(self, spec, particle_radius: float, camera) -> dict:
        return {
            "u_radius_world": spec.radius * particle_radius,
            "u_px_per_unit": camera.pixels_per_unit_at_unit_depth,
            "u_max_px": spec.max_radius_px,
            "u_max_taps": spec.max_taps,
            "u_sigma_depth": spec.bilateral_sigma * particle_radius,
            "u_delta": spec.range_delta * particle_radius,
            "u_mu": spec.range_mu * particle_radius,
        }

    def run(self, depth: Target, spare: Target, spec, particle_radius: float, camera) -> Target:
        """Smooth `depth["depth"]`; returns whichever of the two targets holds the result."""
        if self.screen is None or spec.iterations == 0:
            return depth
        uniforms = self.uniforms(spec, particle_radius, camera)
        src, dst = depth, spare
        for _ in range(spec.iterations):
            for direction in ((1, 0), (0, 1)):
                self.screen.draw_covered(dst, {"u_depth": src["depth"]}, {**uniforms, "u_dir": direction})
                src, dst = dst, src
        return src


def smoothing_target(ctx, size, coverage: Target | None = None) -> Target:
    """`coverage`: the splat depth target, whose depth buffer limits the filter to the fluid's pixels."""
    return Target(ctx, size, {"depth": "depth"}, depth=False, coverage=coverage)
