"""The shot schema: frozen, validated, typed. SI units; keys ending `_c` are °C.

Every section forbids unknown keys. Terms are switched on by their table's presence under
`[terms]` and chosen by string id; each term's parameters live under its own table.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from .render import RenderSpec
from .export import ExportSpec

Vec3 = tuple[float, float, float]
PositiveFloat = Annotated[float, Field(gt=0)]


class Spec(BaseModel):
    """Base of every shot section: immutable, no unknown keys, no coercion from strings."""

    model_config = ConfigDict(frozen=True, extra="forbid", strict=True)


# ---------------------------------------------------------------- [shot]
class ShotSection(Spec):
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$", max_length=80)]
    frames: tuple[int, int] = (1001, 1048)
    fps: Annotated[float, Field(gt=0, le=1000)] = 24.0
    seed: Annotated[int, Field(ge=0)] = 0
    arch: Literal["auto", "cpu", "gpu"] = "auto"
    substeps_log: bool = False

    @field_validator("frames")
    @classmethod
    def _ordered(cls, v: tuple[int, int]) -> tuple[int, int]:
        if v[1] < v[0]:
            raise ValueError("frame range [start, end] with end >= start")
        if v[0] < 0:
            raise ValueError("non-negative frame numbers")
        return v


# ---------------------------------------------------------------- shapes
class _Shape(Spec):
    rotate_deg: Vec3 = (0.0, 0.0, 0.0)  # XYZ Euler, about the shape's centre


class BoxShape(_Shape):
    type: Literal["box"]
    min: Vec3
    max: Vec3

    @model_validator(mode="after")
    def _ordered(self) -> "BoxShape":
        if any(b <= a for a, b in zip(self.min, self.max)):
            raise ValueError("box with max > min on every axis")
        return self


class SphereShape(_Shape):
    type: Literal["sphere"]
    center: Vec3
    radius: PositiveFloat


class CylinderShape(_Shape):
    type: Literal["cylinder"]
    center: Vec3  # centre of the axis segment
    radius: PositiveFloat
    height: PositiveFloat
    axis: Literal["x", "y", "z"] = "y"


class PlaneShape(_Shape):
    """A finite plane (colliders only): a `size` rectangle through `point`, solid below `normal`."""

    type: Literal["plane"]
    point: Vec3
    normal: Vec3 = (0.0, 1.0, 0.0)
    size: tuple[PositiveFloat, PositiveFloat]

    @field_validator("normal")
    @classmethod
    def _unit(cls, v: Vec3) -> Vec3:
        n = sum(c * c for c in v) ** 0.5
        if n < 1e-9:
            raise ValueError("a non-zero normal")
        return tuple(c / n for c in v)


class MeshShape(_Shape):
    type: Literal["mesh"]
    path: str  # relative to the shot file; resolved and checked at load
    scale: float | Vec3 = 1.0
    translate: Vec3 = (0.0, 0.0, 0.0)


Shape = Annotated[Union[BoxShape, SphereShape, CylinderShape, PlaneShape, MeshShape], Field(discriminator="type")]


# ---------------------------------------------------------------- materials
class MaterialOverrides(Spec):
    density: PositiveFloat | None = None
    specific_heat: PositiveFloat | None = None
    conductivity: Annotated[float, Field(ge=0)] | None = None
    melting_point_c: float | None = None
    flash_point_c: float | None = None
    latent_heat: Annotated[float, Field(ge=0)] | None = None
    emissivity: Annotated[float, Field(ge=0, le=1)] | None = None
    absorption: Annotated[float, Field(ge=0, le=1)] | None = None
    youngs_modulus: Annotated[float, Field(ge=0)] | None = None
    poisson_ratio: Annotated[float, Field(ge=0, lt=0.5)] | None = None
    viscosity_table: tuple[tuple[float, PositiveFloat], ...] | None = None


class Material(Spec):
    """A resolved material: a preset from materials.toml with the shot's overrides applied."""

    name: str
    description: str = ""
    density: PositiveFloat
    specific_heat: PositiveFloat
    conductivity: Annotated[float, Field(ge=0)]
    melting_point_c: float
    flash_point_c: float
    latent_heat: Annotated[float, Field(ge=0)]
    emissivity: Annotated[float, Field(ge=0, le=1)]
    absorption: Annotated[float, Field(ge=0, le=1)]
    youngs_modulus: Annotated[float, Field(ge=0)]
    poisson_ratio: Annotated[float, Field(ge=0, lt=0.5)]
    viscosity_table: tuple[tuple[float, PositiveFloat], ...]
    sources: tuple[str, ...] = ()

    @field_validator("viscosity_table")
    @classmethod
    def _sorted(cls, v: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...]:
        if len(v) < 1:
            raise ValueError("at least one [temperature_c, viscosity_pa_s] row")
        temps = [t for t, _ in v]
        if temps != sorted(temps) or len(set(temps)) != len(temps):
            raise ValueError("rows sorted by strictly increasing temperature")
        return v

    @model_validator(mode="after")
    def _points(self) -> "Material":
        if self.flash_point_c <= self.melting_point_c:
            raise ValueError("flash_point_c above melting_point_c")
        return self


