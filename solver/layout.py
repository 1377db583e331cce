"""Particles from the shot: every object sampled on its lattice, collider shells and domain walls
as boundary particles (first, in cell order), masses calibrated so that the lattice's density
is the material's rest density."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from pipeline.cache import CORE_ATTRIBUTES
from pipeline.constants import ZERO_CELSIUS
from pipeline.shot import LoadedShot, ShotError, ShotProblem
from pipeline.shot.budget import seeded_spacing

from .contract import SOLVER_ATTRIBUTES

log = logging.getLogger("tallow")

WALL_TEMPERATURE_K = 293.15  # domain walls sit at 20 °C (insulated: they exchange no heat)


@dataclass
class Layout:
    arrays: dict  # cache attribute -> numpy array, boundary particles first
    n_boundary: int
    objects: list  # manifest objects: [{"name", "kind", "material"}]
    rest_density: list  # per object index
    base_size: list  # per object index: (mass, h, radius) of an unsplit particle (split level 0)
    min_spacing: float
    max_h: float
    collider_meshes: dict  # collider index -> its placed trimesh (mesh colliders only)
    seeded_depth: dict  # object index -> its seeded particles' depth under its surface


def _relaxed(spec, i: int, pts, spacing: float, meshes: dict):
    """Object i's lattice relaxed (solver/relaxation.py), clear of the colliders."""
    from . import relaxation

    obj = spec.objects[i]
    obstacles = [(c.shape, meshes.get(("colliders", k))) for k, c in enumerate(spec.colliders)]
    rng = np.random.default_rng([spec.shot.seed, i])
    return relaxation.relax(pts, spacing, obj.seeding, rng, obj.shape, meshes.get(("objects", i)), obstacles)


def build_layout(shot: LoadedShot, calibrate: bool = True) -> Layout:
    """`calibrate`: the relaxed objects' masses now (without map boundaries); the solver's assembly
    calibrates once itself, after the maps exist (`calibrate_relaxed`)."""
    from . import seeding

    spec = shot.spec
    sol = spec.solver
    objects, rest, base = [], [], []
    # an object seeded pre-split (`split_level` l) has the spacing, mass and kernel size of level l
    ratio = (spec.terms.splitting.children + 1) if spec.terms.splitting is not None else 1
    dyn: list[dict] = []
    seeded_depth: dict[int, np.ndarray] = {}  # each object's particles' depth under its surface
    min_spacing = min(o.spacing for o in spec.objects)
    max_h = sol.support_factor * max(o.spacing for o in spec.objects)
    meshes = {}
    for section, items in (("objects", spec.objects), ("colliders", spec.colliders)):
        for i, item in enumerate(items):
            if item.shape.type == "mesh":
                meshes[(section, i)] = seeding.load_mesh(item.shape, shot.asset(f"{section}[{i}].shape.path"))

    for i, obj in enumerate(spec.objects):
        mat = shot.materials[obj.name]
        level = obj.split_level
        s = seeded_spacing(spec, obj)  # eq. 27: h_l = h / (s + 1)^(l/3), the spacing alike
        pts = seeding.sample_solid(obj.shape, s, meshes.get(("objects", i)), anchor=spec.domain.min)
        for c, col in enumerate(spec.colliders):  # no object particle inside a collider
            if len(pts):
                keep = seeding.signed_distance(col.shape, pts, meshes.get(("colliders", c))) > s / 2
                if not keep.all():
                    log.info(
                        "objects[%d] %r: %d of its %d particles lie within half a spacing of colliders[%d] %r: removed",
                        i,
                        obj.name,
                        int((~keep).sum()),
                        len(keep),
                        c,
                        col.name,
                    )
                pts = pts[keep]
        if len(pts) == 0:
            raise ShotError(
                [
                    ShotProblem(
                        shot.path, f"objects[{i}].shape", f"a shape that holds at least one particle at spacing {s}"
                    )
                ]
            )
        h0 = sol.support_factor * obj.spacing
        mass0 = mat.density / seeding.lattice_density_sum(sol.kernel, obj.spacing, h0)
        h, mass = sol.support_factor * s, mass0 / float(ratio) ** level  # eqs. 26-27
        liquid = obj.phase == "liquid" or (obj.phase == "auto" and obj.temperature_c >= mat.melting_point_c)
        if obj.seeding.method == "relaxed":
            pts = _relaxed(spec, i, pts, s, meshes)
        depth = np.maximum(-seeding.signed_distance(obj.shape, pts, meshes.get(("objects", i))), 0.0)
        seeded_depth[i] = depth
        dyn.append(
            dict(
                position=pts,
                velocity=np.asarray(obj.velocity) + np.cross(obj.angular_velocity, pts - pts.mean(axis=0)),
                mass=mass,
                h=h,
                radius=s / 2,
                temperature=obj.temperature_c + ZERO_CELSIUS,
                phase=1 if liquid else 0,
                split_level=level,
                object=len(objects),
                depth=0.0 if liquid else depth,
            )
        )
        objects.append({"name": obj.name, "kind": "object", "material": mat.name})
        rest.append(mat.density)
        base.append((mass0, h0, obj.spacing / 2))

    ref = spec.objects[0]
    ref_density = shot.materials[ref.name].density
    bnd: list[dict] = []
    for c, col in enumerate(spec.colliders):
        objects.append({"name": col.name, "kind": "collider", "material": ""})
        rest.append(ref_density)
        if col.boundary == "map":  # no particles: solver/collider_map.py
            base.append((ref_density * min_spacing**3, max_h, min_spacing / 2))
            continue
        s = col.spacing or min_spacing
        thickness = (col.layers * s) if col.layers else max_h
        pts = seeding.sample_shell(col.shape, s, thickness, meshes.get(("colliders", c)))
        depth = np.maximum(-seeding.signed_distance(col.shape, pts, meshes.get(("colliders", c))), 0.0)
        bnd.append(
            dict(
                position=pts,
                depth=depth,
                h=sol.support_factor * s,
                radius=s / 2,
                temperature=col.temperature_c + ZERO_CELSIUS,
                object=len(objects) - 1,
                spacing=s,
            )
        )
        base.append((ref_density * s**3, sol.support_factor * s, s / 2))
    if spec.domain.walls == "particles":
        pts = seeding.sample_walls(
            spec.domain.min, spec.domain.max, min_spacing, max_h, spec.domain.open_top, spec.domain.periodic
        )
        bnd.append(
            dict(
                position=pts,
                depth=seeding.outside_distance(spec.domain.min, spec.domain.max, pts, spec.domain.periodic),
                h=sol.support_factor * min_spacing,
                radius=min_spacing / 2,
                temperature=WALL_TEMPERATURE_K,
                object=len(objects),
                spacing=min_spacing,
            )
        )
        objects.append({"name": "domain_walls", "kind": "collider", "material": ""})
        rest.append(ref_density)
        base.append((ref_density * min_spacing**3, sol.support_factor * min_spacing, min_spacing / 2))

    def stack(groups, phase_of, mass_of):
        n = sum(len(g["position"]) for g in groups)
        out = {a.name: np.zeros((n, *a.shape), a.dtype) for a in CORE_ATTRIBUTES + SOLVER_ATTRIBUTES}
        k = 0
        for g in groups:
            m = len(g["position"])
            sl = slice(k, k + m)
            out["position"][sl] = g["position"]
            out["velocity"][sl] = g.get("velocity", 0.0)
            out["mass"][sl] = mass_of(g)
            out["h"][sl] = g["h"]
            out["radius"][sl] = g["radius"]
            out["density"][sl] = rest[g["object"]]
            out["temperature"][sl] = g["temperature"]
            out["phase"][sl] = phase_of(g)
            out["split_level"][sl] = g.get("split_level", 0)
            out["object"][sl] = g["object"]
            out["depth"][sl] = g.get("depth", 0.0)
            k += m
        return out

    d = stack(dyn, lambda g: g["phase"], lambda g: g["mass"])
    b = stack(bnd, lambda g: 2, lambda g: ref_density * g["spacing"] ** 3)
    b = _sort_by_cell(b, max_h)
    arrays = {k: np.concatenate([b[k], d[k]]) for k in d}
    nb = len(b["id"])
    if calibrate:
        _calibrate_relaxed(spec, arrays, nb, rest, seeded_depth)
    arrays["id"] = np.concatenate([np.arange(len(d["id"]), len(d["id"]) + nb), np.arange(len(d["id"]))]).astype(
        np.int64
    )
    return Layout(
        arrays=arrays,
        n_boundary=nb,
        objects=objects,
        rest_density=rest,
        base_size=base,
        min_spacing=min_spacing,
        max_h=max_h,
        collider_meshes={c: m for (section, c), m in meshes.items() if section == "colliders"},
        seeded_depth=seeded_depth,
    )


