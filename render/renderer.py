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
        """beauty (linear RGB), alpha (coverage by wax or colliders), depth (smoothed eye depth,
        0 = none), normal (view space), thickness."""
        depth = self.targets["smoothed"].read("depth")
        covered = (depth > 0) | (self.targets["colliders"].read("depth") > 0)  # as the shading pass decides
        return {
            "beauty": self.beauty(),
            "alpha": covered.astype(np.float32),
            "depth": depth,
            "normal": self.targets["normals"].read("normal")[..., :3],
            "thickness": upsample(self.targets["thickness"].read("thickness"), self.targets["beauty"].size),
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
        self._by_kind: dict[str, tuple] = {}
        self.colliders = CollidersPass(gl)
        self.smoothing = SmoothingPass(gl, spec.smoothing.filter)
        self.normals = NormalsPass(gl)
        self.shading = ShadingPass(gl)
        self.encode = EncodePass(gl)
        self.flame = FlamePass(gl)
        self.controls = ControlsPass(gl)
        ctx, size = self.ctx, self.size
        self.targets = {
            "depth": depth_target(ctx, size),
            "smooth_spare": smoothing_target(ctx, size),
            "thickness": thickness_target(ctx, self.thickness_size),
            "normals": normals_target(ctx, size),
            "colliders": colliders_target(ctx, size),
            "beauty": beauty_target(ctx, size),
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
            fluid = SplatGeometry(self.ctx, scene.fluid)
            surface = fluid if scene.surface is scene.fluid else SplatGeometry(self.ctx, scene.surface)
            walls = SplatGeometry(self.ctx, scene.boundary) if scene.boundary.count else None
            meshes = [MeshGeometry(self.ctx, m.vertices, m.normals) for m in scene.meshes]
            return fluid, surface, ColliderGeometry(meshes, walls)

        fluid, surface, colliders = self._timed(t, "upload", upload)
        try:
            self._timed(
                t, "colliders", lambda: self.colliders.run(colliders, camera, spec.colliders.color, T["colliders"])
            )
            self._timed(t, "depth", lambda: depth_pass.run(surface, camera, T["depth"]))
            self._timed(
                t,
                "thickness",
                lambda: thickness_pass.run(fluid, camera, T["depth"]["depth"], spec.shading.tint_depth, T["thickness"]),
            )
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
            if flame is not None and spec.translucency.enabled and fluid.count:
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
                "u_fluid_position": T["normals"]["position"],
                "u_thickness": T["thickness"]["thickness"],
                "u_tint": T["thickness"]["tint"],
                "u_opaque_depth": T["colliders"]["depth"],
                "u_opaque_normal": T["colliders"]["normal"],
                "u_opaque_albedo": T["colliders"]["albedo"],
            }
            self._timed(
                t, "shading", lambda: self.shading.run(inputs, camera, lights, spec, shadow, tsm, radius, T["beauty"])
            )
            if lights.flames and spec.flame.enabled:
                self._timed(
                    t,
                    "flame",
                    lambda: self.flame.run(
                        lights.flames, camera, spec, smoothed["depth"], T["colliders"]["depth"], T["beauty"]
                    ),
                )
            if scene.controls and spec.controls.show:
                self._timed(
                    t,
                    "controls",
                    lambda: self.controls.run(
                        scene.controls, camera, spec, smoothed["depth"], T["colliders"]["depth"], T["beauty"]
                    ),
                )
        finally:
            fluid.release()
            if surface is not fluid:
                surface.release()
            colliders.release()
        targets = dict(T, smoothed=smoothed)
        return FrameResult(targets, t, lambda: self.encode.run(T["beauty"]["beauty"], T["srgb8"]))

    def release(self) -> None:
        for target in self.targets.values():
            target.release()
