"""The shot schema: frozen, validated, typed. SI units; keys ending `_c` are °C.

Every section forbids unknown keys. Terms are switched on by their table's presence under
`[terms]` and chosen by string id; each term's parameters live under its own table.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, create_model, field_validator, model_validator

from .base import Celsius, PositiveFloat, Spec, Vec3
from .export import ExportSpec
from .render import RenderSpec
from .shapes import BoxShape, CylinderShape, MeshShape, PlaneShape, Shape, SphereShape  # noqa: F401 (re-exported)
from .terms import TERMS

# rows of a viscosity table; the solver's per-object tables hold this many
# (solver/services/object_tables.py MAX_TABLE_ROWS)
MAX_VISCOSITY_ROWS = 16
ViscosityTable = Annotated[tuple[tuple[Celsius, PositiveFloat], ...], Field(max_length=MAX_VISCOSITY_ROWS)]
# [temperature_c, shear_modulus_pa] rows of the melt's elastic modulus G(T) ([terms.viscoelasticity])
ModulusTable = ViscosityTable


def _increasing_rows(v: tuple[tuple[float, float], ...] | None, what: str):
    """A temperature table: at least one row, rows by strictly increasing temperature."""
    if v is None:
        return v
    if len(v) < 1:
        raise ValueError(f"at least one [temperature_c, {what}] row")
    temps = [t for t, _ in v]
    if temps != sorted(temps) or len(set(temps)) != len(temps):
        raise ValueError("rows sorted by strictly increasing temperature")
    return v


# ---------------------------------------------------------------- [shot]
class ShotSection(Spec):
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$", max_length=80)]
    frames: tuple[int, int] = (1001, 1048)
    fps: Annotated[float, Field(gt=0, le=1000)] = 24.0
    seed: Annotated[int, Field(ge=0)] = 0
    arch: Literal["auto", "cpu", "gpu"] = "auto"
    # the profile this run takes: a [profiles.<name>] table's changes (pipeline/shot/profiles.py)
    profile: Annotated[str, Field(pattern=r"^[A-Za-z0-9_][A-Za-z0-9_-]*$", max_length=40)] | None = None

    @field_validator("frames")
    @classmethod
    def _ordered(cls, v: tuple[int, int]) -> tuple[int, int]:
        if v[1] < v[0]:
            raise ValueError("frame range [start, end] with end >= start")
        if v[0] < 0:
            raise ValueError("non-negative frame numbers")
        return v


# ---------------------------------------------------------------- materials
class MaterialOverrides(Spec):
    density: PositiveFloat | None = None
    specific_heat: PositiveFloat | None = None
    conductivity: Annotated[float, Field(ge=0)] | None = None
    melting_point_c: Celsius | None = None
    flash_point_c: Celsius | None = None
    latent_heat: Annotated[float, Field(ge=0)] | None = None
    emissivity: Annotated[float, Field(ge=0, le=1)] | None = None
    absorption: Annotated[float, Field(ge=0, le=1)] | None = None
    youngs_modulus: Annotated[float, Field(ge=0)] | None = None
    poisson_ratio: Annotated[float, Field(ge=0, lt=0.5)] | None = None
    viscosity_table: ViscosityTable | None = None
    shear_modulus_table: ModulusTable | None = None
    yield_stress: Annotated[float, Field(ge=0)] | None = None
    surface_tension: Annotated[float, Field(gt=0, le=1.0)] | None = None
    contact_angle_deg: Annotated[float, Field(ge=0, lt=180)] | None = None

    @field_validator("viscosity_table", "shear_modulus_table")
    @classmethod
    def _sorted(cls, v, info):
        return _increasing_rows(v, "viscosity_pa_s" if info.field_name == "viscosity_table" else "shear_modulus_pa")


class Material(Spec):
    """A resolved material: a preset from materials.toml with the shot's overrides applied."""

    name: str
    description: str = ""
    density: PositiveFloat
    specific_heat: PositiveFloat
    conductivity: Annotated[float, Field(ge=0)]
    melting_point_c: Celsius
    flash_point_c: Celsius
    latent_heat: Annotated[float, Field(ge=0)]
    emissivity: Annotated[float, Field(ge=0, le=1)]
    absorption: Annotated[float, Field(ge=0, le=1)]
    youngs_modulus: Annotated[float, Field(ge=0)]
    poisson_ratio: Annotated[float, Field(ge=0, lt=0.5)]
    viscosity_table: ViscosityTable  # [temperature_c, viscosity_pa_s] rows
    # the melt's elastic shear modulus G(T), [temperature_c, pa] rows, and the stress above which its
    # Maxwell element flows (0: it flows at any stress); read by [terms.viscoelasticity] only
    shear_modulus_table: ModulusTable | None = None
    yield_stress: Annotated[float, Field(ge=0)] = 0.0
    surface_tension: Annotated[float, Field(gt=0, le=1.0)]  # N/m, of the melt against air
    contact_angle_deg: Annotated[float, Field(ge=0, lt=180)]  # of the melt on the solids it touches
    sources: tuple[str, ...] = ()

    @field_validator("viscosity_table", "shear_modulus_table")
    @classmethod
    def _sorted(cls, v, info):
        return _increasing_rows(v, "viscosity_pa_s" if info.field_name == "viscosity_table" else "shear_modulus_pa")

    @model_validator(mode="after")
    def _points(self) -> Material:
        if self.flash_point_c <= self.melting_point_c:
            raise ValueError(
                f"flash_point_c above melting_point_c (got {self.flash_point_c:g} <= {self.melting_point_c:g})"
            )
        return self


