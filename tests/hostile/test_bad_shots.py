"""Hostile shot files: each fault the bad-input sweep found, one focused test each.

Every bad shot must make `tallow check` (and `tallow run`) exit 2 with a message naming the file,
the key and what was expected, and leave nothing behind: not a cache, not a log folder.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
from shot_mutations import dump_toml

from pipeline.cli import main

NAN, INF = math.nan, math.inf


def base_shot() -> dict:
    """A small valid shot with a collider, a heat source and heat terms: the thing each test breaks."""
    return {
        "shot": {"name": "hostile", "frames": [1, 2]},
        "domain": {"min": [0.0, 0.0, 0.0], "max": [0.1, 0.1, 0.1], "walls": "none"},
        "objects": [
            {
                "name": "blob",
                "material": "paraffin",
                "shape": {"type": "sphere", "center": [0.05, 0.05, 0.05], "radius": 0.02},
                "spacing": 0.005,
                "temperature_c": 40.0,
                "material_overrides": {"conductivity": 0.3},
            }
        ],
        "colliders": [
            {
                "name": "plate",
                "shape": {"type": "box", "min": [0.0, 0.0, 0.0], "max": [0.1, 0.01, 0.1]},
                "temperature_c": 20.0,
                "conductivity": 1.0,
            }
        ],
        "heat_sources": [{"name": "flame", "position": [0.05, 0.09, 0.05], "power_w": 10.0, "radius": 0.004}],
        "solver": {"dt_max": 1.0e-3, "wcsph": {"sound_speed": 3.0}},
        "terms": {"conduction": {}, "radiation": {}, "emission": {"ambient_c": 20.0}, "viscosity": {}},
        "render": {"camera": {"position": [0.0, 0.07, 0.2], "look_at": [0.0, 0.04, 0.0]}},
    }


def set_key(raw: dict, path: tuple, value) -> dict:
    out = copy.deepcopy(raw)
    node = out
    for el in path[:-1]:
        if isinstance(node, dict):
            node = node.setdefault(el, {})
        else:
            node = node[el]
    node[path[-1]] = value
    return out


def key_of(path: tuple) -> str:
    out = ""
    for el in path:
        out += f"[{el}]" if isinstance(el, int) else ("." if out else "") + el
    return out


@pytest.fixture
def check(tmp_path, monkeypatch, capsys):
    """Write `raw` as a shot in an empty folder, run `tallow check` there; return (status, stderr)
    after asserting that nothing but the shot file is left in the folder."""
    monkeypatch.chdir(tmp_path)

    def run(raw: dict | str, name: str = "shot.toml", extra: tuple = ()) -> tuple[int, str, str]:
        path = tmp_path / name
        path.write_text(raw if isinstance(raw, str) else dump_toml(raw))
        before = {path, *(tmp_path / e for e in extra)}
        status = main(["check", str(path)])
        out = capsys.readouterr()
        left = sorted(str(p) for p in tmp_path.rglob("*") if p not in before)
        assert left == [], f"check wrote {left}"
        return status, out.err, str(path)

    return run


def assert_refused(result, key: str, *words: str) -> str:
    status, err, path = result
    assert status == 2, err
    lines = [line for line in err.splitlines() if line.startswith(f"bad  {path}: {key}")]
    assert lines, f"no problem names {key!r}:\n{err}"
    for w in words:
        assert any(w in line for line in lines), f"{w!r} not in {lines}"
    return "\n".join(lines)


def test_base_shot_is_good(check):
    status, err, _ = check(base_shot())
    assert status == 0, err


# ---------------------------------------------------------------- finite numbers
NON_FINITE = [
    ("domain", "min", 0),
    ("domain", "max", 2),
    ("objects", 0, "shape", "center", 1),
    ("objects", 0, "shape", "radius"),
    ("objects", 0, "temperature_c"),
    ("objects", 0, "velocity", 0),
    ("objects", 0, "material_overrides", "conductivity"),
    ("objects", 0, "material_overrides", "specific_heat"),
    ("objects", 0, "material_overrides", "viscosity_table", 0, 1),
    ("objects", 0, "material_overrides", "viscosity_table", 0, 0),
    ("colliders", 0, "shape", "min", 0),
    ("colliders", 0, "shape", "rotate_deg", 2),
    ("colliders", 0, "temperature_c"),
    ("colliders", 0, "conductivity"),
    ("heat_sources", 0, "position", 1),
    ("heat_sources", 0, "power_w"),
    ("solver", "dt_max"),
    ("solver", "gravity", 1),
    ("solver", "wcsph", "sound_speed"),
    ("render", "camera", "position", 2),
    ("render", "camera", "look_at", 0),
    ("render", "camera", "fov_deg"),
    ("render", "shading", "exposure"),
    ("export", "usd", "single_max_mb"),
    ("export", "vdb", "voxel_size"),
]


def _with_value(path: tuple, value) -> dict:
    raw = base_shot()
    if path[-2:] == ("viscosity_table", 0) or path[-3:-1] == ("viscosity_table", 0):
        raw = set_key(raw, path[:-2], [[20.0, 1.0], [60.0, 0.1]])
    elif isinstance(path[-1], int):  # a vector item: the rest of the vector stays valid
        raw = set_key(raw, path[:-1], [0.01, 0.02, 0.03])
    return set_key(raw, path, value)


@pytest.mark.parametrize("value", [NAN, INF, -INF], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("path", NON_FINITE, ids=key_of)
def test_non_finite_numbers_are_refused(check, path, value):
    assert_refused(check(_with_value(path, value)), key_of(path), "finite number")


# ---------------------------------------------------------------- temperatures >= 0 K
BELOW_ABSOLUTE_ZERO = [
    ("objects", 0, "temperature_c"),
    ("colliders", 0, "temperature_c"),
    ("objects", 0, "material_overrides", "melting_point_c"),
    ("objects", 0, "material_overrides", "flash_point_c"),
    ("objects", 0, "material_overrides", "viscosity_table", 0, 0),
    ("terms", "emission", "ambient_c"),
    ("render", "shading", "melting_point_c"),
]


@pytest.mark.parametrize("path", BELOW_ABSOLUTE_ZERO, ids=key_of)
def test_temperatures_below_absolute_zero_are_refused(check, path):
    assert_refused(check(_with_value(path, -300.0)), key_of(path), "-273.15", "-300")


def test_absolute_zero_itself_is_a_temperature(check):
    status, err, _ = check(_with_value(("colliders", 0, "temperature_c"), -273.15))
    assert status == 0, err


def test_material_points_name_both_values(check):
    raw = _with_value(("objects", 0, "material_overrides", "flash_point_c"), 10.0)
    assert_refused(check(raw), "objects[0].material_overrides", "flash_point_c above melting_point_c", "10 <= 55")


def test_every_preset_is_physical():
    from pipeline.shot import material_presets, resolve_material
    from pipeline.shot.model import MaterialOverrides

    for name in material_presets():
        mat = resolve_material(name, MaterialOverrides())
        assert mat.melting_point_c >= -273.15 and all(t >= -273.15 for t, _ in mat.viscosity_table), name


# ---------------------------------------------------------------- geometry: check refuses what run refuses
def mesh_object(path: str, **shape) -> dict:
    raw = base_shot()
    raw["objects"][0]["shape"] = {"type": "mesh", "path": path, **shape}
    return raw


def write_mesh(folder, name: str, mesh) -> str:
    mesh.export(folder / name)
    return name


@pytest.fixture
def trimesh():
    return pytest.importorskip("trimesh")


def test_mesh_object_is_checked_and_counted(check, tmp_path, trimesh):
    name = write_mesh(tmp_path, "ball.stl", trimesh.creation.icosphere(subdivisions=2, radius=0.02))
    status, err, _ = check(mesh_object(name, translate=(0.05, 0.05, 0.05)), extra=(name,))
    assert status == 0, err


def test_open_mesh_is_refused_by_check(check, tmp_path, trimesh):
    mesh = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    mesh.faces = mesh.faces[:-2]  # punch a hole
    name = write_mesh(tmp_path, "open.obj", mesh)
    assert_refused(
        check(mesh_object(name, translate=(0.05, 0.05, 0.05)), extra=(name,)),
        "objects[0].shape.path",
        "watertight",
        "open.obj",
        "open edges",
    )


def test_inside_out_mesh_is_refused(check, tmp_path, trimesh):
    mesh = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    mesh.invert()
    name = write_mesh(tmp_path, "inverted.stl", mesh)
    assert_refused(
        check(mesh_object(name, translate=(0.05, 0.05, 0.05)), extra=(name,)), "objects[0].shape.path", "volume"
    )


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".off", ".glb"])
def test_mesh_of_random_bytes_is_refused(check, tmp_path, suffix):
    import random

    name = "noise" + suffix
    (tmp_path / name).write_bytes(random.Random(7).randbytes(4096))
    text = assert_refused(check(mesh_object(name), extra=(name,)), "objects[0].shape.path", name)
    assert "Traceback" not in text


def test_any_mesh_loader_failure_is_a_shot_error(check, tmp_path, monkeypatch):
    """trimesh reaches optional modules on some paths (charset_normalizer for undecodable text):
    whatever it raises, the shot is refused with the file and key, not a traceback."""
    from solver import seeding

    def broken(path):
        raise ModuleNotFoundError("No module named 'charset_normalizer'", name="charset_normalizer")

    monkeypatch.setattr(seeding, "read_mesh", broken)
    (tmp_path / "any.obj").write_bytes(b"\xff\xfe garbage")
    assert_refused(
        check(mesh_object("any.obj"), extra=("any.obj",)), "objects[0].shape.path", "charset_normalizer", "any.obj"
    )


def test_collider_mesh_is_checked_too(check, tmp_path, trimesh):
    mesh = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    mesh.faces = mesh.faces[:-1]
    name = write_mesh(tmp_path, "open_plate.obj", mesh)
    raw = base_shot()
    raw["colliders"][0]["shape"] = {"type": "mesh", "path": name}
    assert_refused(check(raw, extra=(name,)), "colliders[0].shape.path", "watertight")


def test_mesh_outside_the_domain_is_refused(check, tmp_path, trimesh):
    name = write_mesh(tmp_path, "ball.stl", trimesh.creation.icosphere(subdivisions=2, radius=0.02))
    raw = mesh_object(name, translate=(5.0, 5.0, 5.0))
    raw["domain"]["max"] = [0.3, 0.3, 0.3]
    assert_refused(check(raw, extra=(name,)), "objects[0].shape", "inside the domain", "4.98")


def test_large_mesh_is_refused_before_it_is_sampled(check, tmp_path, trimesh):
    name = write_mesh(tmp_path, "ball.stl", trimesh.creation.icosphere(subdivisions=2, radius=0.5))
    raw = mesh_object(name, translate=(0.6, 0.6, 0.6))
    raw["domain"]["max"] = [1.2, 1.2, 1.2]
    raw["objects"][0]["spacing"] = 0.002  # ~6.5e7 particles: only the mesh's volume says so
    assert_refused(check(raw, extra=(name,)), "objects[0]", "50,000,000 particles", "objects 6")


def test_shape_too_small_for_its_spacing_is_refused(check):
    raw = _with_value(("objects", 0, "shape", "radius"), 0.001)
    raw["objects"][0]["spacing"] = 0.01
    assert_refused(
        check(raw),
        "objects[0].shape",
        "at least one particle at spacing 0.01",
        "bounds 0.002 x 0.002 x 0.002 m, no lattice point inside",
    )


def test_object_entirely_inside_a_collider_is_refused(check):
    raw = base_shot()
    raw["objects"][0]["shape"] = {"type": "box", "min": [0.02, 0.001, 0.02], "max": [0.04, 0.009, 0.04]}
    raw["objects"][0]["spacing"] = 0.002
    assert_refused(check(raw), "objects[0].shape", "not entirely inside colliders", "colliders[0] 'plate'")


def test_a_map_collider_is_refused_where_its_map_cannot_serve(check):
    raw = base_shot()  # a conductive plate under radiation: a map serves both
    raw["colliders"][0]["boundary"] = "map"
    status, err, _ = check(raw)
    assert status == 0, err
    raw["terms"]["conduction"] = {"eta": 0.2}
    raw["terms"]["splitting"] = {}
    assert_refused(check(raw), "colliders[0].boundary", '"particles"', "terms.conduction.eta", "[terms.splitting]")


def test_domain_walls_are_counted(check):
    raw = base_shot()
    raw["domain"] = {"min": [0.0, 0.0, 0.0], "max": [40.0, 40.0, 40.0], "walls": "particles"}
    assert_refused(check(raw), "domain.walls", "particles in all", "domain walls 640,")
    assert_refused(check(raw), "domain.walls", "lattice points sampled at once", "512,8")


def test_neighbour_grid_is_sized(check):
    raw = base_shot()
    raw["domain"] = {"min": [0.0, 0.0, 0.0], "max": [40.0, 40.0, 40.0], "walls": "none"}
    assert_refused(check(raw), "domain", "neighbour-grid cells")


def test_huge_finite_coordinates_do_not_overflow(check):
    raw = base_shot()
    raw["domain"] = {"min": [-1e308, -1e308, -1e308], "max": [1e308, 1e308, 1e308], "walls": "particles"}
    status, err, _ = check(raw)
    assert status == 2 and "Traceback" not in err, err


def test_sound_speed_that_cannot_be_derived_is_refused(check):
    raw = base_shot()
    del raw["solver"]["wcsph"]
    raw["solver"]["gravity"] = [0.0, 0.0, 0.0]
    assert_refused(check(raw), "solver.wcsph.sound_speed", "sound speed")


def test_short_periodic_axis_is_refused(check):
    raw = base_shot()
    raw["domain"]["periodic"] = [True, False, False]
    raw["domain"]["max"] = [0.02, 0.1, 0.1]
    raw["objects"][0]["shape"] = {"type": "box", "min": [0.0, 0.02, 0.02], "max": [0.02, 0.05, 0.05]}
    assert_refused(check(raw), "domain.periodic", "2.5 kernel supports", "axis x is 0.02 m")


def test_elasticity_names_objects(check):
    raw = base_shot()
    raw["terms"]["elasticity"] = {"objects": ["blob", "nobody"]}
    assert_refused(check(raw), "terms.elasticity.objects[1]", "'nobody'")


def test_viscosity_table_fits_the_solver(check):
    rows = [[20.0 + k, 1.0] for k in range(17)]
    raw = _with_value(("objects", 0, "material_overrides", "viscosity_table"), rows)
    assert_refused(check(raw), "objects[0].material_overrides.viscosity_table", "at most 16")


def test_viscosity_table_limit_is_the_solvers():
    import ast
    from pathlib import Path

    from pipeline.shot.model import MAX_VISCOSITY_ROWS

    src = Path(__file__).resolve().parents[2] / "solver" / "services" / "object_tables.py"
    tree = ast.parse(src.read_text())
    value = next(
        n.value.value
        for n in tree.body
        if isinstance(n, ast.Assign) and any(getattr(t, "id", "") == "MAX_TABLE_ROWS" for t in n.targets)
    )
    assert value == MAX_VISCOSITY_ROWS


def test_initial_speed_above_max_speed_is_refused(check):
    raw = _with_value(("objects", 0, "velocity"), [200.0, 0.0, 0.0])
    assert_refused(check(raw), "objects[0].velocity", "solver.max_speed (100 m/s)", "200 m/s")


# ---------------------------------------------------------------- flow-control curves
CURVES_USD = Path(__file__).resolve().parents[1] / "shots_bad" / "curves" / "paths.usda"  # /World/paths


def curve_shot(term: str = "path_control", **curve) -> dict:
    raw = base_shot()
    lists = {"path_control": "paths", "shape_control": "contours"}
    raw["terms"][term] = {lists[term]: [{"name": "runnel", **curve}]}
    return raw


def usd_beside(tmp_path, data: bytes | None = None) -> str:
    (tmp_path / "curves.usda").write_bytes(CURVES_USD.read_bytes() if data is None else data)
    return "curves.usda"


def test_usd_curve_is_read_by_check(check, tmp_path):
    pytest.importorskip("pxr")
    name = usd_beside(tmp_path)
    # /World/paths is about 0.05 m off the floor, x -0.03..0.03: inside this domain once shifted
    raw = curve_shot(file=name, prim="/World/paths")
    raw["domain"]["min"] = [-0.1, 0.0, -0.1]
    raw["objects"][0]["shape"]["center"] = [0.0, 0.05, 0.0]
    raw["colliders"][0]["shape"] = {"type": "box", "min": [-0.1, 0.0, -0.1], "max": [0.1, 0.01, 0.1]}
    raw["heat_sources"][0]["position"] = [0.0, 0.09, 0.0]
    status, err, _ = check(raw, extra=(name,))
    assert status == 0, err


def test_usd_curve_outside_the_domain_names_the_file(check, tmp_path):
    pytest.importorskip("pxr")
    name = usd_beside(tmp_path)  # x down to -0.03: below this domain's min
    assert_refused(
        check(curve_shot(file=name, prim="/World/paths"), extra=(name,)),
        "terms.path_control.paths[0].file",
        "inside the domain",
        "point 0",
    )


@pytest.mark.parametrize(
    "curve,key,words",
    [
        ({"prim": "/World"}, "terms.path_control.paths[0].prim", ("BasisCurves", "Xform")),
        ({"prim": "/World/paths", "curve": 1}, "terms.path_control.paths[0].curve", ("below 1",)),
        ({}, "terms.path_control.paths[0].prim", ("prim's path",)),
    ],
    ids=["not_basis_curves", "no_such_curve", "no_prim"],
)
def test_usd_curve_faults_are_refused(check, tmp_path, curve, key, words):
    pytest.importorskip("pxr")
    name = usd_beside(tmp_path)
    assert_refused(check(curve_shot(file=name, **curve), extra=(name,)), key, *words)


def test_usd_curve_of_random_bytes_is_refused(check, tmp_path):
    import random

    pytest.importorskip("pxr")
    name = usd_beside(tmp_path, random.Random(7).randbytes(4096))
    text = assert_refused(
        check(curve_shot(file=name, prim="/World/paths"), extra=(name,)), "terms.path_control.paths[0].file", "USD"
    )
    assert "Traceback" not in text


def test_curve_file_of_another_kind_is_refused(check, tmp_path):
    (tmp_path / "curve.svg").write_text("<svg/>")
    assert_refused(
        check(curve_shot(file="curve.svg"), extra=("curve.svg",)), "terms.path_control.paths[0].file", ".obj"
    )


@pytest.mark.parametrize("value", [NAN, INF], ids=["nan", "inf"])
def test_non_finite_curve_points_are_refused(check, value):
    raw = curve_shot(points=[[0.05, 0.05, 0.05], [0.06, value, 0.05]])
    assert_refused(check(raw), "terms.path_control.paths[0].points[1][1]", "finite number")


def test_curve_names_are_unique_across_paths_and_contours(check):
    raw = curve_shot(points=[[0.02, 0.05, 0.05], [0.08, 0.05, 0.05]])
    raw["terms"]["shape_control"] = {
        "contours": [{"name": "runnel", "points": [[0.02, 0.02, 0.02], [0.08, 0.02, 0.02], [0.08, 0.02, 0.08]]}]
    }
    assert_refused(check(raw), "terms.shape_control.contours[0].name", "unique among paths and contours")


def test_contour_projected_onto_nothing_is_refused(check):
    raw = curve_shot("shape_control", points=[[0.02, 0.02, 0.02], [0.08, 0.02, 0.02]], project_onto="table")
    assert_refused(check(raw), "terms.shape_control.contours[0].project_onto", "'blob', 'plate'", "'table'")


def test_refused_curve_run_writes_nothing(tmp_path, monkeypatch, capsys):
    import sys

    shot = tmp_path / "shot.toml"
    shot.write_text(dump_toml(curve_shot(file="nowhere.obj")))
    monkeypatch.chdir(tmp_path)
    taichi_before = "taichi" in sys.modules
    assert main(["run", str(shot), "--out", str(tmp_path / "run")]) == 2
    assert f"{shot}: terms.path_control.paths[0].file" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["shot.toml"]
    if not taichi_before:
        assert "taichi" not in sys.modules, "a refused run loaded the solver"


# ---------------------------------------------------------------- a refused run writes nothing
RUN_REFUSALS = {
    "too_small": lambda raw: raw["objects"][0].update(spacing=0.05),
    "inside_collider": lambda raw: raw["objects"][0].update(
        shape={"type": "box", "min": [0.02, 0.001, 0.02], "max": [0.04, 0.009, 0.04]}, spacing=0.002
    ),
    "walls": lambda raw: raw.update(domain={"min": [0.0, 0.0, 0.0], "max": [40.0, 40.0, 40.0]}),
}


@pytest.mark.parametrize("fault", sorted(RUN_REFUSALS))
def test_refused_run_writes_nothing(tmp_path, monkeypatch, capsys, fault):
    import sys

    raw = base_shot()
    RUN_REFUSALS[fault](raw)
    shot = tmp_path / "shot.toml"
    shot.write_text(dump_toml(raw))
    monkeypatch.chdir(tmp_path)
    taichi_before = "taichi" in sys.modules
    assert main(["run", str(shot), "--out", str(tmp_path / "run")]) == 2
    assert f"{shot}: objects[0]" in capsys.readouterr().err or fault == "walls"
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["shot.toml"]  # no run folder, no out/, no log
    if not taichi_before:
        assert "taichi" not in sys.modules, "a refused run loaded the solver"


# ---------------------------------------------------------------- the run folder
@pytest.fixture
def good_shot(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "shot.toml"
    path.write_text(dump_toml(base_shot()))
    return path


def _tree(folder) -> dict:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None) for p in folder.rglob("*")}


@pytest.mark.parametrize(
    "layout,out",
    [
        ({"taken": b"not a folder"}, "taken"),
        ({"taken": b"not a folder"}, "taken/run"),
        ({"run/logs": b"a file where the logs go"}, "run"),
        ({"run/cache": b"a file where the cache goes"}, "run"),
    ],
    ids=["out_is_a_file", "out_under_a_file", "logs_is_a_file", "cache_is_a_file"],
)
def test_out_that_is_not_a_folder_is_refused(good_shot, capsys, layout, out):
    folder = good_shot.parent
    for name, data in layout.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_bytes(data)
    before = _tree(folder)
    assert main(["run", str(good_shot), "--out", str(folder / out)]) == 2
    err = capsys.readouterr().err
    assert "expected" in err and "a file" in err and "Traceback" not in err, err
    assert _tree(folder) == before


@pytest.mark.parametrize("resume", [False, True])
def test_cache_of_another_shot_version_is_refused_before_the_log(good_shot, capsys, resume):
    folder = good_shot.parent
    manifest = folder / "run" / "cache" / "manifest.json"
    manifest.parent.mkdir(parents=True)
    manifest.write_text('{"shot": {"name": "hostile", "hash": "0123456789abcdef"}}')
    before = _tree(folder)
    argv = ["run", str(good_shot), "--out", str(folder / "run")] + (["--resume"] if resume else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert ("--resume needs a cache of this shot version" if resume else "another shot version") in err, err
    assert _tree(folder) == before  # no logs/ beside the cache
