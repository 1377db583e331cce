"""The shot's [render] section. Owned by the render stage; read by render/ only.

Every look parameter the shaders use lives here (colours, optical coefficients, filter sizes), so
no number that changes a picture is hidden in GLSL. Lengths are metres, temperatures kelvin
differences (`_k`) or °C (`_c`), colours linear RGB.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, Field, model_validator

from .base import SPEC_CONFIG, Celsius

Vec3 = tuple[float, float, float]
Color = tuple[Annotated[float, Field(ge=0)], Annotated[float, Field(ge=0)], Annotated[float, Field(ge=0)]]
Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


class _Spec(BaseModel):
    model_config = SPEC_CONFIG  # frozen, no unknown keys, strict, finite numbers


class CameraSpec(_Spec):
    """Either position/look_at, or a named preset that frames the shot's domain."""

    preset: Literal["front", "three_quarter", "side", "top"] | None = None
    position: Vec3 = (0.0, 0.3, 1.0)
    look_at: Vec3 = (0.0, 0.1, 0.0)
    fov_deg: Annotated[float, Field(gt=1, lt=179)] = 40.0  # vertical field of view


class KeyLightSpec(_Spec):
    """The directional key light; it casts the shadow map."""

    direction: Vec3 = (-0.4, -1.0, -0.5)  # the way the light travels (from the light into the scene)
    color: Color = (1.0, 0.97, 0.92)
    intensity: NonNegative = 1.1
    shadow: bool = True
    shadow_resolution: Annotated[int, Field(ge=64, le=8192)] = 1024
    shadow_bias: NonNegative = 1.5  # in particle radii: receivers this close to the occluder stay lit
    shadow_strength: Annotated[float, Field(ge=0, le=1)] = 0.85  # 1: shadowed areas get no key light
    # "pcf": percentage-closer filtering, (2r + 1)^2 comparisons each bilinearly weighted between
    # its four texels, so the shadow's edge is a smooth ramp 2r + 1 map texels wide (r = 0: one
    # bilinear comparison, the cheapest soft edge); "none": one comparison, a hard edge
    shadow_filter: Literal["pcf", "none"] = "pcf"
    shadow_filter_radius: Annotated[int, Field(ge=0, le=8)] = 0  # r, in shadow-map texels
    # in particle radii: receivers (the smoothed surface) look up the map this far out along their
    # normal, clear of the raw splats' bumps that would shadow them in dots (normal-offset shadows)
    shadow_normal_offset: NonNegative = 1.0


class PointLightSpec(_Spec):
    """A local light (a flame). `translucent` lights also get the translucent shadow map (DS03)."""

    name: Annotated[str, Field(min_length=1)]
    position: Vec3
    color: Color = (1.0, 0.72, 0.38)
    intensity: NonNegative = 0.003  # radiant intensity: irradiance at 1 m (W/m² scale of the key light)
    translucent: bool = True
    flame: bool = False  # draw a flame at it ([render.flame]); heat sources are always flames


class FlameSpec(_Spec):
    """Flames at flame lights: an emissive teardrop billboard, upright and turned to the camera,
    centred on the light, hidden by whatever lies in front of it, with a soft glow around."""

    enabled: bool = True
    height: Positive = 0.02  # m, the luminous teardrop, tip to base
    width: Positive = 0.007  # m, at its widest
    taper: Annotated[float, Field(ge=0, lt=1)] = 0.6  # how much narrower the upper half gets at the tip
    core_color: Color = (1.0, 0.86, 0.55)
    edge_color: Color = (1.0, 0.42, 0.10)
    base_color: Color = (0.25, 0.35, 1.0)  # the blue zone at the bottom edge
    radiance: NonNegative = 4.0  # the core's emitted radiance (linear, before exposure; above 1 it saturates)
    glow: NonNegative = 0.08  # radiance of the glow at the centre
    glow_radius: Positive = 0.015  # m: the glow falls off as exp(-(d / glow_radius)^2)


class SplatSpec(_Spec):
    """How particles become surface primitives (seed §3.6.2)."""

    shape: Literal["sphere", "ellipsoid", "anisotropic"] = "sphere"
    radius_scale: Positive = 1.6  # render radius / (half spacing): above 1.42 a grid leaves no holes
    radius_from: Literal["mass", "radius"] = "mass"  # mass: r = ½ (m/ρ)^⅓ (fig. 23); radius: the cache's
    # ellipsoid: stretch along the flow in thread middles, along the normal at tips (fig. 24)
    flow_stretch: Annotated[float, Field(ge=1)] = 1.8
    tip_stretch: Annotated[float, Field(ge=1)] = 1.6
    speed_ref: Positive = 0.05  # m/s: full stretch at and above this speed
    # anisotropic: Yu & Turk 2010 neighbourhood covariance
    k_r: Annotated[float, Field(ge=1)] = 4.0  # largest/smallest axis ratio cap
    min_neighbours: Annotated[int, Field(ge=1)] = 25  # isotropic below this count
    neighbour_radius: Positive = 1.0  # search radius / the particle's kernel support h
    position_smoothing: Annotated[float, Field(ge=0, le=1)] = 0.9  # Yu & Turk lambda (0: off)
    # interior particles (all six neighbour cells full) are left out of the depth and shadow passes;
    # the thickness pass still sums every particle
    cull_interior: bool = True


