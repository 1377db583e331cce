"""USD points: write, reopen with pxr.Usd, compare with the cache; both layouts; validators."""

import shutil

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom

from pipeline.cache import CacheError
from pipeline.shot.export import UsdSpec
from render.export.usd_points import export_usd
from render.export.usd_primvars import PrimvarError

from .conftest import FRAMES, fluid, validation_errors

OBJECTS = {"blob": 0, "drip": 2}  # synthetic cache: object index of each fluid object (1 is the collider)


@pytest.fixture(scope="module", params=["single", "clips"])
def exported(request, cache, tmp_path_factory):
    reader, arrays = cache
    out = tmp_path_factory.mktemp(f"usd_{request.param}")
    figures = export_usd(reader, out, UsdSpec(layout=request.param))
    return figures, Usd.Stage.Open(figures["entry"]), arrays


def test_layout_and_figures(exported, cache):
    figures, stage, arrays = exported
    assert figures["frames"] == FRAMES[1] - FRAMES[0] + 1
    assert figures["points"] == sum(len(fluid(a)["id"]) for a in arrays.values())
    root = stage.GetRootLayer()
    if figures["layout"] == "clips":
        clips = Usd.ClipsAPI(stage.GetPrimAtPath("/World/fluid")).GetClipAssetPaths()
        assert len(clips) == figures["frames"]
    else:
        assert not Usd.ClipsAPI(stage.GetPrimAtPath("/World/fluid")).GetClipAssetPaths()
        assert root.subLayerPaths == []


def test_stage_metrics(exported):
    _, stage, _ = exported
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert stage.GetTimeCodesPerSecond() == 24.0 and stage.GetFramesPerSecond() == 24.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == FRAMES
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/World")
    layer = stage.GetRootLayer()  # on the entry layer itself: StitchClips writes none of these
    for key in ("metersPerUnit", "upAxis", "timeCodesPerSecond", "framesPerSecond", "defaultPrim"):
        assert layer.pseudoRoot.HasInfo(key), key


def test_every_sample_matches_the_cache(exported):
    _, stage, arrays = exported
    for name, index in OBJECTS.items():
        points = UsdGeom.Points(stage.GetPrimAtPath(f"/World/fluid/{name}"))
        assert points, name
        assert points.GetWidthsInterpolation() == UsdGeom.Tokens.vertex
        for f, a in arrays.items():
            want = fluid(a, index)
            assert len(points.GetPointsAttr().Get(f)) == len(want["id"])
            np.testing.assert_array_equal(np.asarray(points.GetIdsAttr().Get(f)), want["id"])
            np.testing.assert_array_equal(np.asarray(points.GetPointsAttr().Get(f)), want["position"])
            np.testing.assert_array_equal(np.asarray(points.GetVelocitiesAttr().Get(f)), want["velocity"])
            np.testing.assert_allclose(np.asarray(points.GetWidthsAttr().Get(f)), 2 * want["radius"], rtol=1e-6)
            extent = np.asarray(points.GetExtentAttr().Get(f))
            r = want["radius"][:, None]
            np.testing.assert_allclose(
                extent, [(want["position"] - r).min(0), (want["position"] + r).max(0)], rtol=1e-6, atol=1e-7
            )


def test_primvars_values_and_units(exported):
    _, stage, arrays = exported
    api = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/fluid/blob"))
    for f, a in arrays.items():
        want = fluid(a, OBJECTS["blob"])
        got = {
            n: np.asarray(api.GetPrimvar(n).Get(f)) for n in ("temperature", "temperature_c", "phase", "split_level")
        }
        np.testing.assert_array_equal(got["temperature"], want["temperature"])
        np.testing.assert_allclose(got["temperature_c"], want["temperature"] - 273.15, atol=1e-4)
        np.testing.assert_array_equal(got["phase"], want["phase"])
        np.testing.assert_array_equal(got["split_level"], want["split_level"])
    for name, unit in (("temperature", "K"), ("temperature_c", "°C")):
        primvar = api.GetPrimvar(name)
        assert primvar.GetInterpolation() == UsdGeom.Tokens.vertex
        assert primvar.GetAttr().GetCustomDataByKey("tallow:unit") == unit
        assert unit in primvar.GetAttr().GetDocumentation()


