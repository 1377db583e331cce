"""A real client: Blender 4.5 (the bpy module, in its own environment .venv-blender that `make
test` builds) imports the small candle's stage headless; what it shows must match the cache.

Blender turns the Y-up stage to its Z-up world: a stage point (x, y, z) is Blender's (x, -z, y).
"""

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from pipeline.cache import CacheReader
from pipeline.shot import load_shot
from render.camera import view_camera
from render.export.fluid import fluid_selection
from render.export.splat import splat

from .conftest import has_pyopenvdb
from .scene_shot import FRAMES, REPO, small_candle_toml, tallow

HERE = Path(__file__).resolve().parent
BLENDER_PYTHON = Path(os.environ.get("TALLOW_BLENDER_PYTHON", REPO / ".venv-blender" / "bin" / "python"))
VOXEL = 0.004  # the small candle's spacing: the VDB stage's default voxel size
FLOAT_TOL = 1e-6  # m: float32 positions through USD and Blender


def missing(message: str):
    if os.environ.get("CI") == "true":
        pytest.fail(message)  # CI builds both: a missing client is a broken set-up, not a skip
    pytest.skip(message)


def blender_python() -> Path:
    if not BLENDER_PYTHON.is_file():
        missing(f"{BLENDER_PYTHON} is missing: run `make blender` (make test does)")
    return BLENDER_PYTHON


def to_stage(bounds) -> np.ndarray:
    """Blender world bounds [[lo], [hi]] (Z up) -> stage bounds (Y up)."""
    (lx, ly, lz), (hx, hy, hz) = bounds
    return np.array([[lx, lz, -hy], [hx, hz, -ly]])


def by_parent(objects: dict, parent: str) -> dict:
    found = [o for o in objects.values() if o.get("parent") == parent]
    assert len(found) == 1, (parent, objects.keys())
    return found[0]


