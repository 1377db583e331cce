"""The frame graph: runs the passes in order and times each one (GL work is finished per pass,
so the times are the pass's own)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .camera import Camera
from .gpu import Target
from .lights import LightRig
from .passes.antialias import AntialiasPass
from .passes.colliders import ColliderGeometry, CollidersPass, MeshGeometry, colliders_target
from .passes.controls import ControlsPass
from .passes.encode import EncodePass, srgb8_target
from .passes.flame import FlamePass
from .passes.normals import NormalsPass, normals_target
from .passes.shading import ShadingPass, beauty_target
from .passes.shadow_map import ShadowMapPass, shadow_target
from .passes.smoothing import SmoothingPass, smoothing_target
from .passes.splat_depth import SplatDepthPass, depth_target
from .passes.sprites import SplatGeometry
from .passes.thickness import ThicknessPass, thickness_target
from .passes.translucent_shadow_map import TranslucentShadowMapPass, tsm_target
from .scene import SceneFrame

PASS_ORDER = (
    "upload",
    "colliders",
    "depth",
    "thickness",
    "smoothing",
    "normals",
    "shadow_map",
    "translucent_shadow_map",
    "shading",
    "flame",
    "antialias",
    "controls",
)


@dataclass
class FrameResult:
    """The frame's render targets (valid until the next render) and per-pass seconds."""

    targets: dict[str, Target]
    timings: dict[str, float] = field(default_factory=dict)
    encode: Callable[[], Target] | None = None  # runs the sRGB encode pass into its target

    def beauty(self) -> np.ndarray:
        return self.targets["beauty"].read("beauty")[..., :3]

    def beauty_srgb8(self) -> np.ndarray:
        """The beauty as 8-bit sRGB (h, w, 3), encoded on the GPU: what a PNG frame stores."""
        return self.encode().read("srgb")[..., :3]

    def aovs(self) -> dict[str, np.ndarray]:
        """beauty (linear RGB), alpha (coverage by wax or colliders, partial at anti-aliased edges),
        depth (smoothed eye depth, 0 = none), normal (view space), thickness."""
        depth = self.targets["smoothed"].read("depth")
        beauty = self.targets["beauty"].read("beauty")
        return {
            "beauty": beauty[..., :3],
            "alpha": np.ascontiguousarray(beauty[..., 3]),
            "depth": depth,
            "normal": self.targets["normals"].read("normal")[..., :3],
            "thickness": sum(
                upsample(self.targets[name].read("thickness"), self.targets["beauty"].size)
                for name in ("thickness", "thickness_interior")
            ),
        }


