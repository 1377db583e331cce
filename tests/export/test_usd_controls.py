"""Flow-control curves: UsdGeom.BasisCurves under /World/controls, from the cache manifest."""

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

from pipeline.cache import CacheError, CacheReader
from pipeline.shot.export import UsdSpec
from pipeline.shot.terms.control import ContourSpec
from render.export.synthetic import CONTROLS, write_synthetic_cache
from render.export.usd_controls import DISPLAY_COLORS, DISPLAY_WIDTH
from render.export.usd_points import export_usd

from .conftest import validation_errors

FRAMES = (1001, 1002)


@pytest.fixture(scope="module")
def controls_cache(tmp_path_factory):
    folder = tmp_path_factory.mktemp("controls_cache")
    write_synthetic_cache(folder, particles=200, frames=FRAMES, boundary=50, controls=CONTROLS)
    return CacheReader(folder)


def _curve(stage, name) -> UsdGeom.BasisCurves:
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath(f"/World/controls/{name}"))
    assert curves, name
    return curves


@pytest.mark.parametrize("layout", ["single", "clips"])
def test_controls_become_basis_curves(controls_cache, tmp_path, layout):
    figures = export_usd(controls_cache, tmp_path, UsdSpec(layout=layout))
    assert figures["controls"] == 2
    stage = Usd.Stage.Open(figures["entry"])
    scope = stage.GetPrimAtPath("/World/controls")
    assert scope.IsA(UsdGeom.Scope)
    assert [c.GetName() for c in scope.GetChildren()] == ["runnel", "rim_1"]  # prim_name("rim-1")
    for entry, name in zip(CONTROLS, ("runnel", "rim_1")):
        curves = _curve(stage, name)
        points = np.asarray(curves.GetPointsAttr().Get())
        assert points.dtype == np.float32
        np.testing.assert_array_equal(points, np.asarray(entry["points"], dtype=np.float32))  # exactly
        assert list(curves.GetCurveVertexCountsAttr().Get()) == [len(entry["points"])]
        assert curves.GetTypeAttr().Get() == UsdGeom.Tokens.linear
        assert curves.GetWrapAttr().Get() == ("periodic" if entry["closed"] else "nonperiodic")
        assert list(curves.GetWidthsAttr().Get()) == [pytest.approx(DISPLAY_WIDTH)]
        assert curves.GetWidthsInterpolation() == UsdGeom.Tokens.constant
        color = curves.GetDisplayColorAttr().Get()
        assert len(color) == 1 and tuple(color[0]) == pytest.approx(DISPLAY_COLORS[entry["kind"]])
        prim = curves.GetPrim()
        assert prim.GetAttribute("tallow:kind").Get() == entry["kind"]
        assert prim.GetAttribute("tallow:kind").GetTypeName() == Sdf.ValueTypeNames.Token
        for key, value in entry["ranges"].items():
            attr = prim.GetAttribute(f"tallow:{key}")
            assert attr.GetTypeName() == Sdf.ValueTypeNames.Float
            assert attr.Get() == pytest.approx(value, rel=1e-7)
            assert attr.GetCustomDataByKey("tallow:unit") == "m"
        others = {"path": ("inner", "outer"), "contour": ("influence",)}[entry["kind"]]
        assert not any(prim.HasAttribute(f"tallow:{k}") for k in others)
        for attr in (curves.GetPointsAttr(), prim.GetAttribute("tallow:kind")):
            assert attr.GetNumTimeSamples() == 0  # static
        lo, hi = np.asarray(curves.GetExtentAttr().Get())
        np.testing.assert_allclose(lo, points.min(0) - DISPLAY_WIDTH / 2, atol=1e-7)
        np.testing.assert_allclose(hi, points.max(0) + DISPLAY_WIDTH / 2, atol=1e-7)
    assert validation_errors(stage) == []
    assert "/World/controls" in stage.GetRootLayer().documentation


def test_no_controls_no_scope(cache, tmp_path):
    reader, _ = cache  # the shared synthetic cache has none
    assert reader.manifest.controls == []
    stage = Usd.Stage.Open(export_usd(reader, tmp_path, UsdSpec(layout="single"))["entry"])
    assert not stage.GetPrimAtPath("/World/controls")


def test_exported_curves_read_back_as_curve_input(controls_cache, tmp_path):
    """What a shot's `file` + `prim` (+ `curve` = 0) reads: the BasisCurves' first curve, closed by wrap."""
    entry = export_usd(controls_cache, tmp_path, UsdSpec(layout="single"))["entry"]
    spec = ContourSpec(name="rim_again", file=entry, prim="/World/controls/rim_1")  # the shot schema takes it
    layer_stage = Usd.Stage.Open(spec.file)
    curves = UsdGeom.BasisCurves(layer_stage.GetPrimAtPath(spec.prim))
    counts = list(curves.GetCurveVertexCountsAttr().Get())
    first = np.asarray(curves.GetPointsAttr().Get())[: counts[spec.curve]]
    closed = curves.GetWrapAttr().Get() == UsdGeom.Tokens.periodic
    want = next(c for c in CONTROLS if c["name"] == "rim-1")
    np.testing.assert_array_equal(first, np.asarray(want["points"], dtype=np.float32))
    assert closed == want["closed"] == spec.closed


def test_a_path_and_a_contour_may_share_a_name(tmp_path):
    same = [dict(CONTROLS[0], name="lip"), dict(CONTROLS[1], name="lip")]
    write_synthetic_cache(tmp_path / "cache", particles=50, frames=(1001, 1001), boundary=0, controls=same)
    stage = Usd.Stage.Open(export_usd(CacheReader(tmp_path / "cache"), tmp_path / "usd", UsdSpec())["entry"])
    assert _curve(stage, "lip").GetPrim().GetAttribute("tallow:kind").Get() == "path"
    assert _curve(stage, "lip_contour").GetPrim().GetAttribute("tallow:kind").Get() == "contour"


def test_a_malformed_control_stops_the_export_before_it_writes(tmp_path):
    bad = [dict(CONTROLS[1], points=[[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]])]  # a closed curve of two nodes
    write_synthetic_cache(tmp_path / "cache", particles=50, frames=(1001, 1001), boundary=0, controls=bad)
    with pytest.raises(CacheError, match=r"controls\[0\] \(rim-1\)"):
        export_usd(CacheReader(tmp_path / "cache"), tmp_path / "usd", UsdSpec())
    assert not (tmp_path / "usd").exists()
