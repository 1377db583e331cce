"""One frame's render scene from cache arrays: fluid splats (solid and liquid particles), the
collider surface (meshes from the shot, or boundary particles), the box that shadow cameras cover,
and the flow-control curves to draw over it (from the cache manifest, when [render.controls] shows them)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .anisotropy import yu_turk_ellipsoids
from .collider_meshes import TriangleMesh
from .controls import ControlCurve
from .splat_shapes import interior_mask, render_radii, seed_ellipsoids
from .splats import SplatSet, empty_splats
from .tint import melting_points_k, particle_tint

BOUNDARY = 2
CACHE_ATTRIBUTES = ["position", "velocity", "mass", "radius", "h", "density", "temperature", "phase", "object"]


@dataclass(frozen=True)
class SceneFrame:
    fluid: SplatSet  # every solid and liquid particle: the thickness pass sums them all
    surface: SplatSet  # those that can be seen (interior ones culled): depth, shadow and TSM passes
    interior: SplatSet  # the culled ones (fluid = surface + interior): their thickness at a lower resolution
    boundary: SplatSet  # collider particles drawn as an opaque surface (colliders.mode = "particles")
    meshes: list[TriangleMesh] = field(default_factory=list)  # colliders.mode = "mesh"
    # drawn over the frame (controls.show); guides, not geometry: not in bounds(), cast no shadow
    controls: list[ControlCurve] = field(default_factory=list)

    @property
    def particle_radius(self) -> float:
        """Mean fluid render radius: the unit of filter sizes, depth ranges and biases."""
        return self.fluid.mean_radius() or self.boundary.mean_radius() or 1e-3

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        boxes = [b for b in (self.fluid.bounds(), self.boundary.bounds()) if b is not None]
        boxes += [m.bounds() for m in self.meshes]
        if not boxes:
            return np.full(3, -1.0), np.full(3, 1.0)
        return np.min([b[0] for b in boxes], axis=0), np.max([b[1] for b in boxes], axis=0)


def _subset(arrays: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, np.ndarray]:
    return {k: v[mask] for k, v in arrays.items()}


def fluid_splats(
    arrays: dict[str, np.ndarray], spec, melt_by_object: dict[int, float], shaped: np.ndarray | None = None
) -> SplatSet:
    """Solid and liquid particles as spheres, seed ellipsoids or Yu-Turk ellipsoids; only the
    `shaped` ones (bool; None: all) become ellipsoids, the rest are spheres."""
    if len(arrays["position"]) == 0:
        return empty_splats()
    splat = spec.splats
    radii = render_radii(arrays, splat)
    melt = melting_points_k(arrays["object"], melt_by_object, spec.shading.melting_point_c)
    tint = particle_tint(arrays["phase"], arrays["temperature"].astype("f8"), melt, spec.shading)
    centres, axes = arrays["position"].astype("f4"), None
    if splat.shape == "ellipsoid":
        axes = seed_ellipsoids(arrays, radii, splat, shaped)
    elif splat.shape == "anisotropic":
        centres, axes = yu_turk_ellipsoids(arrays["position"], radii, arrays["h"], splat, shaped)
    return SplatSet(np.ascontiguousarray(centres), radii, tint, axes)


def boundary_splats(arrays: dict[str, np.ndarray], spec, collider_objects: set[int] | None) -> SplatSet:
    """Boundary particles of colliders (domain walls excluded when `collider_objects` is given)."""
    if len(arrays["position"]) == 0:
        return empty_splats()
    keep = (
        np.ones(len(arrays["position"]), bool)
        if collider_objects is None
        else np.isin(arrays["object"], sorted(collider_objects))
    )
    a = _subset(arrays, keep)
    radii = (a["radius"] * spec.colliders.particle_radius_scale).astype("f4")
    tint = np.tile(np.asarray(spec.colliders.color, "f4"), (len(radii), 1))
    return SplatSet(a["position"].astype("f4"), radii, tint)


def build_scene(
    arrays: dict[str, np.ndarray],
    spec,
    *,
    melt_by_object: dict[int, float] | None = None,
    collider_objects: set[int] | None = None,
    meshes: list[TriangleMesh] = (),
    controls: list[ControlCurve] = (),
) -> SceneFrame:
    """`arrays`: cache attributes of one frame (at least CACHE_ATTRIBUTES); `spec`: a RenderSpec;
    `controls`: the cache's control curves (render.controls.control_curves), kept when shown."""
    boundary = arrays["phase"] == BOUNDARY
    fluid_arrays = _subset(arrays, ~boundary)
    visible = None  # every particle may be seen
    if spec.splats.cull_interior and len(fluid_arrays["position"]):
        spacing = float(np.median(fluid_arrays["radius"])) * 2  # the sampling spacing
        visible = ~interior_mask(fluid_arrays["position"], spacing)
    # interior particles only add thickness, the same for a sphere as for its ellipsoid: no shape
    fluid = fluid_splats(fluid_arrays, spec, melt_by_object or {}, shaped=visible)
    surface = fluid if visible is None else fluid.subset(visible)
    interior = empty_splats() if visible is None else fluid.subset(~visible)
    mode = spec.colliders.mode
    walls = (
        boundary_splats(_subset(arrays, boundary), spec, collider_objects) if mode == "particles" else empty_splats()
    )
    shown = list(controls) if spec.controls.show else []
    return SceneFrame(fluid, surface, interior, walls, list(meshes) if mode == "mesh" else [], shown)
