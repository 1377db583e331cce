"""Preflight: the set-up rules of `tallow run`, applied before anything is written or allocated.

`tallow check` and `tallow run` both call `preflight(shot)` after `load_shot`, so a shot that
check passes is one run accepts, and a refused run leaves nothing behind (not a log folder).
Taichi-free: it samples with `solver.seeding` (numpy; trimesh for mesh shapes) the way
`solver.layout.build_layout` does, and sizes the set-up with `pipeline.shot.budget`.

What it adds to `load_shot`, which sees the spec only:
- mesh files: that they load, have faces, are watertight and enclose a positive volume;
- mesh objects inside the domain, and meshes in the particle, lattice and grid estimates;
- every object holds at least one particle at its spacing, and not all of them inside colliders
  (solver/layout.py drops object particles within half a spacing of a collider, and logs how many);
- no two objects overlap: an object with a particle inside another object's shape is refused,
  naming both (touching is fine; two objects' particles in one place would start the run at twice
  the rest density there).

`check_shot` is what `tallow check` runs: `load_shot` and `preflight` on the shot as the command
line chooses it, and again on every other `[profiles.<name>]` of the file, so that a profile
holding NaN, inf or a string is refused at check time, not when that profile first runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from .shot import LoadedShot, ShotError, ShotProblem, budget, load_shot
from .shot.load import placement_problems
from .shot.overrides import Override
from .shot.profiles import other_profiles


@dataclass(frozen=True)
class Preflight:
    """A shot that passed: its set-up estimate and its loaded, placed meshes."""

    estimate: budget.Estimate
    meshes: dict = field(repr=False, default_factory=dict)  # key path -> placed trimesh


def preflight(shot: LoadedShot) -> Preflight:
    """Raise ShotError (every problem, file and key named) for a shot `run` would refuse at set-up."""
    spec, path = shot.spec, shot.path
    meshes, problems = _load_meshes(shot)
    if problems:
        raise ShotError(problems)
    stats = {key: _stats(mesh) for key, mesh in meshes.items()}
    problems += placement_problems(path, spec, {k: (s.lo, s.hi) for k, s in stats.items()})
    est = budget.estimate(spec, stats)
    problems += budget.problems(path, spec, est)
    if problems:  # nothing is sampled for a shot that is out of its domain or too large
        raise ShotError(problems)
    problems += _seeding_problems(shot, meshes)
    problems += _overlap_problems(shot, meshes)
    problems += _motion_problems(path, spec, shot.materials)
    if problems:
        raise ShotError(problems)
    return Preflight(est, meshes)


def check_shot(path: Path, overrides=()) -> tuple[LoadedShot | None, list[ShotProblem]]:
    """The shot as `overrides` choose it, loaded and preflighted, and every problem found in it and
    in each of the file's other profiles (each applied, then `--set`, then validated the same way).
    A problem a profile brings names the profile: its own entries by their `profiles.<name>."key"`,
    any other with "(with profiles.<name>)" after the key. None for the shot when it is refused."""
    import tomllib

    shot, problems = None, []
    try:
        shot = load_shot(path, overrides)
        preflight(shot)
    except ShotError as exc:
        shot, problems = None, list(exc.problems)
    try:
        with Path(path).open("rb") as f:
            raw = tomllib.load(f)
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return shot, problems  # the load above has said what is wrong with the file
    seen = {(p.key, p.expected, p.got) for p in problems}
    variants = [
        (f"profiles.{name}", [*overrides, Override(("shot", "profile"), name, name, origin="profile")])
        for name in other_profiles(raw, overrides)
    ]
    unchosen = [ov for ov in overrides if ov.key != ("shot", "profile")]
    if len(unchosen) < len(overrides) and other_profiles(raw, unchosen) != other_profiles(raw, overrides):
        variants.append(("the file's own profile", unchosen))  # --profile chose one: the tables as written too
    for label, variant in variants:
        try:
            preflight(load_shot(path, variant))
        except ShotError as exc:
            for p in exc.problems:
                if (p.key, p.expected, p.got) in seen:
                    continue  # the shot's own problem, already reported
                seen.add((p.key, p.expected, p.got))
                key = p.key if f"{label}." in p.key else f"{p.key} (with {label})"
                problems.append(ShotProblem(p.file, key, p.expected, p.got))
    return (shot if not problems else None), problems


# ---------------------------------------------------------------- meshes
def _load_meshes(shot: LoadedShot) -> tuple[dict, list[ShotProblem]]:
    from solver import seeding

    meshes, problems = {}, []
    for section, items in (("objects", shot.spec.objects), ("colliders", shot.spec.colliders)):
        for i, item in enumerate(items):
            if item.shape.type != "mesh":
                continue
            key = f"{section}[{i}].shape.path"
            file = shot.asset(key)
            try:
                mesh = seeding.read_mesh(file)
            except Exception as exc:  # trimesh raises what its parsers raise: any of them is a bad file
                problems.append(ShotProblem(shot.path, key, f"a mesh file that loads ({file})", _why(exc)))
                continue
            problem = _mesh_problem(mesh)
            if problem is not None:
                problems.append(ShotProblem(shot.path, key, f"{problem[0]} ({file})", problem[1]))
                continue
            meshes[key] = seeding.place_mesh(item.shape, mesh)
    return meshes, problems


def _mesh_problem(mesh) -> tuple[str, str] | None:
    import numpy as np

    if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
        return "a mesh with faces", "no faces in the file"
    if not np.all(np.isfinite(mesh.vertices)):
        return "a mesh with finite vertex coordinates", "NaN or inf vertices"
    if not mesh.is_watertight:
        open_edges = _open_edges(mesh)
        return "a watertight mesh (closed surface)", f"{open_edges} open edges" if open_edges else "not watertight"
    if not mesh.volume > 0:
        return "a mesh enclosing a volume, faces facing out", f"volume {float(mesh.volume):.3g} m^3"
    return None


def _open_edges(mesh) -> int:
    try:
        from trimesh import grouping

        return len(grouping.group_rows(mesh.edges_sorted, require_count=1))
    except Exception:  # only for the message
        return 0


def _why(exc: Exception) -> str:
    text = f"{type(exc).__name__}: {exc}"
    return text if len(text) <= 120 else text[:117] + "..."


def _stats(mesh) -> budget.MeshStats:
    lo, hi = mesh.bounds
    return budget.MeshStats(
        tuple(float(v) for v in lo), tuple(float(v) for v in hi), float(mesh.volume), float(mesh.area)
    )


# ---------------------------------------------------------------- seeding (as solver/layout.py)
def _seeding_problems(shot: LoadedShot, meshes: dict) -> list[ShotProblem]:
    from solver import seeding

    spec, problems = shot.spec, []
    for i, obj in enumerate(spec.objects):
        s = budget.seeded_spacing(spec, obj)
        inside, kept, hit = 0, 0, set()
        for pts in seeding.solid_chunks(obj.shape, s, meshes.get(f"objects[{i}].shape.path"), anchor=spec.domain.min):
            inside += len(pts)
            for c, col in enumerate(spec.colliders):
                if len(pts):
                    keep = seeding.signed_distance(col.shape, pts, meshes.get(f"colliders[{c}].shape.path")) > s / 2
                    if not keep.all():
                        hit.add(c)
                    pts = pts[keep]
            kept += len(pts)
            if kept:
                break
        if inside == 0:
            problems.append(
                ShotProblem(
                    shot.path,
                    f"objects[{i}].shape",
                    f"a shape that holds at least one particle at spacing {s:g} m",
                    f"{_size(obj.shape, meshes.get(f'objects[{i}].shape.path'))}, no lattice point inside",
                )
            )
        elif kept == 0:
            names = ", ".join(f"colliders[{c}] {spec.colliders[c].name!r}" for c in sorted(hit))
            problems.append(
                ShotProblem(
                    shot.path,
                    f"objects[{i}].shape",
                    "an object not entirely inside colliders (its particles within half a spacing of a "
                    "collider are dropped)",
                    f"all {inside:,} of its particles at spacing {s:g} m lie in {names}",
                )
            )
    return problems


def _overlap_problems(shot: LoadedShot, meshes: dict) -> list[ShotProblem]:
    """Objects that overlap: the lattice points of each object (as solver/layout.py seeds them) that
    lie inside another object's shape; each pair reported once, on the later object's key."""
    from solver import seeding

    spec, problems = shot.spec, []
    objs = spec.objects
    if len(objs) < 2:
        return problems
    inside = [[0] * len(objs) for _ in objs]  # inside[j][i]: particles of object j inside object i
    totals, spacings = [], []
    for j, obj in enumerate(objs):
        s = budget.seeded_spacing(spec, obj)
        total = 0
        for pts in seeding.solid_chunks(obj.shape, s, meshes.get(f"objects[{j}].shape.path"), anchor=spec.domain.min):
            total += len(pts)
            for i, other in enumerate(objs):
                if i != j and len(pts):
                    sd = seeding.signed_distance(other.shape, pts, meshes.get(f"objects[{i}].shape.path"))
                    inside[j][i] += int((sd < -1e-9).sum())
        totals.append(total)
        spacings.append(s)
    for j in range(len(objs)):
        for i in range(j):
            a, b = (j, i) if inside[j][i] or not inside[i][j] else (i, j)  # a's particles inside b
            if not inside[a][b]:
                continue
            problems.append(
                ShotProblem(
                    shot.path,
                    f"objects[{j}].shape",
                    f"an object apart from objects[{i}] {objs[i].name!r} (objects may touch, not overlap: "
                    "move or shrink one of them, or make the inner one a collider)",
                    f"{inside[a][b]:,} of the {totals[a]:,} particles of objects[{a}] {objs[a].name!r} at spacing "
                    f"{spacings[a]:g} m lie inside objects[{b}] {objs[b].name!r}",
                )
            )
    return problems


def _size(shape, mesh) -> str:
    from solver import seeding

    lo, hi = seeding.bounds(shape, mesh)
    return "bounds " + " x ".join(f"{float(h - l):.3g}" for l, h in zip(lo, hi)) + " m"


# ---------------------------------------------------------------- motion
def _motion_problems(path: Path, spec, materials: dict) -> list[ShotProblem]:
    """What the first substep would refuse: a runaway start, a WCSPH sound speed it cannot derive."""
    problems: list[ShotProblem] = []
    sol = spec.solver
    for i, obj in enumerate(spec.objects):
        speed = math.sqrt(sum(v * v for v in obj.velocity))
        if speed > sol.max_speed:  # the first substep would stop the run as a runaway
            problems.append(
                ShotProblem(
                    path,
                    f"objects[{i}].velocity",
                    f"a speed at most solver.max_speed ({sol.max_speed:g} m/s)",
                    f"{speed:g} m/s",
                )
            )
    # solver/schemes/wcsph.py: without a sound speed it is 10 x the fastest speed the shot can reach,
    # sqrt(2 g H) of its liquid (every object's when it may melt) or its fastest initial speed
    if sol.scheme != "wcsph" or sol.wcsph.sound_speed is not None:
        return problems
    melt = spec.terms.phase_change is not None
    liquid = any(
        melt
        or o.phase == "liquid"
        or (o.phase == "auto" and o.name in materials and o.temperature_c >= materials[o.name].melting_point_c)
        for o in spec.objects
    )
    gravity = any(g != 0 for g in sol.gravity)
    moving = any(v != 0 for o in spec.objects for v in o.velocity)
    if not moving and not (gravity and liquid):
        problems.append(
            ShotProblem(
                path,
                "solver.wcsph.sound_speed",
                "a sound speed in m/s (no gravity on a liquid and no initial speed to derive it from)",
            )
        )
    return problems
