"""The full USD stage of a small real shot: points, the VDB volume, the wax surface, camera, lights
and material, checked through usd-core (and every registered validator) against the cache."""

import json
import os
import shutil

import numpy as np
import pytest
import trimesh
from pxr import Usd, UsdGeom, UsdLux, UsdShade, UsdVol

from pipeline.cache import CacheReader
from render.export.fluid import fluid_selection
from render.export.surface import particle_volume

from .conftest import has_pyopenvdb, validation_errors
from .scene_shot import FRAMES, small_candle_toml, tallow

SURFACE_VOLUME_TOLERANCE = 0.05  # the bar: enclosed volume within 5 % of N x particle volume


@pytest.fixture(scope="module")
def run(tmp_path_factory, small_candle_cache):
    """(shot file, run folder, the export's figures) of the small candle, exported once."""
    folder = tmp_path_factory.mktemp("small_candle")
    shot = folder / "candle.toml"
    shot.write_text(small_candle_toml())
    out = folder / "run"
    shutil.copytree(small_candle_cache, out / "cache")
    stages = "usd,vdb" if has_pyopenvdb() else "usd"
    exp = tallow("export", shot, "--out", out, "--stages", stages)
    assert exp.returncode == 0, exp.stderr[-2000:]
    return shot, out, json.loads(exp.stdout)["stages"]


def frames():
    return list(range(FRAMES[0], FRAMES[1] + 1))


def fluid_arrays(out, frame):
    reader = CacheReader(out / "cache")
    with reader.frame(frame) as fr:
        sel = fluid_selection(fr)
        return {k: np.array(fr[k][sel]) for k in ("id", "position", "radius", "h", "temperature")}


def test_the_surface_encloses_the_particles_volume(run):
    _, out, figures = run
    stage = Usd.Stage.Open(str(out / "usd" / "candle.usdc"))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/surface/candle"))
    assert mesh.GetPointsAttr().GetTimeSamples() == frames()
    for f in frames():
        points = np.array(mesh.GetPointsAttr().Get(f))
        faces = np.array(mesh.GetFaceVertexIndicesAttr().Get(f)).reshape(-1, 3)
        assert set(mesh.GetFaceVertexCountsAttr().Get(f)) == {3}
        surface = trimesh.Trimesh(points, faces, process=False)
        assert surface.is_watertight and surface.is_winding_consistent
        want = particle_volume(fluid_arrays(out, f)["radius"])
        assert surface.volume == pytest.approx(want, rel=SURFACE_VOLUME_TOLERANCE), f
        normals = np.array(mesh.GetNormalsAttr().Get(f))
        assert normals.shape == points.shape and np.allclose(np.linalg.norm(normals, axis=1), 1, atol=1e-4)
        # outward: normals point away from the body's centre on average
        assert np.mean(np.sum(normals * (points - points.mean(0)), axis=1)) > 0
        temperature = np.array(UsdGeom.PrimvarsAPI(mesh).GetPrimvar("temperature").Get(f))
        cache_t = fluid_arrays(out, f)["temperature"]
        assert (
            len(temperature) == len(points) and cache_t.min() <= temperature.min() <= temperature.max() <= cache_t.max()
        )
        # the files on request hold the same mesh
        for ext in ("obj", "ply"):
            file = out / "usd" / "surface" / f"candle.{f:04d}.{ext}"
            loaded = trimesh.load(file, force="mesh", process=False)
            assert loaded.volume == pytest.approx(surface.volume, rel=1e-4), (ext, f)
            assert (b"\nvn " if ext == "obj" else b"property float nx") in file.read_bytes()  # normals written
    assert abs(figures["usd"]["surface_volume_ratio_worst"] - 1) <= SURFACE_VOLUME_TOLERANCE
    assert figures["usd"]["surface_files"] == 2 * len(frames())
    # `tallow export` runs usd before vdb: the stage named the files before they existed
    assert figures["usd"]["vdb_pending"] == len(frames())


