"""Shot file -> validated, frozen spec. Nothing downstream runs before this returns."""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
import typing
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from pydantic import BaseModel, ValidationError

from . import budget
from . import curves as curve_io
from .budget import MAX_PARTICLES  # noqa: F401  (re-exported: the limit lives with the estimate)
from .errors import ShotError, ShotProblem
from .model import Material, MaterialOverrides, ObjectSpec, Shot
from .overrides import Override, apply_overrides, mark_overridden
from .profiles import apply_profile
from .terms.control import CURVE_SUFFIXES

if typing.TYPE_CHECKING:  # numpy is imported where it is used: `tallow check` stays light
    import numpy as np

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb")
MATERIALS_FILE = Path(__file__).with_name("materials.toml")


@dataclass(frozen=True)
class LoadedShot:
    """A validated shot: the spec, where it came from, resolved materials and assets."""

    path: Path
    spec: Shot
    materials: dict[str, Material] = field(repr=False)  # object name -> resolved material
    assets: dict[str, Path] = field(repr=False)  # key path -> absolute asset path
    hash: str = ""
    profile: str | None = None  # the [profiles.<name>] whose changes this shot took, if any

    @property
    def name(self) -> str:
        return self.spec.shot.name

    @property
    def run_name(self) -> str:
        """The default run folder's name: the shot's, with a profile's name after it (candle-preview)."""
        return self.name if self.profile is None else f"{self.name}-{self.profile}"

    def asset(self, key: str) -> Path:
        return self.assets[key]


@lru_cache(maxsize=1)
def material_presets() -> dict[str, dict]:
    with MATERIALS_FILE.open("rb") as f:
        return tomllib.load(f)


def resolve_material(name: str, overrides: MaterialOverrides) -> Material:
    preset = dict(material_presets()[name])
    preset.update({k: v for k, v in overrides.model_dump().items() if v is not None})
    return Material.model_validate(_tuplify({"name": name, **preset}))


def load_shot(path: str | Path, overrides: typing.Sequence[Override] = ()) -> LoadedShot:
    """The shot file, with `overrides` (`--set`, pipeline/shot/overrides.py) applied to its raw
    document, validated; ShotError naming file and key (and the --set a bad value came from)."""
    try:
        return _load(Path(path), tuple(overrides))
    except ShotError as exc:
        raise mark_overridden(exc, overrides) from None


def _load(path: Path, overrides: tuple[Override, ...]) -> LoadedShot:
    if not path.is_file():
        raise ShotError([ShotProblem(path, "", "an existing shot file (.toml)")])
    try:
        with path.open("rb") as f:
            raw = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ShotError([ShotProblem(path, "", f"valid TOML: {exc}")]) from None
    except UnicodeDecodeError:
        raise ShotError([ShotProblem(path, "", "a UTF-8 text file")]) from None
    raw, profiled = apply_profile(raw, overrides, path)
    raw = apply_overrides(raw, overrides, path)
    try:
        spec = Shot.model_validate(_tuplify(raw))
    except ValidationError as exc:
        error = ShotError([_problem(path, e) for e in _root_causes(exc.errors())])
        raise mark_overridden(error, profiled) from None

    problems: list[ShotProblem] = []
    _check_names(path, spec, problems)
    materials = _materials(path, spec, problems)
    assets = _assets(path, spec, problems)
    _curves(path, spec, problems, assets)
    problems += placement_problems(path, spec)
    _check_terms(path, spec, problems)
    _check_viscoelasticity(path, spec, materials, problems)
    if not problems:  # meshes count as empty here; the preflight counts them (pipeline/preflight.py)
        problems += budget.problems(path, spec, budget.estimate(spec))
    if problems:
        raise mark_overridden(ShotError(problems), profiled)
    return LoadedShot(
        path=path.resolve(),
        spec=spec,
        materials=materials,
        assets=assets,
        hash=_hash(spec, assets),
        profile=spec.shot.profile if profiled else None,
    )


# ---------------------------------------------------------------- cross-checks
def _materials(path: Path, spec: Shot, problems: list[ShotProblem]) -> dict[str, Material]:
    presets = material_presets()
    out: dict[str, Material] = {}
    for i, obj in enumerate(spec.objects):
        if obj.material not in presets:
            problems.append(
                ShotProblem(path, f"objects[{i}].material", f"one of {sorted(presets)}", repr(obj.material))
            )
            continue
        try:
            out[obj.name] = resolve_material(obj.material, obj.material_overrides)
        except ValidationError as exc:  # the preset with the overrides applied (e.g. flash <= melting point)
            for e in exc.errors():
                problems.append(_problem(path, e, prefix=("objects", i, "material_overrides")))
    return out


