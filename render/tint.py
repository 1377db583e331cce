"""Per-particle tint: solid or liquid colour by phase, blended to the hot colour by temperature,
    tint = mix(phase == liquid ? liquid_color : solid_color, hot_color,
               clamp((T - T_melt) / hot_range, 0, 1)),
with T_melt the particle's material melting point (kelvin)."""

from __future__ import annotations

import numpy as np

from pipeline.constants import ZERO_CELSIUS

LIQUID = 1


def particle_tint(phase: np.ndarray, temperature_k: np.ndarray, melt_k: np.ndarray, shading) -> np.ndarray:
    base = np.where((phase == LIQUID)[:, None], np.array(shading.liquid_color), np.array(shading.solid_color))
    hot = np.clip((temperature_k - melt_k) / shading.hot_range_k, 0.0, 1.0)[:, None]
    return ((1 - hot) * base + hot * np.array(shading.hot_color)).astype("f4")


def melting_points_k(objects: np.ndarray, melt_by_object: dict[int, float], default_c: float) -> np.ndarray:
    """Melting point per particle (K) from its `object` index; `default_c` where unknown."""
    out = np.full(len(objects), default_c + ZERO_CELSIUS)
    for index, melt_c in melt_by_object.items():
        out[objects == index] = melt_c + ZERO_CELSIUS
    return out
