"""Flow-control curves (pipeline/shot/curves.py): read from inline points, USD and OBJ into metres,
Y up; resampled evenly by arc length; every way a curve can be wrong refused with its key."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline.shot import ShotError, load_shot
from pipeline.shot.curves import CurveReadError, control_curves, read_polyline, resample
from pipeline.shot.terms.control import ContourSpec, PathSpec

ROOT = Path(__file__).resolve().parents[2]
BASE = (ROOT / "tests" / "shots" / "tiny_drop.toml").read_text()  # domain [-0.06, 0, -0.04]..[0.06, 0.12, 0.04]


def path_spec(**kw) -> PathSpec:
    return PathSpec(name=kw.pop("name", "p"), **kw)


# ---------------------------------------------------------------- USD
LOCAL = [  # curve 0 (3 points) then curve 1 (2 points), in the prim's space, centimetres, Z up
    (0.0, 0.0, 0.0),
    (1.0, 2.0, 3.0),
    (4.0, 5.0, 6.0),
    (-1.0, 0.5, 2.0),
    (2.0, -1.5, 4.0),
]
TRANSLATE = (1.0, -2.0, 5.0)  # the parent Xform's, in centimetres


def expected_world(local) -> np.ndarray:
    """The stage's points by hand: + the parent's translation, cm -> m, (x, y, z) -> (x, z, -y)."""
    p = (np.array(local) + np.array(TRANSLATE)) * 0.01
    return np.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1)


@pytest.fixture
def usd_file(tmp_path):
    pytest.importorskip("pxr")
    from pxr import Gf, Usd, UsdGeom

    def make(name="curves.usda", basis="linear") -> Path:
        path = tmp_path / name
        stage = Usd.Stage.CreateNew(str(path))
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(stage, 0.01)
        world = UsdGeom.Xform.Define(stage, "/World")
        world.AddTranslateOp().Set(Gf.Vec3d(*TRANSLATE))
        curves = UsdGeom.BasisCurves.Define(stage, "/World/paths")
        curves.CreateTypeAttr(UsdGeom.Tokens.linear if basis == "linear" else UsdGeom.Tokens.cubic)
        curves.CreatePointsAttr([Gf.Vec3f(*p) for p in LOCAL])
        curves.CreateCurveVertexCountsAttr([3, 2])
        UsdGeom.BasisCurves.Define(stage, "/World/stub").CreatePointsAttr([Gf.Vec3f(0, 0, 0)])
        UsdGeom.BasisCurves(stage.GetPrimAtPath("/World/stub")).CreateCurveVertexCountsAttr([1])
        stage.GetRootLayer().Save()
        return path

    return make


@pytest.mark.parametrize("name,curve", [("curves.usda", 0), ("curves.usda", 1), ("curves.usdc", 1)])
def test_usd_curve_comes_back_in_metres_y_up(usd_file, name, curve):
    file = usd_file(name)
    pts = read_polyline(path_spec(file=file.name, prim="/World/paths", curve=curve), file.parent / "shot.toml")
    want = expected_world(LOCAL[:3] if curve == 0 else LOCAL[3:])
    assert pts.dtype == np.float64 and pts.shape == want.shape
    np.testing.assert_allclose(pts, want, atol=1e-6, rtol=0)


def test_usd_cubic_curve_gives_its_control_points(usd_file):
    file = usd_file(basis="cubic")
    pts = read_polyline(path_spec(file=file.name, prim="/World/paths"), file.parent / "shot.toml")
    np.testing.assert_allclose(pts, expected_world(LOCAL[:3]), atol=1e-6, rtol=0)


@pytest.mark.parametrize(
    "kw,key,words",
    [
        ({"prim": None}, "prim", "BasisCurves prim's path"),
        ({"prim": "/World/nothing"}, "prim", "/World/nothing"),
        ({"prim": "World/paths"}, "prim", "absolute"),
        ({"prim": "/World"}, "prim", "Xform"),
        ({"prim": "/World/paths", "curve": 2}, "curve", "below 2"),
        ({"prim": "/World/stub"}, "file", "at least two points"),
    ],
    ids=["no_prim_key", "no_such_prim", "relative_prim", "not_basis_curves", "no_such_curve", "one_point"],
)
def test_usd_faults_name_their_key(usd_file, kw, key, words):
    file = usd_file()
    with pytest.raises(CurveReadError) as info:
        read_polyline(path_spec(file=file.name, **kw), file.parent / "shot.toml")
    assert info.value.key_suffix == key
    assert words in str(info.value)


def test_unreadable_usd_is_a_curve_error(tmp_path):
    pytest.importorskip("pxr")
    (tmp_path / "junk.usda").write_text("not a layer at all")
    with pytest.raises(CurveReadError) as info:
        read_polyline(path_spec(file="junk.usda", prim="/World/paths"), tmp_path / "shot.toml")
    assert info.value.key_suffix == "file" and "readable USD layer" in info.value.expected
    assert "stage.cpp" not in str(info.value)  # the reason, not the C++ location


@pytest.mark.parametrize("name", ["gone.usda", "gone.obj"])
def test_missing_file_is_a_curve_error(tmp_path, name):
    with pytest.raises(CurveReadError) as info:
        read_polyline(path_spec(file=name, prim="/x" if name.endswith("usda") else None), tmp_path / "shot.toml")
    assert info.value.key_suffix == "file" and "existing file" in info.value.expected


def test_unknown_suffix_is_a_curve_error(tmp_path):
    (tmp_path / "c.svg").write_text("<svg/>")
    with pytest.raises(CurveReadError) as info:
        read_polyline(path_spec(file="c.svg"), tmp_path / "shot.toml")
    assert info.value.key_suffix == "file" and ".obj" in info.value.expected


# ---------------------------------------------------------------- OBJ
OBJ = """# two groups of polylines
v 0 0 0
v 1 0 0
v 1 1 0
o first
l 1 2 3
g second
v 2 2 2
v 3 3 3
l -2/1 -1/2
l 4 2
"""


@pytest.fixture
def obj_file(tmp_path):
    (tmp_path / "c.obj").write_text(OBJ)
    return tmp_path / "c.obj"


@pytest.mark.parametrize(
    "prim,curve,want",
    [
        (None, 0, [[0, 0, 0], [1, 0, 0], [1, 1, 0]]),  # no group named: the file's first polyline
        (None, 2, [[2, 2, 2], [1, 0, 0]]),
        ("first", 0, [[0, 0, 0], [1, 0, 0], [1, 1, 0]]),
        ("second", 0, [[2, 2, 2], [3, 3, 3]]),  # negative indices, `i/j` forms
        ("second", 1, [[2, 2, 2], [1, 0, 0]]),
    ],
)
def test_obj_polylines_by_group_and_index(obj_file, prim, curve, want):
    pts = read_polyline(path_spec(file=obj_file.name, prim=prim, curve=curve), obj_file.parent / "shot.toml")
    np.testing.assert_array_equal(pts, np.array(want, dtype=np.float64))  # OBJ: metres as written


@pytest.mark.parametrize(
    "text,kw,key,words",
    [
        (OBJ, {"prim": "third"}, "prim", "'first', 'second'"),
        (OBJ, {"prim": "second", "curve": 2}, "curve", "below 2"),
        ("v 0 0 0\nv 1 0 0\n", {}, "file", "`l` polyline records"),
        ("v 0 0 0\nv 1 0 0\nl 1 3\n", {}, "file", "existing vertices"),
        ("v 0 0 0\nv 1 0 0\nl 0 1\n", {}, "file", "existing vertices"),
        ("v 0 0 0\nv 1 0 0\nl 1\n", {}, "file", "at least two points"),
        ("v 0 0\nl 1 2\n", {}, "file", "line 1"),
        ("v 0 0 0\nv 1 x 0\nl 1 2\n", {}, "file", "line 2"),
        ("v 0 0 0\nv 1 0 0\nl 1 b\n", {}, "file", "line 3"),
        ("v 0 0 0\nv nan 0 0\nl 1 2\n", {}, "file", "finite"),
    ],
    ids=[
        "no_such_group",
        "no_such_curve",
        "no_polylines",
        "index_past_end",
        "index_zero",
        "one_point",
        "short_vertex",
        "bad_number",
        "bad_index",
        "nan",
    ],
)
def test_obj_faults_name_their_key(tmp_path, text, kw, key, words):
    (tmp_path / "c.obj").write_text(text)
    with pytest.raises(CurveReadError) as info:
        read_polyline(path_spec(file="c.obj", **kw), tmp_path / "shot.toml")
    assert info.value.key_suffix == key
    assert words in str(info.value)


def test_obj_that_is_not_text_is_a_curve_error(tmp_path):
    (tmp_path / "c.obj").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(CurveReadError) as info:
        read_polyline(path_spec(file="c.obj"), tmp_path / "shot.toml")
    assert info.value.key_suffix == "file"


def test_inline_points_as_given(tmp_path):
    pts = read_polyline(path_spec(points=((0.0, 0.1, 0.2), (0.3, 0.4, 0.5))), tmp_path / "shot.toml")
    np.testing.assert_array_equal(pts, [[0.0, 0.1, 0.2], [0.3, 0.4, 0.5]])


# ---------------------------------------------------------------- resampling
def steps(nodes, closed=False) -> np.ndarray:
    pts = np.vstack([nodes, nodes[:1]]) if closed else nodes
    return np.linalg.norm(np.diff(pts, axis=0), axis=1)


def test_open_curve_nodes_are_even_and_keep_the_ends():
    line = [[0.0, 0.0, 0.0], [0.7, 0.0, 0.0], [1.0, 0.0, 0.0]]
    nodes = resample(line, 0.3)
    assert len(nodes) == math.ceil(1.0 / 0.3) + 1 == 5
    np.testing.assert_allclose(steps(nodes), 0.25)
    np.testing.assert_array_equal(nodes[0], line[0])
    np.testing.assert_array_equal(nodes[-1], line[-1])


def test_spacing_that_divides_the_length_adds_no_node():
    nodes = resample([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]], 0.1)
    assert len(nodes) == 11
    np.testing.assert_allclose(steps(nodes), 0.1)


def test_nodes_follow_the_arc_round_a_corner():
    nodes = resample([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]], 0.5)
    np.testing.assert_allclose(nodes, [[0, 0, 0], [0.5, 0, 0], [1, 0, 0], [1, 0.5, 0], [1, 1, 0]], atol=1e-12)


def test_curve_shorter_than_the_spacing_keeps_two_nodes():
    nodes = resample([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]], 1.0)
    np.testing.assert_array_equal(nodes, [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]])


@pytest.mark.parametrize("repeat_start", [False, True])
def test_closed_curve_counts_the_closing_segment_once(repeat_start):
    square = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.0, 0.0, 1.0]]
    nodes = resample(square + ([square[0]] if repeat_start else []), 0.5, closed=True)
    assert len(nodes) == 8  # perimeter 4 / 0.5; the first node is not repeated at the end
    np.testing.assert_allclose(steps(nodes, closed=True), 0.5)
    np.testing.assert_array_equal(nodes[0], square[0])
    np.testing.assert_allclose(nodes[::2], square, atol=1e-12)


def test_duplicate_points_are_dropped():
    once = resample([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]], 0.3)
    twice = resample([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]], 0.3)
    np.testing.assert_array_equal(once, twice)
    assert np.isfinite(twice).all()


@pytest.mark.parametrize("closed", [False, True])
def test_zero_length_curve_is_refused(closed):
    with pytest.raises(CurveReadError) as info:
        resample([[0.5, 0.5, 0.5]] * 3, 0.1, closed=closed)
    assert info.value.expected == "a curve of non-zero length"


@pytest.mark.parametrize("spacing", [0.0, -1.0, math.nan, math.inf])
def test_resample_needs_a_positive_spacing(spacing):
    with pytest.raises(ValueError):
        resample([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]], spacing)


# ---------------------------------------------------------------- in a shot
CONTROL = """
[terms.path_control]
[[terms.path_control.paths]]
name = "left"
points = [[-0.04, 0.08, 0.0], [0.04, 0.02, 0.0]]
project_onto = "water"
[[terms.path_control.paths]]
name = "drawn"
file = "c.obj"
[terms.shape_control]
[[terms.shape_control.contours]]
name = "ring"
points = [[-0.02, 0.03, -0.02], [0.02, 0.03, -0.02], [0.02, 0.03, 0.02]]
"""
OBJ_IN_DOMAIN = "v 0 0.01 0\nv 0.01 0.02 0\nl 1 2\n"


def write_shot(tmp_path, extra: str = CONTROL) -> Path:
    (tmp_path / "c.obj").write_text(OBJ_IN_DOMAIN)
    path = tmp_path / "shot.toml"
    path.write_text(BASE.replace("[solver]", extra + "\n[solver]", 1))
    return path


def test_control_curves_walks_paths_then_contours(tmp_path):
    spec = load_shot(write_shot(tmp_path)).spec
    got = [(prefix, kind, src.name) for prefix, kind, src in control_curves(spec)]
    assert got == [
        ("terms.path_control.paths[0]", "path", "left"),
        ("terms.path_control.paths[1]", "path", "drawn"),
        ("terms.shape_control.contours[0]", "contour", "ring"),
    ]
    assert isinstance(spec.terms.shape_control.contours[0], ContourSpec)


def test_curve_files_are_assets_and_change_the_hash(tmp_path):
    path = write_shot(tmp_path)
    shot = load_shot(path)
    assert shot.assets["terms.path_control.paths[1].file"] == (tmp_path / "c.obj").resolve()
    (tmp_path / "c.obj").write_text(OBJ_IN_DOMAIN.replace("0.02", "0.03"))
    assert load_shot(path).hash != shot.hash


def test_usd_curve_in_a_shot_is_checked(tmp_path, usd_file):
    usd_file()  # /World/paths curve 0 in metres: x 0.01..0.05, y 0.05..0.11, z 0.02..-0.03
    extra = (
        '[terms.path_control]\n[[terms.path_control.paths]]\nname = "u"\nfile = "curves.usda"\nprim = "/World/paths"\n'
    )
    shot = load_shot(write_shot(tmp_path, extra))
    assert "terms.path_control.paths[0].file" in shot.assets


def problems(tmp_path, extra: str) -> dict[str, str]:
    with pytest.raises(ShotError) as info:
        load_shot(write_shot(tmp_path, extra))
    return {p.key: str(p) for p in info.value.problems}


def test_names_unique_across_paths_and_contours(tmp_path):
    out = problems(tmp_path, CONTROL.replace('name = "ring"', 'name = "left"'))
    assert "paths and contours" in out["terms.shape_control.contours[0].name"]


def test_curve_outside_the_domain_names_the_point(tmp_path):
    out = problems(tmp_path, CONTROL.replace("[0.02, 0.03, 0.02]", "[0.02, 0.3, 0.02]"))
    text = out["terms.shape_control.contours[0].points"]
    assert (
        "inside the domain [-0.06, 0.0, -0.04]..[0.06, 0.12, 0.04]" in text and "point 2 at [0.02, 0.3, 0.02]" in text
    )


def test_file_curve_outside_the_domain_names_the_file_key(tmp_path):
    path = write_shot(tmp_path)
    (tmp_path / "c.obj").write_text("v 0 0.01 0\nv 1 0.02 0\nl 1 2\n")
    with pytest.raises(ShotError) as info:
        load_shot(path)
    assert [p.key for p in info.value.problems] == ["terms.path_control.paths[1].file"]


@pytest.mark.parametrize(
    "old,new,key,words",
    [
        ('file = "c.obj"', 'file = "c.svg"', "terms.path_control.paths[1].file", "ending in"),
        ('file = "c.obj"', 'file = "gone.obj"', "terms.path_control.paths[1].file", "existing file"),
        ('file = "c.obj"', 'file = "c.obj"\ncurve = 3', "terms.path_control.paths[1].curve", "below 1"),
        ('file = "c.obj"', 'file = "c.obj"\nprim = "g"', "terms.path_control.paths[1].prim", "group"),
        ('project_onto = "water"', 'project_onto = "nobody"', "terms.path_control.paths[0].project_onto", "['water']"),
        (
            "[0.02, 0.03, 0.02]]",
            "[0.02, 0.03, 0.02]]\nproject_onto = 'floor'",
            "terms.shape_control.contours[0].project_onto",
            "'floor'",
        ),
        (
            "[[-0.02, 0.03, -0.02], [0.02, 0.03, -0.02], [0.02, 0.03, 0.02]]",
            "[[0.0, 0.03, 0.0], [0.0, 0.03, 0.0]]",
            "terms.shape_control.contours[0].points",
            "non-zero length",
        ),
    ],
    ids=["suffix", "missing", "curve_index", "group", "project_path", "project_contour", "zero_length"],
)
def test_curve_faults_are_shot_problems(tmp_path, old, new, key, words):
    out = problems(tmp_path, CONTROL.replace(old, new, 1))
    assert key in out, out
    assert words in out[key]


def test_check_of_inline_and_obj_curves_does_not_load_pxr(tmp_path):
    path = write_shot(tmp_path)
    code = (
        f"import sys; from pipeline.cli import main; assert main(['check', {str(path)!r}]) == 0; "
        "assert 'pxr' not in sys.modules and 'taichi' not in sys.modules, 'heavy import'"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