# ---------------------------------------------------------------- objects and colliders
class ObjectSpec(Spec):
    name: Annotated[str, Field(min_length=1)]
    shape: Shape

    @field_validator("shape")
    @classmethod
    def _volume(cls, v):
        if v.type == "plane":
            raise ValueError("a shape with volume (box, sphere, cylinder, mesh); planes are for colliders")
        return v
    material: str
    material_overrides: MaterialOverrides = MaterialOverrides()
    spacing: Annotated[float, Field(gt=0, le=1.0)]
    temperature_c: Annotated[float, Field(ge=-273.15)] = 20.0
    phase: Literal["auto", "solid", "liquid"] = "auto"  # auto: by temperature vs melting point
    velocity: Vec3 = (0.0, 0.0, 0.0)


class ColliderSpec(Spec):
    name: Annotated[str, Field(min_length=1)]
    shape: Shape
    friction: Annotated[float, Field(ge=0, le=1)] | None = None  # seed eq. 16 alpha; None: the ghost term's
    temperature_c: Annotated[float, Field(ge=-273.15)] = 20.0  # held fixed (a hot plate, a cold table)
    # W/(m K); with [terms.conduction] the collider exchanges heat with touching particles at its
    # fixed temperature (harmonic mean with the particle's k). None: insulated (no exchange).
    conductivity: Annotated[float, Field(gt=0)] | None = None
    spacing: PositiveFloat | None = None  # default: the finest object spacing
    layers: Annotated[int, Field(ge=1, le=8)] | None = None  # default: enough to cover the kernel support


class DomainSpec(Spec):
    min: Vec3
    max: Vec3
    walls: Literal["particles", "none"] = "particles"  # boundary particles on the domain faces
    open_top: bool = True
    periodic: tuple[bool, bool, bool] = (False, False, False)  # periodic axes have no walls

    @model_validator(mode="after")
    def _ordered(self) -> "DomainSpec":
        if any(b <= a for a, b in zip(self.min, self.max)):
            raise ValueError("domain with max > min on every axis")
        return self


# ---------------------------------------------------------------- solver and terms
class WcsphParams(Spec):
    """Seed eq. 10: p = k (rho - rho0), with k = c^2 from the sound speed."""

    sound_speed: PositiveFloat | None = None  # m/s; None: 10 x sqrt(2 g H) of the tallest object
    clamp_negative: bool = True  # negative pressure clamped to zero (no tensile instability)


class DfsphParams(Spec):
    """Divergence-free SPH (Bender & Koschier 2015, 2017): two implicit pressure solvers per step."""

    max_density_error: Annotated[float, Field(gt=0, le=0.1)] = 0.0005  # mean |rho/rho0 - 1| of the density solve
    max_divergence_error: Annotated[float, Field(gt=0, le=1.0)] = 0.001  # mean |drho/dt| dt / rho0 of the divergence solve
    min_iterations: Annotated[int, Field(ge=1, le=100)] = 2  # density solve (SPlisHSPlasH: 2)
    min_divergence_iterations: Annotated[int, Field(ge=1, le=100)] = 1  # divergence solve (SPlisHSPlasH: 1)
    max_iterations: Annotated[int, Field(ge=1, le=10000)] = 100
    divergence_solve: bool = True
    warm_start: bool = True
    cfl: Annotated[float, Field(gt=0, le=1.0)] = 0.5  # dt <= cfl spacing / max |v| (no sound speed)