def test_time_samples_are_the_frames(exported):
    _, stage, arrays = exported
    attr = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid/blob")).GetPointsAttr()
    assert attr.GetTimeSamples() == [float(f) for f in arrays]


def test_boundary_particles_are_not_points(exported):
    _, stage, arrays = exported
    exported_ids = set()
    for name in OBJECTS:
        ids = UsdGeom.Points(stage.GetPrimAtPath(f"/World/fluid/{name}")).GetIdsAttr().Get(FRAMES[0])
        exported_ids |= set(np.asarray(ids).tolist())
    a = arrays[FRAMES[0]]
    assert not exported_ids & set(a["id"][a["phase"] == 2].tolist())
    assert not stage.GetPrimAtPath("/World/fluid/plate")


def test_every_validator_passes(exported):
    _, stage, _ = exported
    assert validation_errors(stage) == []


def test_clip_stage_resolves_every_frame(cache, tmp_path):
    reader, arrays = cache
    figures = export_usd(reader, tmp_path, UsdSpec(layout="clips"))
    clip_files = sorted((tmp_path / "clips").glob("*.usdc"))
    assert [p.name for p in clip_files] == [f"synthetic.{f}.usdc" for f in arrays]
    stage = Usd.Stage.Open(figures["entry"])
    ids = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid/blob")).GetIdsAttr()
    for f, a in arrays.items():  # each frame comes from its own clip, count and all
        np.testing.assert_array_equal(np.asarray(ids.Get(f)), fluid(a, 0)["id"])
    # between frames the sample is held, never an interpolation of arrays of different lengths
    assert len(ids.Get(FRAMES[0] + 0.5)) == len(fluid(arrays[FRAMES[0]], 0)["id"])
    # every reference is relative: the folder can be copied elsewhere and still resolves
    moved = shutil.copytree(tmp_path, tmp_path.parent / f"{tmp_path.name}_moved")
    stage = Usd.Stage.Open(str(moved / "synthetic.usdc"))
    last = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid/blob")).GetIdsAttr().Get(FRAMES[1])
    np.testing.assert_array_equal(np.asarray(last), fluid(arrays[FRAMES[1]], 0)["id"])


def test_auto_layout_follows_the_size_threshold(cache, tmp_path):
    reader, _ = cache
    assert export_usd(reader, tmp_path / "a", UsdSpec(layout="auto"))["layout"] == "single"
    assert export_usd(reader, tmp_path / "b", UsdSpec(layout="auto", single_max_mb=1e-3))["layout"] == "clips"


def test_frame_subset_and_reexport(cache, tmp_path):
    reader, arrays = cache
    export_usd(reader, tmp_path, UsdSpec(layout="clips"))
    calls = []
    figures = export_usd(
        reader, tmp_path, UsdSpec(layout="clips"), frame_range=(1002, 1003), progress=lambda *a: calls.append(a)
    )
    assert calls == [("usd", 1, 2, "frame 1002"), ("usd", 2, 2, "frame 1003")]
    stage = Usd.Stage.Open(figures["entry"])
    stage.Reload()
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1002, 1003)
    assert sorted(p.name for p in (tmp_path / "clips").iterdir()) == ["synthetic.1002.usdc", "synthetic.1003.usdc"]
    points = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid/blob"))
    assert points.GetPointsAttr().GetTimeSamples() == [1002.0, 1003.0]
    assert figures["points"] == sum(len(fluid(arrays[f])["id"]) for f in (1002, 1003))


def test_missing_frames_and_unknown_primvars_are_refused(cache, tmp_path):
    reader, _ = cache
    with pytest.raises(CacheError, match=r"frame 1005: not in the cache"):
        export_usd(reader, tmp_path, UsdSpec(), frame_range=(1003, 1006))
    with pytest.raises(PrimvarError, match="'viscosity' is not a cache attribute"):
        export_usd(reader, tmp_path, UsdSpec(primvars=("temperature", "viscosity")))