def test_the_volume_references_each_frames_vdb(run):
    _, out, _ = run
    stage = Usd.Stage.Open(str(out / "usd" / "candle.usdc"))
    volume = UsdVol.Volume(stage.GetPrimAtPath("/World/volume/candle"))
    assert set(volume.GetFieldPaths()) == {"density", "temperature", "vel"}
    for name, path in volume.GetFieldPaths().items():
        asset = UsdVol.OpenVDBAsset(stage.GetPrimAtPath(path))
        assert asset.GetFieldNameAttr().Get() == name
        attr = asset.GetFilePathAttr()
        assert attr.GetTimeSamples() == frames()
        for f in frames():
            value = attr.Get(f)
            assert value.path == f"../vdb/candle.{f:04d}.vdb"  # relative: the run folder moves whole
            if has_pyopenvdb():
                assert os.path.isfile(value.resolvedPath), value


def test_camera_lights_and_material_follow_the_shot(run):
    _, out, _ = run
    stage = Usd.Stage.Open(str(out / "usd" / "candle.usdc"))
    camera = UsdGeom.Camera(stage.GetPrimAtPath("/World/camera")).GetCamera(FRAMES[0])
    # [render.camera] of shots/candle.toml: position (0, 0.07, 0.16), look_at (0, 0.04, 0), fov 40, 1280x720 (the default)
    assert camera.GetFieldOfView(camera.FOVVertical) == pytest.approx(40.0, abs=1e-4)  # degrees
    assert camera.aspectRatio == pytest.approx(640 / 360, rel=1e-6)
    to_world = np.array(camera.transform).T
    assert np.allclose(to_world[:3, 3], (0.0, 0.07, 0.16), atol=1e-6)
    forward = -to_world[:3, 2]
    want = np.array((0.0, -0.03, -0.16)) / np.linalg.norm((0.0, -0.03, -0.16))
    assert np.allclose(forward, want, atol=1e-6)
    key = UsdLux.DistantLight(stage.GetPrimAtPath("/World/lights/key"))
    assert key and key.GetIntensityAttr().Get() > 0
    flame = UsdLux.SphereLight(stage.GetPrimAtPath("/World/lights/heat_sources/flame"))
    assert flame.GetRadiusAttr().Get() == pytest.approx(0.004)
    assert np.allclose(UsdGeom.Xformable(flame).ComputeLocalToWorldTransform(0).ExtractTranslation(), (0, 0.074, 0))
    for path in ("/World/fluid/candle", "/World/surface/candle"):
        bound, _ = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(path)).ComputeBoundMaterial()
        assert bound.GetPath() == "/World/looks/wax"


def test_ids_as_an_int_primvar(run):
    _, out, _ = run
    stage = Usd.Stage.Open(str(out / "usd" / "candle.usdc"))
    primvar = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/fluid/candle")).GetPrimvar("id")
    assert str(primvar.GetTypeName()) == "int[]" and primvar.GetInterpolation() == "vertex"
    for f in frames():
        assert np.array_equal(np.array(primvar.Get(f)), fluid_arrays(out, f)["id"])


def test_the_full_stage_passes_every_validator(run):
    _, out, _ = run
    stage = Usd.Stage.Open(str(out / "usd" / "candle.usdc"))
    for path in ("/World/fluid/candle", "/World/volume/candle", "/World/surface/candle", "/World/camera"):
        assert stage.GetPrimAtPath(path), path
    assert validation_errors(stage) == []


@pytest.mark.parametrize(
    "keys, named",
    [
        ("surface_iso = 1.5", "export.usd.surface_iso"),
        ('surface_files = ["stl"]', "export.usd.surface_files"),
        ("surface_smoothing = -1", "export.usd.surface_smoothing"),
    ],
)
def test_bad_surface_keys_are_refused(tmp_path, keys, named):
    shot = tmp_path / "candle.toml"
    shot.write_text(small_candle_toml().replace('surface_files = ["obj", "ply"]', keys))
    proc = tallow("check", shot)
    assert proc.returncode == 2 and named in proc.stderr and str(shot) in proc.stderr, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["candle.toml"]


