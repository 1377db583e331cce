"""Pass 6b/7b: the composite (shading.frag): Blinn-Phong + Fresnel (Schlick) + Beer-Lambert
thickness absorption, tint from phase and temperature, key-light shadow map, Phong local lights,
translucent-shadow-map scattering; colliders lit and shadowed. Output: linear RGB x exposure."""

from __future__ import annotations

import math

import moderngl
import numpy as np

from ..gpu import ScreenPass, Target
from ..lights import MAX_POINT_LIGHTS
from .translucent_shadow_map import TranslucentShadowMapPass

GOLDEN_ANGLE = math.pi * (3 - math.sqrt(5))
MAX_TSM_SAMPLES = 128  # shading.frag's u_tsm_disc length ([render.translucency] samples' bound)


def vogel_disc(samples: int) -> bytes:
    """The translucency gather's taps on the unit disc: r = sqrt((i + 0.5) / n) at i golden angles
    (Vogel 1979), even cover with few taps; as the shader's vec2[MAX_TSM_SAMPLES]."""
    out = np.zeros((MAX_TSM_SAMPLES, 2), "f4")
    i = np.arange(samples)
    r, a = np.sqrt((i + 0.5) / samples), i * GOLDEN_ANGLE
    out[:samples] = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    return out.tobytes()


def _vec3_array(rows, n=MAX_POINT_LIGHTS) -> bytes:
    out = np.zeros((n, 3), "f4")
    if len(rows):
        out[: len(rows)] = np.asarray(rows, "f4")
    return out.tobytes()


MASK, BACKGROUND, COLLIDER, SEE_THROUGH, WAX = -1, 0, 1, 2, 3  # shading.frag's SHADING_PASS values


def class_depth(pixel_class: int) -> float:
    """The depth the mask program writes for a pixel class (shading.frag's class_depth)."""
    return 0.125 * (pixel_class + 1)


class ShadingPass:
    """One mask program sorts pixels into classes (background; collider; wax one sees through; wax
    that hides what is behind it) as depth; each class's program is drawn on its layer only."""

    def __init__(self, gl):
        self.mask = ScreenPass(gl, "shading.frag", {"SHADING_PASS": str(MASK)})
        self.classes = {
            c: ScreenPass(gl, "shading.frag", {"SHADING_PASS": str(c)})
            for c in (BACKGROUND, COLLIDER, SEE_THROUGH, WAX)
        }

    def run(
        self,
        inputs: dict,
        camera,
        lights,
        spec,
        shadow: tuple | None,
        tsm: tuple | None,
        particle_radius: float,
        target: Target,
    ) -> Target:
        """`inputs`: textures by uniform name; `shadow` = (camera, texture) or None;
        `tsm` = (camera, irradiance, position, light) or None."""
        view = camera.view
        sh, tr = spec.shading, spec.translucency
        textures = dict(inputs)
        u = {
            "u_tan_half": camera.tan_half_fov,
            "u_view_inv": np.linalg.inv(view),
            "u_key_dir": view[:3, :3] @ lights.key.direction,
            "u_key_radiance": lights.key.radiance,
            "u_shadow_on": shadow is not None,
            "u_shadow_bias": lights.key.shadow_bias * particle_radius,
            "u_shadow_normal_offset": lights.key.shadow_normal_offset * particle_radius,
            "u_shadow_strength": lights.key.shadow_strength,
            # -1: no filtering (one nearest comparison)
            "u_shadow_filter_radius": spec.key_light.shadow_filter_radius
            if spec.key_light.shadow_filter == "pcf"
            else -1,
            "u_point_count": len(lights.points),
            "u_ior": sh.ior,
            "u_specular": sh.specular,
            "u_shininess": sh.shininess,
            "u_absorption": np.array(sh.absorption),
            "u_ambient": np.array(sh.ambient),
            "u_sky": np.array(sh.sky_color),
            "u_ground": np.array(sh.ground_color),
            "u_background": np.array(spec.background),
            "u_exposure": sh.exposure,
            "u_tsm_on": tsm is not None,
        }
        if shadow is not None:
            light_cam, shadow_tex = shadow
            textures["u_shadow_map"] = shadow_tex
            u.update({"u_shadow_view": light_cam.view, "u_shadow_proj": light_cam.proj})
        else:
            textures["u_shadow_map"] = inputs["u_fluid_depth"]  # bound but unused
        if tsm is not None:
            tsm_cam, irradiance, position, light = tsm
            textures.update({"u_tsm_irradiance": irradiance, "u_tsm_position": position})
            u.update(
                {
                    "u_tsm_view_proj": tsm_cam.view_proj,
                    "u_tsm_light_pos": light.position,
                    "u_tsm_texel_scale": TranslucentShadowMapPass.texel_scale(tsm_cam),
                    "u_tsm_filter_radius": tr.filter_radius,
                    "u_tsm_samples": tr.samples,
                    "u_sigma_a": np.array(tr.sigma_a),
                    "u_sigma_s": np.array(tr.sigma_s_prime),
                    "u_tsm_strength": tr.strength,
                }
            )
        else:
            textures["u_tsm_irradiance"] = textures["u_tsm_position"] = inputs["u_fluid_depth"]
        pos_view = [(view @ np.append(p.position, 1.0))[:3] for p in lights.points]
        for screen in self.classes.values():
            prog = screen.program
            if "u_point_pos" in prog:
                prog["u_point_pos"].write(_vec3_array(pos_view))
                prog["u_point_intensity"].write(_vec3_array([p.intensity for p in lights.points]))
            if "u_tsm_disc" in prog:
                prog["u_tsm_disc"].write(vogel_disc(tr.samples))
        self.mask.draw_mask(target, textures, u)
        for pixel_class, screen in self.classes.items():
            screen.draw_layer(target, class_depth(pixel_class), textures, u)
        return target


def beauty_target(ctx, size, classes: bool = False) -> Target:
    """Linear RGB and coverage alpha; bilinear filtering for the anti-aliasing pass's taps.
    `classes`: with the depth buffer the shading pass keeps its pixel classes in."""
    target = Target(ctx, size, {"beauty": "vector"}, depth=classes)
    target["beauty"].filter = (moderngl.LINEAR, moderngl.LINEAR)
    return target