class SmoothingSpec(_Spec):
    """Depth smoothing (seed §3.6.1 Gaussian; bilateral; Truong & Yuksel 2018 narrow-range)."""

    filter: Literal["gaussian", "bilateral", "narrow_range", "none"] = "narrow_range"
    iterations: Annotated[int, Field(ge=0, le=32)] = 1  # the narrow-range filter is made for one pass
    radius: Positive = 2.5  # filter radius in particle radii (world space, projected per pixel)
    max_radius_px: Annotated[int, Field(ge=1, le=64)] = 12
    max_taps: Annotated[int, Field(ge=1, le=64)] = (
        12  # taps per side; wider kernels sample every n-th pixel (fast, but a 1-pass stride shows a checker)
    )
    bilateral_sigma: Positive = 1.0  # depth sigma, particle radii
    range_delta: Positive = 2.0  # narrow-range delta (particle radii): samples nearer than z - delta are dropped
    range_mu: Positive = 0.5  # narrow-range mu (particle radii): samples farther than z + delta count as z + mu


class ShadingSpec(_Spec):
    """Phong + Fresnel + thickness absorption; tint from phase and temperature."""

    solid_color: Color = (0.82, 0.74, 0.60)
    liquid_color: Color = (0.93, 0.80, 0.55)
    hot_color: Color = (1.0, 0.62, 0.30)
    melting_point_c: Celsius = 55.0  # used for particles whose material is unknown
    hot_range_k: Positive = 40.0  # full hot tint this far above the melting point
    ior: Annotated[float, Field(ge=1, le=3)] = 1.44  # paraffin
    specular: NonNegative = 0.45
    shininess: Positive = 60.0
    absorption: Color = (250.0, 350.0, 500.0)  # Beer-Lambert 1/m: how fast the body hides what is behind
    ambient: Color = (0.10, 0.10, 0.12)
    sky_color: Color = (0.55, 0.60, 0.70)  # environment seen in reflections (up)
    ground_color: Color = (0.16, 0.14, 0.12)  # environment seen in reflections (down)
    tint_depth: Positive = 1.0  # particle radii: how deep below the front surface tints are averaged
    # thickness/tint buffer scale (smooth sums: half size is enough; a quarter loses one-particle threads)
    thickness_resolution: Annotated[float, Field(gt=0, le=1)] = 0.5
    # the interior particles' share (those culled from the depth pass, one layer or more under the
    # surface: no thread has any) goes into its own buffer at this scale of the thickness buffer;
    # it varies at the scale of the body, not of a particle
    interior_thickness_scale: Annotated[float, Field(gt=0, le=1)] = 0.5
    exposure: Positive = 1.0


class TranslucencySpec(_Spec):
    """Translucent shadow map (Dachsbacher & Stamminger 2003), dipole R_d (Jensen et al. 2001)."""

    enabled: bool = True
    resolution: Annotated[int, Field(ge=32, le=4096)] = 256
    sigma_a: Color = (2.0, 6.0, 20.0)  # absorption 1/m (red travels farthest: a warm glow)
    sigma_s_prime: Color = (900.0, 1000.0, 1100.0)  # reduced scattering 1/m
    samples: Annotated[int, Field(ge=1, le=128)] = 12
    filter_radius: Positive = 0.01  # m: how far irradiance samples are gathered
    strength: NonNegative = 1.0


class CollidersSpec(_Spec):
    """Colliders as meshes from the shot's shapes, or their boundary particles (phase 2) as a surface."""

    mode: Literal["mesh", "particles", "none"] = "mesh"
    color: Color = (0.36, 0.34, 0.33)
    particle_radius_scale: Positive = 1.3  # boundary particles overlap into a closed surface