# ---------------------------------------------------------------- objects and colliders
class SeedingSpec(Spec):
    """How an object's particles are placed: on the cubic lattice of its spacing (exact volume, the
    validation cases' choice), or relaxed into an irregular arrangement with the lattice's count
    (no particle rows or columns for a render to show; solver/relaxation.py)."""

    method: Literal["lattice", "relaxed"] = "lattice"
    iterations: Annotated[int, Field(ge=1, le=500)] = 40  # relaxed: repulsion iterations
    # relaxed: the start, as many points drawn uniformly in the shape (the relaxation settles them
    # into an amorphous, blue-noise packing) or the lattice (a jittered lattice relaxes back towards it)
    start: Literal["random", "lattice"] = "random"
    jitter: Annotated[float, Field(ge=0, le=1)] = 0.0  # relaxed: a uniform jitter of the start, in spacings
    reach: Annotated[float, Field(ge=1.0, le=3.0)] = (
        2.0  # relaxed: repulsion range, in spacings (the support: even SPH density)
    )
    step: Annotated[float, Field(gt=0, le=1.0)] = 0.3  # relaxed: move per unit of repulsion, in spacings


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
    temperature_c: Celsius = 20.0
    phase: Literal["auto", "solid", "liquid"] = "auto"  # auto: by temperature vs melting point
    velocity: Vec3 = (0.0, 0.0, 0.0)
    angular_velocity: Vec3 = (0.0, 0.0, 0.0)  # rad/s, a rigid spin about the object's centroid
    # seeded as if split this many times (seed eqs. 26-27: finer spacing, lighter, smaller kernel);
    # needs [terms.splitting], at most its max_level
    split_level: Annotated[int, Field(ge=0, le=6)] = 0
    seeding: SeedingSpec = SeedingSpec()


class ColliderSpec(Spec):
    name: Annotated[str, Field(min_length=1)]
    shape: Shape
    friction: Annotated[float, Field(ge=0, le=1)] | None = None  # seed eq. 16 alpha; None: the ghost term's
    temperature_c: Celsius = 20.0  # held fixed (a hot plate, a cold table)
    # W/(m K); with [terms.conduction] the collider exchanges heat with touching particles at its
    # fixed temperature (harmonic mean with the particle's k). None: insulated (no exchange).
    conductivity: Annotated[float, Field(gt=0)] | None = None
    spacing: PositiveFloat | None = None  # default: the finest object spacing
    layers: Annotated[int, Field(ge=1, le=8)] | None = None  # default: enough to cover the kernel support
    # boundary particles (a shell), or a volume map sampled from the shape's signed distance
    # (no particles: pressure, contact and the viscous drag with `friction`; solver/collider_map.py)
    boundary: Literal["particles", "map"] = "particles"