def _assets(path: Path, spec: Shot, problems: list[ShotProblem]) -> dict[str, Path]:
    assets: dict[str, Path] = {}
    for section, items in (("objects", spec.objects), ("colliders", spec.colliders)):
        for i, item in enumerate(items):
            if item.shape.type != "mesh":
                continue
            key = f"{section}[{i}].shape.path"
            p = (path.parent / item.shape.path).resolve()
            if p.suffix.lower() not in MESH_SUFFIXES:
                problems.append(ShotProblem(path, key, f"a mesh file ending in {MESH_SUFFIXES}", repr(item.shape.path)))
            elif not p.is_file():
                problems.append(
                    ShotProblem(path, key, f"an existing file relative to the shot ({p})", repr(item.shape.path))
                )
            else:
                assets[key] = p
    return assets


def _curves(path: Path, spec: Shot, problems: list[ShotProblem], assets: dict[str, Path]) -> None:
    """Every flow-control curve read once, as the solver will read it (pipeline/shot/curves.py):
    a curve that is missing, unreadable, outside the domain or projected onto nothing is refused
    here, naming its key, rather than minutes into a run. Curve files join `assets` under
    `<prefix>.file`, so that editing a curve changes the shot hash."""
    surfaces = [o.name for o in spec.objects] + [c.name for c in spec.colliders]
    seen: dict[str, str] = {}
    for prefix, _kind, source in curve_io.control_curves(spec):
        if source.name in seen:
            problems.append(
                ShotProblem(
                    path,
                    f"{prefix}.name",
                    f"a name unique among paths and contours (also {seen[source.name]})",
                    repr(source.name),
                )
            )
        seen.setdefault(source.name, prefix)
        if source.project_onto is not None and source.project_onto not in surfaces:
            problems.append(
                ShotProblem(
                    path,
                    f"{prefix}.project_onto",
                    f"the name of an object or collider, one of {surfaces}",
                    repr(source.project_onto),
                )
            )
        key = f"{prefix}.points"
        if source.file is not None:
            key = f"{prefix}.file"
            file = curve_io.curve_file(source, path)
            if file.suffix.lower() not in CURVE_SUFFIXES:
                problems.append(ShotProblem(path, key, f"a curve file ending in {CURVE_SUFFIXES}", repr(source.file)))
                continue
            if not file.is_file():
                problems.append(
                    ShotProblem(path, key, f"an existing file relative to the shot ({file})", repr(source.file))
                )
                continue
            assets[key] = file
        try:
            pts = curve_io.read_polyline(source, path)
        except curve_io.CurveReadError as exc:
            problems.append(ShotProblem(path, f"{prefix}.{exc.key_suffix}", exc.expected, exc.got))
            continue
        closed = getattr(source, "closed", False)
        if not curve_io.polyline_length(pts, closed) > 0:
            problems.append(
                ShotProblem(path, key, "a curve of non-zero length", f"{len(pts)} points, all at one place")
            )
        _curve_in_domain(path, spec, key, pts, problems)


def _curve_in_domain(path: Path, spec: Shot, key: str, pts, problems: list[ShotProblem]) -> None:
    import numpy as np

    lo, hi = np.array(spec.domain.min), np.array(spec.domain.max)
    outside = ((pts < lo - 1e-9) | (pts > hi + 1e-9)).any(axis=1)
    if outside.any():
        k = int(np.argmax(outside))
        problems.append(
            ShotProblem(
                path,
                key,
                f"curve points inside the domain {list(spec.domain.min)}..{list(spec.domain.max)}",
                f"point {k} at {[_round(v) for v in pts[k]]}"
                + (f", {int(outside.sum())} outside" if outside.sum() > 1 else ""),
            )
        )


def shape_bounds(shape) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
    """Axis-aligned bounds of a primitive after its rotation; None for meshes (known after loading)."""
    import numpy as np

    if shape.type == "box":
        lo, hi = np.array(shape.min), np.array(shape.max)
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        c = (lo + hi) / 2
        pts = (corners - c) @ rotation_matrix(shape.rotate_deg).T + c
        return tuple(pts.min(0)), tuple(pts.max(0))
    if shape.type == "sphere":
        c, r = np.array(shape.center), shape.radius
        return tuple(c - r), tuple(c + r)
    if shape.type == "cylinder":
        axis = {"x": 0, "y": 1, "z": 2}[shape.axis]
        half = np.full(3, shape.radius)
        half[axis] = shape.height / 2
        c = np.array(shape.center)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        pts = corners @ rotation_matrix(shape.rotate_deg).T + c
        return tuple(pts.min(0)), tuple(pts.max(0))
    if shape.type == "plane":
        frame = plane_frame(shape)
        sx, sz = shape.size
        corners = np.array([[a * sx / 2, 0.0, b * sz / 2] for a in (-1, 1) for b in (-1, 1)])
        pts = corners @ frame.T + np.array(shape.point)
        return tuple(pts.min(0)), tuple(pts.max(0))
    return None