class ControlsSpec(_Spec):
    """The run's flow-control curves (the cache manifest's `controls`: paths and contours) drawn
    over the shaded frame as screen-space ribbons with round ends, for previews. Where the fluid or
    a collider lies in front of a curve (by more than `depth_bias`), that part is drawn at
    `hidden_opacity`. Colours are written as they are, not scaled by the exposure."""

    show: bool = False
    width_px: Annotated[float, Field(gt=0, le=64)] = 2.0  # ribbon width in pixels, at any depth
    path_color: Color = (0.10, 0.80, 1.00)
    contour_color: Color = (1.00, 0.30, 0.80)
    hidden_opacity: Annotated[float, Field(ge=0, le=1)] = 0.3  # behind a surface; 0 hides it there
    # m: a curve this little behind the surface in front still shows fully (curves projected onto a
    # collider or the wax lie on it, within the smoothed depth's error)
    depth_bias: NonNegative = 0.002


class AntialiasSpec(_Spec):
    """Edge anti-aliasing of the composite (after FXAA 3.11 quality, Lottes 2011): where the luma
    contrast marks an edge, the pixel takes the coverage the edge's slope gives it."""

    method: Literal["fxaa", "none"] = "fxaa"
    edge_threshold: Annotated[float, Field(gt=0, le=1)] = 0.125  # contrast / brightest neighbour: below, no edge
    edge_threshold_min: Annotated[float, Field(ge=0, le=1)] = 0.0625  # absolute contrast floor (dark areas)
    subpixel: Annotated[float, Field(ge=0, le=1)] = 0.75  # how much single-pixel features are blended (0: none)
    search_steps: Annotated[int, Field(ge=1, le=32)] = 12  # steps along an edge each way (longer edges: more)


class OutputSpec(_Spec):
    png: bool = True
    exr: bool = False  # EXR with AOVs: beauty, depth, normal, thickness
    preview: Literal["contact_sheet", "none"] = "contact_sheet"
    contact_sheet_columns: Annotated[int, Field(ge=1, le=32)] = 6
    contact_sheet_max_frames: Annotated[int, Field(ge=1, le=1000)] = 24


class RegressionSpec(_Spec):
    """`tallow compare`'s thresholds against approved frames (docs/compare.md). Differences are on
    display values in [0, 1]: the beauty sRGB-encoded (a PNG's levels / 255, an EXR's RGB clamped and
    encoded), alpha as it is, every other EXR AOV divided by the reference frame's range of it.
    A frame warns when a measure exceeds its warn value and fails when it exceeds its fail value;
    an identical frame (every difference zero) always passes. Not part of the shot hash: thresholds
    change no picture."""

    flip_warn: NonNegative = 0.001  # mean FLIP (NVIDIA's perceptual difference, 0 = identical) of the beauty
    flip_fail: NonNegative = 0.01
    # a pixel "differs" when its largest channel difference exceeds this (0.02 = 5 levels of 8 bits)
    pixel_threshold: Annotated[float, Field(ge=0, le=1)] = 0.02
    over_warn: Annotated[float, Field(ge=0, le=1)] = 0.0  # share of pixels that differ, per AOV
    over_fail: Annotated[float, Field(ge=0, le=1)] = 0.001
    max_fail: Annotated[float, Field(ge=0, le=1)] | None = None  # largest pixel difference, per AOV; None: not checked

    @model_validator(mode="after")
    def _ordered(self) -> RegressionSpec:
        if self.flip_warn > self.flip_fail:
            raise ValueError("flip_warn at most flip_fail")
        if self.over_warn > self.over_fail:
            raise ValueError("over_warn at most over_fail")
        return self


class RenderSpec(_Spec):
    enabled: bool = True
    resolution: tuple[Annotated[int, Field(ge=16, le=8192)], Annotated[int, Field(ge=16, le=8192)]] = (1280, 720)
    camera: CameraSpec = CameraSpec()
    background: Vec3 = (0.08, 0.08, 0.1)
    key_light: KeyLightSpec = KeyLightSpec()
    # Local lights. The shot's heat sources (flames) join this list as translucent lights once the
    # shot has them: see render.lights.scene_lights.
    lights: tuple[PointLightSpec, ...] = ()
    flame: FlameSpec = FlameSpec()
    splats: SplatSpec = SplatSpec()
    smoothing: SmoothingSpec = SmoothingSpec()
    shading: ShadingSpec = ShadingSpec()
    translucency: TranslucencySpec = TranslucencySpec()
    colliders: CollidersSpec = CollidersSpec()
    controls: ControlsSpec = ControlsSpec()
    antialias: AntialiasSpec = AntialiasSpec()
    output: OutputSpec = OutputSpec()
    regression: RegressionSpec = RegressionSpec()

    @model_validator(mode="after")
    def _unique_light_names(self) -> RenderSpec:
        names = [light.name for light in self.lights]
        if len(set(names)) != len(names):
            raise ValueError("light names unique within [[render.lights]]")
        if len(self.lights) > 4:
            raise ValueError("at most 4 [[render.lights]] (the shading pass has 4 slots)")
        return self