def _calibrate_relaxed(spec, arrays: dict, n_boundary: int, rest: list, depth: dict, boundary_share=None) -> None:
    """Relaxed objects' masses from their neighbourhoods, boundary and other objects included
    (relaxation.calibrated_masses), once every particle is placed; `boundary_share(x, h)` gives the
    map boundaries' Φ at positions x where the shot has maps."""
    from . import relaxation

    for i, obj in enumerate(spec.objects):
        if obj.seeding.method != "relaxed":
            continue
        mine = n_boundary + np.flatnonzero(arrays["object"][n_boundary:] == i)
        h = float(arrays["h"][mine[0]])
        share = None if boundary_share is None else boundary_share(arrays["position"][mine], h)
        arrays["mass"][mine] = relaxation.calibrated_masses(
            arrays["position"], mine, depth[i], spec.solver.kernel, h, rest[i], share
        )


def calibrate_relaxed(spec, layout: Layout, boundary_share=None) -> None:
    """The relaxed objects' masses of a layout built with `calibrate=False`, with the map
    boundaries' share where the shot has maps (they are built after the layout, from its meshes and
    support): a particle beside a map wall starts at rest density as it does beside wall particles."""
    _calibrate_relaxed(spec, layout.arrays, layout.n_boundary, layout.rest_density, layout.seeded_depth, boundary_share)


def _sort_by_cell(arrays: dict, cell: float) -> dict:
    if len(arrays["id"]) == 0:
        return arrays
    c = np.floor((arrays["position"] - arrays["position"].min(0)) / cell).astype(np.int64)
    order = np.lexsort((c[:, 2], c[:, 1], c[:, 0]))
    return {k: v[order] for k, v in arrays.items()}


def solid_normals(arrays: dict, support: float, period=None) -> np.ndarray:
    """Colour-field normals of every non-liquid particle, per object (each solid on its own)."""
    from .seeding import colour_field_normals

    normals = np.zeros_like(arrays["position"])
    solid = arrays["phase"] != 1
    for obj in np.unique(arrays["object"][solid]):
        idx = np.nonzero(solid & (arrays["object"] == obj))[0]
        normals[idx] = colour_field_normals(arrays["position"][idx].astype(np.float64), support, period)
    return normals.astype(np.float32)
