"""`tallow view --screenshot`: a headless render through VTK's off-screen window (EGL, OSMesa), through
the real console script; bad input exits 2 and leaves no PNG."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from render.export.synthetic import write_synthetic_cache

REPO = Path(__file__).resolve().parents[2]


def run(cmd, *args, env=None):
    return subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, timeout=300, env=env)


def headless() -> dict:
    env = dict(os.environ)
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    return env


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("view") / "cache"
    write_synthetic_cache(folder, particles=400, boundary=60)
    return folder


def shoot(tallow_cmd, cache_dir, png, *args):
    proc = run(tallow_cmd, "view", cache_dir, "--screenshot", png, "--size", "320x240", *args, env=headless())
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout), np.asarray(Image.open(png).convert("RGB"), dtype=np.int16)


def test_screenshot_renders_headless_and_changes_with_the_colour(tallow_cmd, cache_dir, tmp_path):
    info, temperature = shoot(tallow_cmd, cache_dir, tmp_path / "t.png", "--frame", "1002")
    assert info["window"] in ("vtkEGLRenderWindow", "vtkOSOpenGLRenderWindow")
    assert info["frame"] == 1002 and info["unit"] == "K" and info["fluid_particles"] > 0
    assert temperature.shape == (240, 320, 3)
    drawn = (temperature != 255).any(axis=2)  # the background is white
    assert drawn.mean() > 0.05, f"only {drawn.mean():.1%} of the image is drawn"
    assert len(np.unique(temperature.reshape(-1, 3), axis=0)) > 50  # shaded, coloured spheres, a scalar bar
    _, speed = shoot(tallow_cmd, cache_dir, tmp_path / "s.png", "--frame", "1002", "--color", "speed")
    _, phase = shoot(tallow_cmd, cache_dir, tmp_path / "p.png", "--frame", "1002", "--color", "phase")
    for other, name in ((speed, "speed"), (phase, "phase")):
        changed = (np.abs(other - temperature) > 8).any(axis=2).mean()
        assert changed > 0.02, f"--color {name} changed only {changed:.2%} of the pixels"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temp PNG left


def test_the_default_frame_is_the_last_on_disk(tallow_cmd, cache_dir, tmp_path):
    info, _ = shoot(tallow_cmd, cache_dir, tmp_path / "last.png", "--color", "split_level")
    assert info["frame"] == 1004


def test_a_damaged_frame_exits_2_naming_it_and_writes_no_png(tallow_cmd, tmp_path):
    folder = tmp_path / "cache"
    write_synthetic_cache(folder, particles=100, boundary=0)
    bad = folder / "particles.1002.npz"
    bad.write_bytes(bad.read_bytes()[:400])
    png = tmp_path / "out.png"
    proc = run(tallow_cmd, "view", folder, "--frame", "1002", "--screenshot", png, env=headless())
    assert proc.returncode == 2 and str(bad) in proc.stderr and "frame 1002" in proc.stderr, proc.stderr
    proc = run(tallow_cmd, "view", folder, "--frame", "1009", "--screenshot", png, env=headless())
    assert proc.returncode == 2 and str(folder / "particles.1009.npz") in proc.stderr, proc.stderr
    assert "not in the cache" in proc.stderr
    assert list(tmp_path.iterdir()) == [folder]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--color", "colour"], "--color 'colour': expected one of"),
        (["--screenshot", "{tmp}/missing/out.png"], "is not one"),
        (["--screenshot", "{tmp}/out.jpg"], "expected a .png file name"),
        ([], "pass --screenshot PNG"),  # no display, no screenshot
    ],
)
def test_bad_arguments_exit_2(tallow_cmd, cache_dir, tmp_path, args, message):
    args = [a.format(tmp=tmp_path) for a in args]
    if "--screenshot" not in args and args:
        args += ["--screenshot", str(tmp_path / "x.png")]
    proc = run(tallow_cmd, "view", cache_dir, *args, env=headless())
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_not_a_cache_exits_2(tallow_cmd, tmp_path):
    proc = run(tallow_cmd, "view", tmp_path, "--screenshot", tmp_path / "x.png", env=headless())
    assert proc.returncode == 2 and "not a tallow cache" in proc.stderr


def test_check_loads_neither_pyvista_nor_vtk():
    code = (
        "import sys; from pipeline.cli import main; main(['check', 'shots/wax_slope.toml']); "
        "assert not {'pyvista', 'vtkmodules', 'vtk'} & set(sys.modules), 'VTK loaded by tallow check'"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