class DomainSpec(Spec):
    min: Vec3
    max: Vec3
    # the domain faces: boundary particles, a closed-form map of the box (no particles: insulated
    # walls that give pressure, contact and the viscous drag, solver/wall_map.py) or none
    walls: Literal["particles", "map", "none"] = "particles"
    open_top: bool = True
    periodic: tuple[bool, bool, bool] = (False, False, False)  # periodic axes have no walls
    # a dynamic particle that leaves the domain (past the neighbour grid's margin of two kernel
    # supports beyond each non-periodic face): removed and counted, or the run stops with a diagnosis
    outside: Literal["remove", "stop"] = "remove"

    @model_validator(mode="after")
    def _ordered(self) -> DomainSpec:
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
    max_divergence_error: Annotated[float, Field(gt=0, le=1.0)] = (
        0.001  # mean |drho/dt| dt / rho0 of the divergence solve
    )
    min_iterations: Annotated[int, Field(ge=1, le=100)] = 2  # density solve (SPlisHSPlasH: 2)
    min_divergence_iterations: Annotated[int, Field(ge=1, le=100)] = 1  # divergence solve (SPlisHSPlasH: 1)
    max_iterations: Annotated[int, Field(ge=1, le=10000)] = 100
    divergence_solve: bool = True
    warm_start: bool = True
    cfl: Annotated[float, Field(gt=0, le=1.0)] = 0.5  # dt <= cfl spacing / max |v| (no sound speed)
    # α_i at most this × a full neighbourhood's at the particle's kernel size: a liquid particle among
    # solids or at their kernel tails has a tiny gradient sum, and its Newton step would throw it
    max_factor_ratio: Annotated[float, Field(ge=1.0)] = 4.0


# the skin where it pays (docs/benchmarks.md, "A Verlet skin"): WCSPH's sound-bound substeps move a
# particle ~1/50 of h, so a skin of h/5 serves several substeps per search; DFSPH's CFL-bound ones
# move it 0.2 h, and the skin's extra pairs would cost every solver iteration
VERLET_SKIN_AUTO = {"wcsph": 0.2, "dfsph": 0.0}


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
    # neighbour lists for h + skin h_max, filtered each substep and searched again when a particle
    # has moved skin h_max / 2 (solver/neighbors.py); 0 = a cell search every substep; "auto": the
    # scheme's (VERLET_SKIN_AUTO)
    verlet_skin: Annotated[float, Field(ge=0.0, le=1.0)] | Literal["auto"] = "auto"
    max_neighbors: Annotated[int, Field(ge=8, le=512)] = 96
    # heat terms: dt <= f rho c h^2 / k (explicit conduction), and dt <= this many kelvin (of
    # sensible-heat equivalent) divided by the fastest heating or cooling rate
    thermal_factor: Annotated[float, Field(gt=0, le=0.5)] = 0.1
    max_temperature_step: PositiveFloat = 1.0
    # "substep": the heat terms run every substep; "own": on heat steps of their own, each as long
    # as the heat limits (conduction, heating) and the frame allow, spanning several flow substeps
    # (heat changes on a slower time scale than the melt moves)
    heat_step: Literal["substep", "own"] = "substep"
    # where the particle loops run on a CPU: "inline" on the launching thread (no thread-pool
    # hand-off per loop), "pool" on Taichi's threads, "auto" inline for small shots (solver/loops.py)
    loops: Literal["auto", "inline", "pool"] = "auto"
    gravity: Vec3 = (0.0, -9.81, 0.0)
    wcsph: WcsphParams = WcsphParams()
    dfsph: DfsphParams = DfsphParams()

    @property
    def skin(self) -> float:
        """The Verlet skin as a fraction of the largest support, "auto" resolved."""
        return VERLET_SKIN_AUTO[self.scheme] if self.verlet_skin == "auto" else float(self.verlet_skin)

    @model_validator(mode="after")
    def _dt(self) -> SolverSection:
        if self.dt_min >= self.dt_max:
            raise ValueError("dt_min below dt_max")
        return self


class _TermsBase(Spec):
    def enabled(self) -> list[str]:
        return [name for name in type(self).model_fields if getattr(self, name) is not None]


# [terms]: one optional table per term of the registry, each term's own parameter model
TermsSection = create_model(
    "TermsSection",
    __base__=_TermsBase,
    __doc__="A term is on when its [terms.<id>] table is present.",
    **{name: (entry.params | None, None) for name, entry in TERMS.items()},
)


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
    def _heat(self) -> Shot:
        names = [h.name for h in self.heat_sources]
        if len(set(names)) != len(names):
            raise ValueError("heat_sources with unique names")
        if self.terms.radiation is not None and not self.heat_sources:
            raise ValueError("[terms.radiation] needs at least one [[heat_sources]] entry")
        return self
