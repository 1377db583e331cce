"""Lights from the shot: the directional key light (shadow map) and local point lights (flames:
Phong "local light" of seed §3.6.3, and the translucent shadow map for `translucent` ones)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_POINT_LIGHTS = 4  # slots in shading.frag


@dataclass(frozen=True)
class KeyLight:
    direction: np.ndarray  # unit, the way the light travels
    radiance: np.ndarray  # colour x intensity
    shadow: bool
    shadow_resolution: int
    shadow_bias: float  # particle radii
    shadow_normal_offset: float  # particle radii
    shadow_strength: float


@dataclass(frozen=True)
class PointLight:
    name: str
    position: np.ndarray
    intensity: np.ndarray  # colour x radiant intensity (irradiance at 1 m)
    translucent: bool
    flame: bool = False  # a flame is drawn at it (FlamePass)


@dataclass(frozen=True)
class LightRig:
    key: KeyLight
    points: tuple[PointLight, ...]

    @property
    def flames(self) -> tuple[PointLight, ...]:
        return tuple(p for p in self.points if p.flame)

    @property
    def translucent(self) -> PointLight | None:
        """The light that drives the translucent shadow map: the first translucent one."""
        return next((p for p in self.points if p.translucent), None)


def scene_lights(spec, heat_sources=()) -> LightRig:
    """Lights of a `RenderSpec`, plus one translucent point light per heat source.

    The shot's `[[heat_sources]]`: anything with a `position` (Vec3) and optionally `light_color` /
    `light_intensity` becomes a translucent flame light (a flame is drawn at it).
    Call it as `scene_lights(shot.spec.render, getattr(shot.spec, "heat_sources", ()))`.
    """
    k = spec.key_light
    d = np.asarray(k.direction, float)
    key = KeyLight(
        d / np.linalg.norm(d),
        np.asarray(k.color) * k.intensity,
        k.shadow,
        k.shadow_resolution,
        k.shadow_bias,
        k.shadow_normal_offset,
        k.shadow_strength,
    )
    points = [
        PointLight(p.name, np.asarray(p.position, float), np.asarray(p.color) * p.intensity, p.translucent, p.flame)
        for p in spec.lights
    ]
    flame_defaults = {"light_color": (1.0, 0.72, 0.38), "light_intensity": 0.003}
    for i, src in enumerate(heat_sources):
        color = getattr(src, "light_color", flame_defaults["light_color"])
        intensity = getattr(src, "light_intensity", flame_defaults["light_intensity"])
        name = getattr(src, "name", f"heat_source_{i}")
        points.append(PointLight(name, np.asarray(src.position, float), np.asarray(color) * intensity, True, True))
    if len(points) > MAX_POINT_LIGHTS:
        raise ValueError(
            f"{len(points)} point lights (render lights + heat sources); the shading pass has {MAX_POINT_LIGHTS} slots"
        )
    return LightRig(key, tuple(points))