def plane_frame(shape) -> np.ndarray:
    """Columns: the plane's local x, y (= normal) and z axes in world space, then rotate_deg."""
    import numpy as np

    n = np.asarray(shape.normal, float)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    tz = np.cross(helper, n)
    tz /= np.linalg.norm(tz)
    tx = np.cross(n, tz)
    return rotation_matrix(shape.rotate_deg) @ np.stack([tx, n, tz], axis=1)


def rotation_matrix(rotate_deg) -> np.ndarray:
    """XYZ Euler angles in degrees -> rotation matrix R = Rz Ry Rx."""
    import numpy as np

    ax, ay, az = (math.radians(a) for a in rotate_deg)
    rx = np.array([[1, 0, 0], [0, math.cos(ax), -math.sin(ax)], [0, math.sin(ax), math.cos(ax)]])
    ry = np.array([[math.cos(ay), 0, math.sin(ay)], [0, 1, 0], [-math.sin(ay), 0, math.cos(ay)]])
    rz = np.array([[math.cos(az), -math.sin(az), 0], [math.sin(az), math.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _check_names(path: Path, spec: Shot, problems: list[ShotProblem]) -> None:
    seen: set[str] = set()
    for section, items in (("objects", spec.objects), ("colliders", spec.colliders)):
        for i, item in enumerate(items):
            if item.name in seen:
                problems.append(
                    ShotProblem(
                        path, f"{section}[{i}].name", "a name unique among objects and colliders", repr(item.name)
                    )
                )
            seen.add(item.name)


def placement_problems(path: Path, spec: Shot, mesh_bounds: dict | None = None) -> list[ShotProblem]:
    """Every object inside the domain. Primitives from their shape; mesh objects from
    `mesh_bounds` (key path of the mesh -> (lo, hi) of the loaded, placed mesh), skipped without."""
    dmin, dmax = spec.domain.min, spec.domain.max
    out = []
    for i, obj in enumerate(spec.objects):
        b = shape_bounds(obj.shape)
        if b is None:
            b = (mesh_bounds or {}).get(f"objects[{i}].shape.path")
        if b is None:
            continue
        lo, hi = b
        if any(lo[a] < dmin[a] - 1e-9 or hi[a] > dmax[a] + 1e-9 for a in range(3)):
            out.append(
                ShotProblem(
                    path,
                    f"objects[{i}].shape",
                    f"an object inside the domain {list(dmin)}..{list(dmax)}",
                    f"bounds {[_round(v) for v in lo]}..{[_round(v) for v in hi]}",
                )
            )
    return out


def _round(v) -> float:
    return round(float(v), 6) if abs(float(v)) < 1e15 else float(f"{float(v):.3g}")


def _check_terms(path: Path, spec: Shot, problems: list[ShotProblem]) -> None:
    """What the solver refuses while it sets up, known from the spec alone."""
    names = [o.name for o in spec.objects]
    elasticity = spec.terms.elasticity
    if elasticity is not None and elasticity.objects is not None:
        for k, name in enumerate(elasticity.objects):
            if name not in names:
                problems.append(
                    ShotProblem(
                        path, f"terms.elasticity.objects[{k}]", f"the name of an object, one of {names}", repr(name)
                    )
                )
    splitting = spec.terms.splitting
    for k, obj in enumerate(spec.objects):
        if obj.split_level and (splitting is None or obj.split_level > splitting.max_level):
            limit = (
                "0 (no [terms.splitting])"
                if splitting is None
                else f"at most terms.splitting.max_level = {splitting.max_level}"
            )
            problems.append(ShotProblem(path, f"objects[{k}].split_level", limit, str(obj.split_level)))
    path_control, shape_control = spec.terms.path_control, spec.terms.shape_control
    for k, p in enumerate(path_control.paths if path_control is not None else ()):
        if p.heat is not None and spec.terms.radiation is None:
            problems.append(
                ShotProblem(
                    path,
                    f"terms.path_control.paths[{k}].heat",
                    "a [terms.radiation] table too (`heat` raises the absorption of radiation)",
                )
            )
    for k, c in enumerate(shape_control.contours if shape_control is not None else ()):
        if c.cooling_rate > 0 and spec.terms.phase_change is None:
            problems.append(
                ShotProblem(
                    path,
                    f"terms.shape_control.contours[{k}].cooling_rate",
                    "0 without [terms.phase_change] (cooling sets the melt: phase change does it)",
                    str(c.cooling_rate),
                )
            )
        phase_change = spec.terms.phase_change
        if c.cooling_rate > 0 and phase_change is not None and c.set_margin_k <= phase_change.set_below:
            problems.append(
                ShotProblem(
                    path,
                    f"terms.shape_control.contours[{k}].set_margin_k",
                    f"more than terms.phase_change.set_below = {phase_change.set_below} K (the melt sets only below it)",
                    str(c.set_margin_k),
                )
            )
    _check_map_colliders(path, spec, problems)
    # solver/assembly.py: the neighbour grid's cell stencil would visit one cell twice
    _, max_h = budget.spacings(spec)
    search = max_h * (1.0 + spec.solver.skin)  # the cell search's radius
    d = spec.domain
    for a in range(3):
        if d.periodic[a] and d.max[a] - d.min[a] < 2.5 * search:
            problems.append(
                ShotProblem(
                    path,
                    "domain.periodic",
                    f"periodic axes at least 2.5 kernel supports (with solver.verlet_skin) long ({2.5 * search:g} m)",
                    f"axis {'xyz'[a]} is {d.max[a] - d.min[a]:g} m",
                )
            )
            break


def _check_viscoelasticity(path: Path, spec: Shot, materials: dict, problems: list[ShotProblem]) -> None:
    """[terms.viscoelasticity]: its stiff part is the implicit viscosity's solve; G(T) from every
    melting material unless the term fixes G or λ."""
    ve = spec.terms.viscoelasticity
    if ve is None:
        return
    visc = spec.terms.viscosity
    if visc is None:
        problems.append(
            ShotProblem(
                path, "terms.viscoelasticity", "a [terms.viscosity] table too (the Maxwell element's viscosity μ(T))"
            )
        )
    elif visc.method == "explicit":
        problems.append(
            ShotProblem(
                path,
                "terms.viscosity.method",
                '"implicit" or "auto" with [terms.viscoelasticity] (its stiff part is the implicit solve)',
                repr(visc.method),
            )
        )
    if spec.solver.scheme == "dfsph":  # its density solve's kicks feed the elastic memory (docs/method.md)
        problems.append(
            ShotProblem(path, "solver.scheme", '"wcsph" with [terms.viscoelasticity]', repr(spec.solver.scheme))
        )
    # the stress's boundary terms are written for boundary particles only (docs/method.md)
    if spec.domain.walls == "map":
        problems.append(
            ShotProblem(path, "domain.walls", '"particles" or "none" with [terms.viscoelasticity]', '"map"')
        )
    for k, c in enumerate(spec.colliders):
        if c.boundary == "map":
            problems.append(
                ShotProblem(path, f"colliders[{k}].boundary", '"particles" with [terms.viscoelasticity]', '"map"')
            )
    if ve.shear_modulus is not None or ve.relaxation_time is not None:
        return
    for k, obj in enumerate(spec.objects):
        mat = materials.get(obj.name)
        if mat is not None and mat.shear_modulus_table is None:
            problems.append(
                ShotProblem(
                    path,
                    f"objects[{k}].material_overrides.shear_modulus_table",
                    f"a [[temperature_c, shear_modulus_pa], ...] table ({obj.material!r} has none; "
                    "or terms.viscoelasticity.shear_modulus / relaxation_time)",
                )
            )


def _check_map_colliders(path: Path, spec: Shot, problems: list[ShotProblem]) -> None:
    """A map collider (solver/collider_map.py) is built for one kernel support and conducts with the
    tables' η = 0.1 only: a shot that needs another keeps it as particles."""
    t = spec.terms
    needs = [
        (t.splitting is not None, "[terms.splitting] (it changes the kernel support a map is built for)"),
    ]
    for k, col in enumerate(spec.colliders):
        if col.boundary != "map":
            continue
        reasons = [why for on, why in needs if on]
        if col.conductivity is not None and t.conduction is not None and t.conduction.eta != 0.1:
            reasons.append("terms.conduction.eta other than 0.1 (a map's conduction table has η = 0.1)")
        if reasons:
            problems.append(
                ShotProblem(
                    path, f"colliders[{k}].boundary", '"particles" in a shot with ' + "; ".join(reasons), '"map"'
                )
            )


def _hash(spec: Shot, assets: dict[str, Path]) -> str:
    h = hashlib.sha256(json.dumps(hashed_document(spec), sort_keys=True).encode())
    for key in sorted(assets):
        h.update(key.encode())
        h.update(assets[key].read_bytes())
    return h.hexdigest()


def hashed_document(spec: Shot) -> dict:
    """What the shot hash covers: the validated shot, less `[export.vtk]` while it holds its defaults,
    so the shots and caches from before the vtk stage keep their hashes (set a key there and it counts),
    and less `[render.regression]` (compare's thresholds change no picture and no cache)."""
    doc = spec.model_dump(mode="json")
    if spec.export.vtk == type(spec.export.vtk)():
        del doc["export"]["vtk"]
    doc["render"].pop("regression", None)
    return doc


# ---------------------------------------------------------------- error formatting
def _tuplify(value):
    """TOML arrays -> tuples, so strict validation of frozen tuple fields accepts them."""
    if isinstance(value, dict):
        return {k: _tuplify(v) for k, v in value.items()}
    if isinstance(value, list):
        return tuple(_tuplify(v) for v in value)
    return value


def _root_causes(errors: list[dict]) -> list[dict]:
    """Drop a container's 'too short' error when its items failed (pydantic reports both)."""
    locs = [tuple(e["loc"]) for e in errors]
    return [
        e
        for e in errors
        if not (
            e["type"] == "too_short"
            and any(len(other) > len(e["loc"]) and other[: len(e["loc"])] == tuple(e["loc"]) for other in locs)
        )
    ]


_SHAPE_TAGS = {"box", "sphere", "cylinder", "plane", "mesh"}


def _problem(path: Path, err: dict, prefix: tuple = ()) -> ShotProblem:
    loc = [*prefix, *err["loc"]]
    key, model, parts = "", Shot, []
    for i, el in enumerate(loc):
        if isinstance(el, int):
            parts.append(f"[{el}]")
        elif i > 0 and loc[i - 1] == "shape" and el in _SHAPE_TAGS:
            continue  # pydantic puts the union tag in the path; users never write it
        else:
            parts.append(("." if parts else "") + str(el))
    key = "".join(parts)
    msg = err["msg"].removeprefix("Value error, ")
    kind = err["type"]
    got = None if kind in ("missing",) else _short(err.get("input"))
    if prefix and isinstance(err.get("input"), dict):
        got = None  # a whole resolved material: the message says what is wrong with it
    if kind == "extra_forbidden":
        allowed = _allowed_keys(model, [el for el in loc[:-1]])
        expected = "no such key" + (f"; allowed here: {', '.join(allowed)}" if allowed else "")
        got = None
    elif kind == "missing" and loc and isinstance(loc[-1], int):
        expected = f"more array items (item {loc[-1]} is missing)"
        key = key.rsplit("[", 1)[0]
    elif kind == "missing":
        expected = "a required key, missing"
    elif kind == "union_tag_invalid" or kind == "union_tag_not_found":
        expected = f"shape.type one of {sorted(_SHAPE_TAGS)}"
    else:
        expected = f"expected: {msg}" if kind != "value_error" else f"expected {msg}"
    return ShotProblem(path, key, expected, got)


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _allowed_keys(model: type[BaseModel], loc: list) -> list[str]:
    """Walk the schema along loc to the model that owns the bad key; best effort."""
    tp: object = model
    for el in loc:
        tp = _unwrap(tp)
        if isinstance(el, int):
            args = typing.get_args(tp)
            tp = args[0] if args else None
            continue
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            if el in tp.model_fields:
                tp = tp.model_fields[el].annotation
                continue
            return []
        members = [m for m in _union_members(tp) if isinstance(m, type) and issubclass(m, BaseModel)]
        for m in members:
            tag = m.model_fields.get("type")
            if tag is not None and el in typing.get_args(tag.annotation):
                tp = m
                break
        else:
            return []
    tp = _unwrap(tp)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return list(tp.model_fields)
    return []


def _unwrap(tp):
    while True:
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            tp = typing.get_args(tp)[0]
            continue
        members = [m for m in _union_members(tp) if m is not type(None)]
        if len(members) == 1 and members[0] is not tp:
            tp = members[0]
            continue
        return tp


def _union_members(tp):
    import types

    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return [_unwrap(a) for a in typing.get_args(tp)]
    return [tp]


def object_material(shot: LoadedShot, obj: ObjectSpec) -> Material:
    return shot.materials[obj.name]