@pytest.fixture(scope="module")
def imported(tmp_path_factory, request):
    python = blender_python()
    if not has_pyopenvdb():
        missing("the volume needs the VDB stage: apt-get install python3-openvdb (make system does)")
    small_candle_cache = request.getfixturevalue("small_candle_cache")  # simulated only with a client to run
    folder = tmp_path_factory.mktemp("blender_client")
    shot = folder / "candle.toml"
    shot.write_text(small_candle_toml(surface_files="[]"))
    out = folder / "run"
    shutil.copytree(small_candle_cache, out / "cache")
    proc = tallow("export", shot, "--out", out)
    assert proc.returncode == 0, proc.stderr[-2000:]
    frames = ",".join(str(f) for f in range(FRAMES[0], FRAMES[1] + 1))
    proc = subprocess.run(
        [str(python), str(HERE / "blender_import.py"), str(out / "usd" / "candle.usdc"), frames, "1280x720"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = next(x for x in proc.stdout.splitlines() if x.startswith("TALLOW-JSON "))
    return shot, out, json.loads(line.removeprefix("TALLOW-JSON "))


def test_blender_imports_the_shot_frame_range(imported):
    _, _, report = imported
    assert report["import"] == ["FINISHED"] and report["blender"].startswith("4.5")
    assert report["frame_range"] == list(FRAMES) and report["fps"] == 24


def test_blender_shows_the_cache_per_frame(imported):
    _, out, report = imported
    reader = CacheReader(out / "cache")
    stage = Usd.Stage.Open(str(out / "usd" / "candle.usdc"))
    for f in range(FRAMES[0], FRAMES[1] + 1):
        objects = report["frames"][str(f)]
        with reader.frame(f) as fr:
            sel = fluid_selection(fr)
            pos, ids, h, mass = (np.array(fr[k][sel]) for k in ("position", "id", "h", "mass"))
        points = by_parent(objects, "fluid")
        assert points["type"] == "POINTCLOUD" and points["count"] == len(pos)
        assert {"id", "velocity", "radius", "temperature", "temperature_c", "phase"} <= set(points["attributes"])
        assert points["id_type"] == "INT" and points["id_range"] == [int(ids.min()), int(ids.max())]
        particle_box = np.stack([pos.min(0), pos.max(0)])
        assert np.allclose(to_stage(points["bounds"]), particle_box, atol=FLOAT_TOL), f
        # the volume where the VDB stage put it: the box of the voxels with density, within a voxel
        # (Blender's Volume to Mesh closes the low faces on that box and the high ones a voxel out)
        volume = by_parent(objects, "volume")
        assert volume["type"] == "VOLUME" and volume["grids"] == ["density", "temperature", "vel"]
        assert volume["is_sequence"] and Path(volume["frame_file"]) == out / "vdb" / f"candle.{f:04d}.vdb"
        block = splat(pos, mass, h, VOXEL)
        filled = np.argwhere(block.density > 0) + block.origin
        voxel_box = np.stack([filled.min(0) - 0.5, filled.max(0) + 0.5]) * VOXEL
        assert np.abs(to_stage(volume["bounds"]) - voxel_box).max() <= VOXEL + FLOAT_TOL, f
        surface = by_parent(objects, "surface")
        written = UsdGeom.Mesh(stage.GetPrimAtPath("/World/surface/candle"))
        assert surface["type"] == "MESH" and surface["materials"] == ["wax"]
        assert surface["count"] == len(written.GetPointsAttr().Get(f)) > 0
        assert surface["faces"] == len(written.GetFaceVertexCountsAttr().Get(f))
        assert "temperature" in surface["attributes"]
        radius = VOXEL / 2
        body = particle_box + np.array([[-radius], [radius]])
        assert np.abs(to_stage(surface["bounds"]) - body).max() <= VOXEL + FLOAT_TOL, f


def test_blender_frames_the_points_as_the_preview_does(imported):
    """Blender's camera puts each point where tallow's render camera does, to a tenth of a pixel."""
    shot_file, out, report = imported
    shot = load_shot(shot_file)
    spec = shot.spec.render
    width, height = spec.resolution
    camera = view_camera(spec.camera, spec.resolution, (np.array(shot.spec.domain.min), np.array(shot.spec.domain.max)))
    reader = CacheReader(out / "cache")
    for f in range(FRAMES[0], FRAMES[1] + 1):
        blender_xy = np.array(by_parent(report["frames"][str(f)], "fluid")["image_xy"])
        with reader.frame(f) as fr:
            pos = np.array(fr["position"][fluid_selection(fr)])[: len(blender_xy)].astype(np.float64)
        clip = np.c_[pos, np.ones(len(pos))] @ camera.view_proj.T
        tallow_xy = (clip[:, :2] / clip[:, 3:] + 1) / 2  # 0..1 from the bottom left, as Blender's
        assert len(blender_xy) > 0 and ((0 < tallow_xy) & (tallow_xy < 1)).all()
        pixels = np.abs(blender_xy - tallow_xy) * (width, height)
        assert pixels.max() < 0.1, (f, pixels.max())


def test_blender_gets_the_render_camera_and_lights(imported):
    _, _, report = imported
    objects = report["frames"][str(FRAMES[0])]
    camera = next(o for o in objects.values() if o["type"] == "CAMERA")
    assert np.degrees(camera["angle_y"]) == pytest.approx(40.0, abs=1e-3)  # [render.camera].fov_deg
    assert camera["sensor_width"] / camera["sensor_height"] == pytest.approx(640 / 360, rel=1e-5)
    assert np.allclose(camera["location"], (0.0, -0.16, 0.07), atol=1e-6)  # the shot's (0, 0.07, 0.16), Z up
    lights = sorted(o["light"] for o in objects.values() if o["type"] == "LIGHT")
    assert lights == ["POINT", "SUN"]  # the flame (heat source) and the key light