class SolverSection(Spec):
    scheme: Literal["wcsph", "dfsph"] = "wcsph"
    kernel: Literal["mcg03", "cubic"] = "mcg03"
    support_factor: Annotated[float, Field(ge=1.2, le=4.0)] = 2.0  # kernel support h / spacing
    cfl: Annotated[float, Field(gt=0, le=1.0)] = 0.4
    force_factor: Annotated[float, Field(gt=0, le=1.0)] = 0.25  # dt <= f sqrt(h / |a|max)
    viscous_factor: Annotated[float, Field(gt=0, le=1.0)] = 0.1  # dt <= f rho h^2 / mu
    dt_max: PositiveFloat = 2.0e-3
    dt_min: PositiveFloat = 1.0e-7  # the run stops with a diagnosis below this
    max_speed: PositiveFloat = 100.0  # m/s; faster is a runaway and stops the run
    reorder_every: Annotated[int, Field(ge=0)] = 25  # substeps between cell-order sorts; 0 = never
    max_neighbors: Annotated[int, Field(ge=8, le=512)] = 96
    # heat terms: dt <= f rho c h^2 / k (explicit conduction), and dt <= this many kelvin (of
    # sensible-heat equivalent) divided by the fastest heating or cooling rate
    thermal_factor: Annotated[float, Field(gt=0, le=0.5)] = 0.1
    max_temperature_step: PositiveFloat = 1.0
    gravity: Vec3 = (0.0, -9.81, 0.0)
    wcsph: WcsphParams = WcsphParams()
    dfsph: DfsphParams = DfsphParams()

    @model_validator(mode="after")
    def _dt(self) -> "SolverSection":
        if self.dt_min >= self.dt_max:
            raise ValueError("dt_min below dt_max")
        return self


class GhostTerm(Spec):
    """Ghost SPH (seed section 3.2.2, Schechter & Bridson 2012)."""

    friction: Annotated[float, Field(ge=0, le=1)] = 0.5  # eq. 16 alpha, colliders may override
    air: bool = True  # air ghosts sampled above the free surface
    # particles whose liquid + solid density sum is below this fraction of the rest density are
    # near the free surface and get the air-ghost test (deeper ones have no air in their support)
    air_below: Annotated[float, Field(gt=0, le=2)] = 0.995


class XsphTerm(Spec):
    """XSPH velocity smoothing, seed eq. 14."""

    epsilon: Annotated[float, Field(ge=0, le=1)] = 0.5


class ViscosityTerm(Spec):
    """Viscosity, mu from the material's table at T: explicit force (seed eq. 9 / eq. 29) or an
    implicit solve (matrix-free preconditioned CG); `auto` solves implicitly only in substeps whose
    dt exceeds the explicit diffusion limit."""

    method: Literal["explicit", "implicit", "auto"] = "explicit"
    # explicit: seed eq. 9 kernel Laplacian (default) or Morris et al. 1997; implicit/auto: "morris"
    # (default) or "weiler" (Weiler et al. 2018: conserves angular momentum, but 25 % weak in shear on
    # a lattice-seeded fluid at support 2 spacings, VALIDATION poiseuille_implicit)
    laplacian: Literal["mcg03", "morris", "weiler"] | None = None
    viscosity: PositiveFloat | None = None  # Pa s; overrides the material table when set
    wall_beta_max: Annotated[float, Field(ge=1.0, le=4.0)] = 2.0  # Morris 1997 no-slip extrapolation cap
    tolerance: Annotated[float, Field(gt=0, lt=1)] = 1.0e-4  # implicit: CG relative residual
    max_iterations: Annotated[int, Field(ge=1, le=10000)] = 500  # implicit: CG iterations per substep

    @model_validator(mode="after")
    def _laplacian(self) -> "ViscosityTerm":
        if self.method == "explicit" and self.laplacian == "weiler":
            raise ValueError('laplacian "mcg03" or "morris" with method "explicit" ("weiler" is implicit only)')
        if self.method != "explicit" and self.laplacian == "mcg03":
            raise ValueError('laplacian "weiler" or "morris" with an implicit method')
        return self

    @property
    def operator(self) -> str:
        if self.laplacian is not None:
            return self.laplacian
        return "mcg03" if self.method == "explicit" else "morris"


class ElasticityTerm(Spec):
    """Corotated linear SPH elasticity of solid particles (Becker et al. 2009; Peer et al. 2018),
    E and nu from the material, E fading to 0 over `softening_k` below the melting point."""

    objects: tuple[str, ...] | None = None  # names of the objects it acts on; None: every object
    softening_k: Annotated[float, Field(ge=0)] = 5.0  # E(T) = E0 for T <= Tm - this, linear to 0 at Tm
    damping: Annotated[float, Field(ge=0)] = 0.0  # 1/s, mass-proportional velocity damping of the solid
    anchor: BoxShape | None = None  # solid particles inside this box are held fixed (a clamp)
    # fixed: anchored particles stay put; mirror: a rigid clamp at the anchor face that the solid leaves
    # through, its particles following the odd reflection of the free ones (u(-x) = -u(x) about the face)
    clamp: Literal["fixed", "mirror"] = "fixed"
    youngs_modulus: Annotated[float, Field(ge=0)] | None = None  # Pa; overrides the material
    poisson_ratio: Annotated[float, Field(ge=0, lt=0.5)] | None = None  # overrides the material
    stabilization: Annotated[float, Field(ge=0, le=10)] = 0.1  # zero-energy mode control (Ganzenmueller 2015)
    cfl: Annotated[float, Field(gt=0, le=1.0)] = 0.5  # dt <= cfl spacing / elastic wave speed (0.8 ran stable)


