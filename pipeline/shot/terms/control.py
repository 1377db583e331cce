"""[terms.path_control] and [terms.shape_control]: the curves an artist draws to say where the melt
runs and what shape it sets in (seed section 3.5, eqs. 30-37, figs. 15-19).

A curve is a polyline given inline (`points`) or read from a file (`file`, relative to the shot:
a USD layer with a `BasisCurves` prim named by `prim`, or an OBJ with `l` polyline records),
optionally moved onto the surface of an object or collider (`project_onto`) and resampled into
nodes `node_spacing` apart. Forces are accelerations (m/s²), so that one setting steers particles
of any mass and split level alike.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from ..base import PositiveFloat, Spec, Vec3

CURVE_SUFFIXES = (".usda", ".usdc", ".usd", ".obj")


def unique_names(model, curves, what: str):
    names = [c.name for c in curves]
    if len(set(names)) != len(names):
        raise ValueError(f"{what} with unique names")
    return model


class CurveSource(Spec):
    """Where a curve comes from, and how it becomes nodes."""

    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")]  # a USD prim name too
    points: Annotated[tuple[Vec3, ...], Field(min_length=2)] | None = None  # m, world space, Y up
    file: str | None = None  # relative to the shot file (.usda/.usdc/.usd or .obj)
    prim: str | None = None  # USD: the BasisCurves prim's path; OBJ: the `o`/`g` name (None: the first)
    curve: Annotated[int, Field(ge=0)] = 0  # which curve of a BasisCurves prim or of the OBJ's polylines
    project_onto: str | None = None  # name of an object or collider: nodes moved onto its surface
    node_spacing: PositiveFloat | None = None  # m between resampled nodes; None: the finest object spacing

    @model_validator(mode="after")
    def _one_source(self):
        if (self.points is None) == (self.file is None):
            raise ValueError("exactly one of `points` (inline polyline) or `file` (a .usda/.usdc/.usd/.obj curve)")
        if self.prim is not None and self.file is None:
            raise ValueError("`prim` only with `file`")
        return self


class HeatModulation(Spec):
    """Fig. 17: the heat absorption coefficient δ (the material's `absorption`) raised around the path's
    first node by a Gaussian, so that melting begins there: δ' = δ (1 + gain exp(−d² / (2 σ²)))."""

    gain: Annotated[float, Field(ge=0.0, le=100.0)] = 3.0
    sigma: PositiveFloat | None = None  # m; None: the path's influence range R


class PathSpec(CurveSource):
    """A flow path (seed §3.5.1): control particles within `influence` R of a node are attracted to the
    path (eq. 30, −V_a sin θ) and pushed along it (eq. 31, V_b W(d, R)), weighted (eq. 32) and scaled by
    the feedback weight W_p = k_p (1 − cos θ_p) (eqs. 33-35) against the fluid's own force."""

    influence: PositiveFloat | None = None  # R (m); None: 4 × the node spacing
    attraction: Annotated[float, Field(ge=0.0, le=1.0e4)] = 20.0  # W_a (m/s²)
    velocity: Annotated[float, Field(ge=0.0, le=1.0e4)] = 10.0  # W_v (m/s²)
    feedback: Annotated[float, Field(ge=0.0, le=10.0)] = 1.0  # k_p; 0: no feedback (W_p = 1)
    heat: HeatModulation | None = None  # fig. 17; absent: the absorption is left alone


class PathControlParams(Spec):
    """Path control (seed §3.5.1): a sampled subset of the particles, the control particles, steer
    the melt along each path; their neighbours follow through pressure and viscosity."""

    # share of the dynamic particles sampled as control particles at the start (seeded, reproducible)
    control_fraction: Annotated[float, Field(gt=0.0, le=1.0)] = 0.25
    # m/s²: control particles draw their liquid neighbours towards themselves, a cohesion that beads
    # thin melt into droplets (seed §3.5: "we also utilize the attraction force to enhance small
    # droplet formation"); 0: off
    droplet_attraction: Annotated[float, Field(ge=0.0, le=1.0e4)] = 0.0
    paths: Annotated[tuple[PathSpec, ...], Field(min_length=1)]

    @model_validator(mode="after")
    def _names(self):
        return unique_names(self, self.paths, "paths")


class ContourSpec(CurveSource):
    """A shape contour (seed §3.5.2): each node pushes particles within `inner` h₁ along its repulsion
    direction (the surface normal × the direction to the next node, fig. 18; eq. 37) and pulls those
    between `inner` and `outer` h₂ towards itself (eq. 36). Drawn counter-clockwise seen from the
    surface normal's side, the repulsion points into the region."""

    closed: bool = True  # the last node joins the first
    inner: PositiveFloat | None = None  # h₁ (m); None: 2 × the node spacing
    outer: PositiveFloat | None = None  # h₂ (m); None: 3 × inner
    attraction: Annotated[float, Field(ge=0.0, le=1.0e4)] = 5.0  # C_Sa (m/s²)
    repulsion: Annotated[float, Field(ge=0.0, le=1.0e4)] = 40.0  # C_Sr (m/s²)
    # the region's particles cool towards setting: K/s of sensible heat taken while they are above
    # `set_margin_k` below their melting point
    cooling_rate: Annotated[float, Field(ge=0.0, le=1.0e5)] = 0.0
    set_margin_k: Annotated[float, Field(ge=0.0, le=100.0)] = 2.0
    up: Vec3 | None = None  # the surface normal when there is no `project_onto` surface (None: +Y)

    @model_validator(mode="after")
    def _ranges(self):
        if self.inner is not None and self.outer is not None and self.outer <= self.inner:
            raise ValueError("`outer` (h₂) larger than `inner` (h₁)")
        return self


class ShapeControlParams(Spec):
    """Shape control (seed §3.5.2): every liquid particle within a contour node's ranges feels it."""

    contours: Annotated[tuple[ContourSpec, ...], Field(min_length=1)]

    @model_validator(mode="after")
    def _names(self):
        return unique_names(self, self.contours, "contours")