def test_the_clips_layout_holds_the_same_scene(run, tmp_path):
    shot, out, _ = run
    clips_shot = tmp_path / "candle.toml"
    clips_shot.write_text(shot.read_text().replace("[export.usd]\n", '[export.usd]\nlayout = "clips"\n'))
    clips_out = tmp_path / "run"
    shutil.copytree(out / "cache", clips_out / "cache")
    proc = tallow("export", clips_shot, "--out", clips_out, "--stages", "usd")
    assert proc.returncode == 0, proc.stderr[-2000:]
    figures = json.loads(proc.stdout)["stages"]["usd"]
    assert figures["layout"] == "clips" and figures["vdb_pending"] == len(frames())  # no VDB stage ran here
    stage = Usd.Stage.Open(str(clips_out / "usd" / "candle.usdc"))
    # the validators see the volume's files missing until the VDB stage writes them
    assert sum("UnresolvableDependency" in e for e in validation_errors(stage)) == len(frames())
    if (out / "vdb").is_dir():
        shutil.copytree(out / "vdb", clips_out / "vdb")
    stage = Usd.Stage.Open(str(clips_out / "usd" / "candle.usdc"))
    single = Usd.Stage.Open(str(out / "usd" / "candle.usdc"))
    for f in frames():
        for path, attr in (("/World/fluid/candle", "points"), ("/World/surface/candle", "points")):
            got = np.array(stage.GetPrimAtPath(path).GetAttribute(attr).Get(f))
            assert np.array_equal(got, np.array(single.GetPrimAtPath(path).GetAttribute(attr).Get(f))), (path, f)
        ids = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/fluid/candle")).GetPrimvar("id").Get(f)
        assert np.array_equal(np.array(ids), fluid_arrays(out, f)["id"])
    assert stage.GetPrimAtPath("/World/camera") and stage.GetPrimAtPath("/World/volume/candle/density")
    if (clips_out / "vdb").is_dir():
        assert validation_errors(stage) == []


def test_a_render_light_may_share_a_heat_sources_name(run, tmp_path):
    shot, out, _ = run
    lit = tmp_path / "candle.toml"
    lit.write_text(
        shot.read_text() + '\n[[render.lights]]\nname = "flame"\nposition = [0.05, 0.1, 0.05]\nintensity = 0.01\n'
    )
    lit_out = tmp_path / "run"
    shutil.copytree(out / "cache", lit_out / "cache")
    proc = tallow("export", lit, "--out", lit_out, "--stages", "usd")
    assert proc.returncode == 0, proc.stderr[-2000:]
    stage = Usd.Stage.Open(str(lit_out / "usd" / "candle.usdc"))
    render = UsdLux.SphereLight(stage.GetPrimAtPath("/World/lights/render/flame"))
    heat = UsdLux.SphereLight(stage.GetPrimAtPath("/World/lights/heat_sources/flame"))
    assert render.GetTreatAsPointAttr().Get() and render.GetIntensityAttr().Get() == pytest.approx(0.01)
    assert heat.GetRadiusAttr().Get() == pytest.approx(0.004) and not heat.GetTreatAsPointAttr().Get()


def test_the_shot_can_switch_each_part_off(run, tmp_path):
    shot, out, _ = run
    plain = tmp_path / "candle.toml"
    plain.write_text(
        shot.read_text().replace("[export.usd]\n", "[export.usd]\nvolume = false\nsurface = false\nscene = false\n")
    )
    plain_out = tmp_path / "run"
    shutil.copytree(out / "cache", plain_out / "cache")
    proc = tallow("export", plain, "--out", plain_out, "--stages", "usd")
    assert proc.returncode == 0, proc.stderr[-2000:]
    figures = json.loads(proc.stdout)["stages"]["usd"]
    assert "vdb_pending" not in figures and "surface_volume_ratio_worst" not in figures
    stage = Usd.Stage.Open(str(plain_out / "usd" / "candle.usdc"))
    children = [p.GetName() for p in stage.GetPrimAtPath("/World").GetChildren()]
    assert children == ["fluid", "colliders"]
    assert not (plain_out / "usd" / "surface").exists()
    assert validation_errors(stage) == []