def upsample(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour resize to (width, height): the thickness buffer may be smaller."""
    h, w = image.shape[:2]
    rows = np.minimum((np.arange(size[1]) + 0.5) * h / size[1], h - 1).astype(int)
    cols = np.minimum((np.arange(size[0]) + 0.5) * w / size[0], w - 1).astype(int)
    return image[rows][:, cols]


class Renderer:
    """Owns the passes and render targets for one resolution and one RenderSpec."""

    def __init__(self, gl, spec, resolution: tuple[int, int] | None = None):
        self.gl = gl
        self.ctx = gl.ctx
        self.spec = spec
        self.size = tuple(resolution or spec.resolution)
        scale = spec.shading.thickness_resolution
        self.thickness_size = (max(1, round(self.size[0] * scale)), max(1, round(self.size[1] * scale)))
        inner = scale * spec.shading.interior_thickness_scale
        self.interior_size = (max(1, round(self.size[0] * inner)), max(1, round(self.size[1] * inner)))
        self._by_kind: dict[str, tuple] = {}
        self.colliders = CollidersPass(gl)
        self.smoothing = SmoothingPass(gl, spec.smoothing.filter)
        self.normals = NormalsPass(gl)
        self.shading = ShadingPass(gl)
        self.encode = EncodePass(gl)
        self.flame = FlamePass(gl)
        self.controls = ControlsPass(gl)
        self.antialias = AntialiasPass(gl)
        ctx, size = self.ctx, self.size
        depth = depth_target(ctx, size)
        self.targets = {
            "depth": depth,
            "smooth_spare": smoothing_target(ctx, size, coverage=depth),
            "thickness": thickness_target(ctx, self.thickness_size),
            "thickness_interior": thickness_target(ctx, self.interior_size),
            "normals": normals_target(ctx, size, coverage=depth),
            "colliders": colliders_target(ctx, size),
            "composite": beauty_target(ctx, size, classes=True),
            "antialiased": beauty_target(ctx, size, classes=True),
            "srgb8": srgb8_target(ctx, size),
            "shadow": shadow_target(ctx, spec.key_light.shadow_resolution),
            "tsm": tsm_target(ctx, spec.translucency.resolution),
        }

    def _passes(self, kind: str) -> tuple[SplatDepthPass, ThicknessPass, TranslucentShadowMapPass]:
        if kind not in self._by_kind:
            self._by_kind[kind] = (
                SplatDepthPass(self.gl, kind),
                ThicknessPass(self.gl, kind),
                TranslucentShadowMapPass(self.gl, kind),
            )
        return self._by_kind[kind]

    def _timed(self, timings: dict, name: str, func):
        t0 = time.perf_counter()
        out = func()
        self.ctx.finish()
        timings[name] = timings.get(name, 0.0) + time.perf_counter() - t0
        return out

    def render(self, scene: SceneFrame, camera: Camera, lights: LightRig) -> FrameResult:
        spec, t, T = self.spec, {}, self.targets
        if (camera.width, camera.height) != self.size:
            raise ValueError(f"camera is {camera.width}x{camera.height}, renderer {self.size[0]}x{self.size[1]}")
        radius = scene.particle_radius
        depth_pass, thickness_pass, tsm_pass = self._passes(scene.fluid.kind)

        def upload():
            surface = SplatGeometry(self.ctx, scene.surface)
            interior = SplatGeometry(self.ctx, scene.interior) if scene.interior.count else None
            walls = SplatGeometry(self.ctx, scene.boundary) if scene.boundary.count else None
            meshes = [MeshGeometry(self.ctx, m.vertices, m.normals) for m in scene.meshes]
            return surface, interior, ColliderGeometry(meshes, walls)

        surface, interior, colliders = self._timed(t, "upload", upload)

        def thickness():
            front, tint_depth = T["depth"]["depth"], spec.shading.tint_depth
            thickness_pass.run(surface, camera, front, tint_depth, T["thickness"])
            T["thickness_interior"].use_and_clear()
            if interior is not None:
                thickness_pass.run(interior, camera, front, tint_depth, T["thickness_interior"])

        try:
            self._timed(
                t, "colliders", lambda: self.colliders.run(colliders, camera, spec.colliders.color, T["colliders"])
            )
            self._timed(t, "depth", lambda: depth_pass.run(surface, camera, T["depth"]))
            self._timed(t, "thickness", thickness)
            smoothed = self._timed(
                t,
                "smoothing",
                lambda: self.smoothing.run(T["depth"], T["smooth_spare"], spec.smoothing, radius, camera),
            )
            self._timed(t, "normals", lambda: self.normals.run(smoothed["depth"], camera, T["normals"]))

            bounds = scene.bounds()
            shadow = None
            if lights.key.shadow:
                light_cam = ShadowMapPass.light_camera(lights.key, bounds)
                self._timed(
                    t,
                    "shadow_map",
                    lambda: ShadowMapPass(depth_pass, self.colliders).run(surface, colliders, light_cam, T["shadow"]),
                )
                shadow = (light_cam, T["shadow"]["depth"])
            tsm = None
            flame = lights.translucent
            if flame is not None and spec.translucency.enabled and scene.fluid.count:
                tsm_cam = TranslucentShadowMapPass.light_camera(flame, bounds, spec.translucency.resolution)
                self._timed(
                    t,
                    "translucent_shadow_map",
                    lambda: tsm_pass.run(surface, flame, tsm_cam, spec.shading.ior, T["tsm"]),
                )
                tsm = (tsm_cam, T["tsm"]["irradiance"], T["tsm"]["position"], flame)
            inputs = {
                "u_fluid_depth": smoothed["depth"],
                "u_fluid_normal": T["normals"]["normal"],
                "u_thickness": T["thickness"]["thickness"],
                "u_tint": T["thickness"]["tint"],
                "u_thickness_interior": T["thickness_interior"]["thickness"],
                "u_tint_interior": T["thickness_interior"]["tint"],
                "u_opaque_depth": T["colliders"]["depth"],
                "u_opaque_normal": T["colliders"]["normal"],
                "u_opaque_albedo": T["colliders"]["albedo"],
            }
            self._timed(
                t,
                "shading",
                lambda: self.shading.run(inputs, camera, lights, spec, shadow, tsm, radius, T["composite"]),
            )
            if lights.flames and spec.flame.enabled:
                self._timed(
                    t,
                    "flame",
                    lambda: self.flame.run(
                        lights.flames, camera, spec, smoothed["depth"], T["colliders"]["depth"], T["composite"]
                    ),
                )
            # the picture is anti-aliased; the guides drawn over it are not part of it
            beauty = T["composite"]
            if spec.antialias.method == "fxaa":
                beauty = self._timed(
                    t,
                    "antialias",
                    lambda: self.antialias.run(T["composite"]["beauty"], spec.antialias, T["antialiased"]),
                )
            if scene.controls and spec.controls.show:
                self._timed(
                    t,
                    "controls",
                    lambda: self.controls.run(
                        scene.controls, camera, spec, smoothed["depth"], T["colliders"]["depth"], beauty
                    ),
                )
        finally:
            surface.release()
            if interior is not None:
                interior.release()
            colliders.release()
        targets = dict(T, smoothed=smoothed, beauty=beauty)
        return FrameResult(targets, t, lambda: self.encode.run(beauty["beauty"], T["srgb8"]))

    def release(self) -> None:
        for target in self.targets.values():
            target.release()
