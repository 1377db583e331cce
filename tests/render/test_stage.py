"""The render stage end to end: shot file + synthetic cache -> PNG / EXR / contact sheet, and the CLI."""

import logging
import subprocess

import cases
import numpy as np
import pytest

from pipeline.cache import CORE_ATTRIBUTES, CacheWriter, Manifest
from pipeline.shot import load_shot
from pipeline.stages import RunDirs, RunOptions

SHOT = """
[shot]
name = "stage_test"
frames = [1001, 1002]

[domain]
min = [-0.06, -0.01, -0.06]
max = [0.06, 0.08, 0.06]

[[objects]]
name = "wax"
material = "paraffin"
shape = {{ type = "sphere", center = [0.0, 0.03, 0.0], radius = 0.015 }}
spacing = 0.004

[[colliders]]
name = "plate"
shape = {{ type = "box", min = [-0.05, -0.008, -0.05], max = [0.05, 0.0, 0.05] }}

[render]
resolution = [96, 64]
camera = {{ preset = "three_quarter", fov_deg = 35.0 }}
lights = [{{ name = "flame", position = [0.02, 0.06, -0.03] }}]
output = {{ exr = {exr} }}
"""


def make_run(tmp_path, exr=True):
    shot_file = tmp_path / "stage_test.toml"
    shot_file.write_text(SHOT.format(exr=str(exr).lower()))
    shot = load_shot(shot_file)
    dirs = RunDirs(tmp_path / "run")
    manifest = Manifest(
        shot_name=shot.name,
        shot_hash=shot.hash,
        code_version="tests",
        fps=24.0,
        frame_start=1001,
        frame_end=1002,
        attributes=CORE_ATTRIBUTES,
        solver={},
        objects=[
            {"name": "wax", "kind": "object", "material": "paraffin"},
            {"name": "plate", "kind": "collider", "material": None},
        ],
    )
    writer = CacheWriter(dirs.cache, manifest)
    for k, frame in enumerate((1001, 1002)):
        arrays = cases.droplet_on_slab()
        arrays["position"] = arrays["position"] + np.float32(0.002 * k)
        writer.write_frame(frame, arrays)
    writer.finalize("complete")
    return shot_file, shot, dirs


def test_stage_writes_frames_aovs_and_contact_sheet(tmp_path, caplog):
    shot_file, shot, dirs = make_run(tmp_path, exr=True)
    calls = []
    with caplog.at_level(logging.INFO, logger="tallow"):
        figures = pipeline_render(shot, dirs, calls)
    for frame in (1001, 1002):
        assert (dirs.render / f"stage_test.{frame:04d}.png").is_file()
    assert calls == [("render", 1, 2, "frame 1001"), ("render", 2, 2, "frame 1002")]
    assert figures["frames"] == 2 and figures["seconds_per_frame"] > 0
    assert set(figures["pass_seconds_per_frame"]) >= {"depth", "smoothing", "shading", "shadow_map"}
    assert "GL renderer" in caplog.text and "OpenGL" in figures["gl_renderer"]
    assert (dirs.render / "stage_test.contact_sheet.png").is_file()

    import OpenEXR  # the real reader

    with OpenEXR.File(str(dirs.render / "stage_test.1001.exr")) as f:
        channels = f.channels()
        assert {"RGBA", "Z", "N.X", "N.Y", "N.Z", "thickness"} <= set(channels)
        rgba, z, thickness = channels["RGBA"].pixels, channels["Z"].pixels, channels["thickness"].pixels
    assert rgba.shape == (64, 96, 4) and z.shape == (64, 96)
    covered = z > 0
    alpha = rgba[..., 3]
    assert alpha.min() >= 0 and alpha.max() <= 1 and (alpha[covered] == 1).mean() > 0.9 and (alpha == 0).any()
    # anti-aliased edges: partial coverage only within 2 pixels of where coverage changes
    from scipy.ndimage import maximum_filter, minimum_filter

    inside = alpha >= 0.5
    edge = maximum_filter(inside, size=5) & ~minimum_filter(inside, size=5)
    partial = (alpha > 0) & (alpha < 1)
    assert partial.any() and not (partial & ~edge).any()
    # the thickness buffer is half size: silhouette pixels may round either way
    assert covered.any() and (thickness[covered] > 0).mean() > 0.8 and (thickness[~covered] == 0).mean() > 0.8


def pipeline_render(shot, dirs, calls):
    from render.stage import render_stage

    return render_stage(shot, dirs, RunOptions(frames=(1001, 1002), progress=lambda *a: calls.append(a)))


def test_tallow_render_command(tmp_path, tallow_cmd):
    shot_file, shot, dirs = make_run(tmp_path, exr=False)
    proc = subprocess.run(
        [*tallow_cmd, "render", str(shot_file), "--out", str(dirs.root), "--frames", "1002:1002"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert (dirs.render / "stage_test.1002.png").is_file()
    assert not (dirs.render / "stage_test.1001.png").exists()
    logs = list(dirs.logs.glob("*.log"))
    assert logs and "GL renderer" in logs[0].read_text()


def test_cache_of_another_shot_is_refused(tmp_path):
    from pipeline.cache import CacheError
    from render.stage import render_stage

    shot_file, shot, dirs = make_run(tmp_path)
    other = load_shot(shot_file).spec.model_copy(update={"shot": shot.spec.shot.model_copy(update={"name": "x"})})
    with pytest.raises(CacheError, match="stage_test"):
        render_stage(
            type(shot)(shot.path, other, shot.materials, shot.assets, shot.hash), dirs, RunOptions(frames=(1001, 1001))
        )