class ConductionTerm(Spec):
    """Heat conduction, seed eqs. 22-25 in the Cleary & Monaghan 1999 form (harmonic mean of k
    across materials; exchange with colliders that set a conductivity)."""

    eta: Annotated[float, Field(gt=0, le=0.5)] = 0.1  # r^2 + (eta h)^2 regularisation (0.01 h^2)


class RadiationTerm(Spec):
    """Radiation from [[heat_sources]] to the particles each source sees, seed eq. 19; visibility
    by a cube depth map rasterised from the particles around each source."""

    resolution: Annotated[int, Field(ge=16, le=2048)] = 256  # texels per cube face side
    splat: Annotated[float, Field(gt=0, le=4.0)] = 1.5  # splat sphere radius, in particle radii
    bias: Annotated[float, Field(ge=0, le=4.0)] = 0.5  # depth tolerance, in particle spacings
    max_splat_texels: Annotated[int, Field(ge=1, le=256)] = 32  # splat radius cap near a source


class EmissionTerm(Spec):
    """Stefan-Boltzmann emission of surface particles to the ambient, seed eqs. 20-21; surface
    particles found with the colour field [MCG03]."""

    ambient_c: Annotated[float, Field(ge=-273.15)] = 20.0
    # "particle": A_i = V_i^(2/3) (1 - c_i) / (1 - c_flat), the share of the surface a particle
    # stands for (a flat face: V^(2/3) each); "seed": A_i = 4 pi h_i^2 (eq. 21 as written)
    area: Literal["particle", "seed"] = "particle"
    surface_threshold: Annotated[float, Field(gt=0, lt=1.0)] = 0.95  # colour c_i below this: surface


class PhaseChangeTerm(Spec):
    """Enthalpy formulation with latent heat: solid -> liquid at the melting point once L is
    absorbed, liquid -> solid once it is released, liquid -> vapour (removed) at the flash point."""

    latent_heat: bool = True  # false: the seed's model (switch phase at T_m, no latent heat)
    evaporate: bool = True  # remove liquid particles that reach the flash point


class TermsSection(Spec):
    radiation: RadiationTerm | None = None
    emission: EmissionTerm | None = None
    conduction: ConductionTerm | None = None
    phase_change: PhaseChangeTerm | None = None
    ghost: GhostTerm | None = None
    xsph: XsphTerm | None = None
    viscosity: ViscosityTerm | None = None
    elasticity: ElasticityTerm | None = None

    def enabled(self) -> list[str]:
        return [name for name in type(self).model_fields if getattr(self, name) is not None]


# ---------------------------------------------------------------- heat sources
class PointHeatSource(Spec):
    """A point source (a flame, a bulb) radiating `power_w` evenly in all directions.

    falloff "inverse_square": irradiance E = P cos(theta) / (4 pi max(d, radius)^2) on the
    particles the source sees, absorbed a E A_i (a: the material's absorption).
    falloff "kernel": the seed's eq. 19, a P W_spiky(d, radius) V_i (nothing beyond `radius`)."""

    name: Annotated[str, Field(min_length=1)]
    type: Literal["point"] = "point"
    position: Vec3
    power_w: PositiveFloat
    radius: PositiveFloat  # effective radius r_s (m)
    falloff: Literal["inverse_square", "kernel"] = "inverse_square"


# ---------------------------------------------------------------- the shot
class Shot(Spec):
    shot: ShotSection
    domain: DomainSpec
    objects: Annotated[tuple[ObjectSpec, ...], Field(min_length=1)]
    colliders: tuple[ColliderSpec, ...] = ()
    heat_sources: tuple[PointHeatSource, ...] = ()
    solver: SolverSection = SolverSection()
    terms: TermsSection = TermsSection()
    render: RenderSpec = RenderSpec()
    export: ExportSpec = ExportSpec()

    @model_validator(mode="after")
    def _heat(self) -> "Shot":
        names = [h.name for h in self.heat_sources]
        if len(set(names)) != len(names):
            raise ValueError("heat_sources with unique names")
        if self.terms.radiation is not None and not self.heat_sources:
            raise ValueError("[terms.radiation] needs at least one [[heat_sources]] entry")
        return self
