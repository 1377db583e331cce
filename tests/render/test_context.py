"""Headless GL contexts (real Mesa: no mocks) and camera framing."""

import ctypes.util

import numpy as np
import pytest

from pipeline.shot.render import CameraSpec
from render.camera import view_camera
from render.context import shader_source


def test_egl_context_reports_its_renderer(gl):
    assert gl.backend == "egl" and gl.renderer and "OpenGL" in gl.describe()


@pytest.mark.skipif(not ctypes.util.find_library("OSMesa"), reason="libosmesa6 not installed")
def test_osmesa_fallback_renders(tmp_path):
    import subprocess
    import sys

    code = (
        "from render.context import create_context; gl = create_context(('osmesa',)); "
        "t = gl.ctx.texture((4, 4), 4); f = gl.ctx.framebuffer([t]); f.use(); f.clear(1, 0, 0, 1); "
        "assert f.read()[:4] == bytes([255, 0, 0, 255]); print(gl.describe())"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)  # own process: own context
    assert proc.returncode == 0, proc.stderr
    assert "osmesa" in proc.stdout


def test_shader_includes_and_defines():
    src = shader_source("depth.frag", {"SPLAT_ELLIPSOID": "1"})
    assert src.startswith("#version 330\n#define SPLAT_ELLIPSOID 1")
    assert "#include" not in src and src.count("struct Hit") == 1


@pytest.mark.parametrize("preset", ["front", "three_quarter", "side", "top"])
def test_preset_cameras_frame_the_box(preset):
    lo, hi = np.array([-0.1, 0.0, -0.05]), np.array([0.1, 0.2, 0.05])
    cam = view_camera(CameraSpec(preset=preset), (160, 90), (lo, hi))
    corners = np.array([[x, y, z, 1.0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    clip = corners @ cam.view_proj.T
    ndc = clip[:, :3] / clip[:, 3:]
    assert np.all(np.abs(ndc[:, :2]) <= 1.0) and np.all(np.abs(ndc[:, 2]) <= 1.0)
