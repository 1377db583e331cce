"""[render.controls]: the cache manifest's flow-control curves drawn over real renders."""

import cases
import numpy as np
import pytest

from pipeline.cache import CacheError
from pipeline.shot import load_shot
from pipeline.stages import RunDirs, RunOptions
from render.camera import view_camera
from render.output import to_8bit
from render.stage import render_arrays

BOUNDS = (np.array([-0.06, -0.01, -0.06]), np.array([0.06, 0.06, 0.06]))  # frames the camera
PATH = (0.1, 0.8, 1.0)
CONTOUR = (1.0, 0.3, 0.8)
WIDTH_PX = 3.0  # the pixel holding a point of the centre line is then fully covered
CONTROLS = [
    {  # above the two balls, against the background
        "name": "over",
        "kind": "path",
        "closed": False,
        "points": [[-0.03, 0.04, 0.0], [0.0, 0.042, 0.0], [0.03, 0.04, 0.0]],
        "ranges": {"influence": 0.01},
    },
    {  # a square ring around the hot ball at its centre's height: the front edge before it, the back one behind
        "name": "ring",
        "kind": "contour",
        "closed": True,
        "points": [[-0.002, 0.014, 0.02], [0.038, 0.014, 0.02], [0.038, 0.014, -0.02], [-0.002, 0.014, -0.02]],
        "ranges": {"inner": 0.004, "outer": 0.012},
    },
]


@pytest.fixture(scope="module")
def controls_case(tmp_path_factory):
    """hot_cold_pair, its manifest holding CONTROLS (written and read back through the cache)."""
    reader = cases.write_case_cache("hot_cold_pair", tmp_path_factory.mktemp("controls"), controls=CONTROLS)
    assert reader.manifest.controls == CONTROLS
    return reader.read(1), reader.manifest.controls


def _render(gl, arrays, controls, **look):
    spec = cases.case_spec(
        "hot_cold_pair",
        translucency={"enabled": False},
        controls={"width_px": WIDTH_PX, "path_color": PATH, "contour_color": CONTOUR, **look},
    )
    result = render_arrays(
        gl, arrays, spec, melt_by_object=cases.MELT_C, collider_objects={1}, controls=controls, bounds=BOUNDS
    )
    return result, view_camera(spec.camera, spec.resolution, BOUNDS)


def _project(camera, points) -> tuple[np.ndarray, np.ndarray]:
    """Window pixels (x right, y up, as gl_FragCoord) and eye depths of world points."""
    p = np.c_[np.asarray(points, float), np.ones(len(points))]
    clip = p @ camera.view_proj.T
    px = (clip[:, :2] / clip[:, 3:] * 0.5 + 0.5) * (camera.width, camera.height)
    return px, -(p @ camera.view.T)[:, 2]


ALONG = np.linspace(0.2, 0.8, 7)  # where along a segment to look: clear of its ends and the joins


def _samples(camera, a, b, fractions=ALONG):
    """(rows, cols, eye depths) of the image pixels holding points along a -> b."""
    pts = np.asarray(a, float) + fractions[:, None] * (np.asarray(b, float) - np.asarray(a, float))
    px, depth = _project(camera, pts)
    cols, rows_up = np.floor(px).astype(int).T
    return camera.height - 1 - rows_up, cols, depth  # image rows run top first


def _edges(curve):
    pts = curve["points"]
    n = len(pts) if curve["closed"] else len(pts) - 1
    return [(pts[i], pts[(i + 1) % len(pts)]) for i in range(n)]


def _near_any_curve(camera, reach_px: float) -> np.ndarray:
    """Pixels whose centre lies within reach_px of a projected segment."""
    ys, xs = np.mgrid[0 : camera.height, 0 : camera.width]
    centre = np.stack([xs + 0.5, camera.height - 1 - ys + 0.5], -1).astype(float)
    near = np.zeros((camera.height, camera.width), bool)
    for curve in CONTROLS:
        for a, b in _edges(curve):
            (pa, pb), _ = _project(camera, [a, b])
            ab = pb - pa
            t = np.clip(((centre - pa) @ ab) / (ab @ ab), 0.0, 1.0)
            near |= np.linalg.norm(centre - (pa + t[..., None] * ab), axis=-1) <= reach_px
    return near


def test_shown_curves_take_their_colour_along_the_projection(gl, controls_case):
    arrays, controls = controls_case
    shown, camera = _render(gl, arrays, controls, show=True)
    hidden, _ = _render(gl, arrays, controls, show=False)
    without, _ = _render(gl, arrays, [], show=True)
    off, on = hidden.beauty(), shown.beauty()
    assert np.array_equal(off, without.beauty())  # show = false draws nothing
    assert shown.timings.get("controls", 0) > 0 and "controls" not in hidden.timings

    over = CONTROLS[0]
    for a, b in _edges(over):
        rows, cols, _ = _samples(camera, a, b)
        np.testing.assert_allclose(on[rows, cols], np.broadcast_to(PATH, (len(rows), 3)), atol=1e-6)
        assert np.abs(off[rows, cols] - PATH).max(axis=1).min() > 0.2  # not the curve's colour without it
        assert (shown.beauty_srgb8()[rows, cols] == to_8bit(np.array(PATH))).all()  # the PNG's pixels too
    front = _edges(CONTROLS[1])[0]  # z = +0.02: in front of the hot ball
    rows, cols, _ = _samples(camera, *front)
    np.testing.assert_allclose(on[rows, cols], np.broadcast_to(CONTOUR, (len(rows), 3)), atol=1e-6)
    assert np.abs(off[rows, cols] - CONTOUR).max(axis=1).min() > 0.2

    far = ~_near_any_curve(camera, WIDTH_PX / 2 + 1.5)
    assert np.array_equal(on[far], off[far])  # nothing else changes (bounds, shadows, exposure)
    assert (~far).sum() < 0.2 * far.size


def test_curves_behind_the_wax_are_hidden_or_dimmed(gl, controls_case):
    arrays, controls = controls_case
    hidden_at_0, camera = _render(gl, arrays, controls, show=True, hidden_opacity=0.0)
    half, _ = _render(gl, arrays, controls, show=True, hidden_opacity=0.5)
    plain, _ = _render(gl, arrays, controls, show=False)
    back = _edges(CONTROLS[1])[2]  # z = -0.02: behind the hot ball
    rows, cols, depth = _samples(camera, *back, fractions=np.linspace(0.4, 0.6, 5))
    wax = plain.aovs()["depth"][rows, cols]
    assert (wax > 0).all() and (wax < depth - 0.005).all()  # the scene: the ball lies in front there
    off = plain.beauty()[rows, cols]
    np.testing.assert_array_equal(hidden_at_0.beauty()[rows, cols], off)
    np.testing.assert_allclose(half.beauty()[rows, cols], 0.5 * off + 0.5 * np.array(CONTOUR), atol=1e-5)


def test_a_malformed_control_is_refused():
    from render.controls import control_curves

    with pytest.raises(CacheError, match=r"controls\[0\] \(x\).*kind"):
        control_curves([{"name": "x", "kind": "spiral", "points": [[0, 0, 0], [1, 0, 0]]}])
    with pytest.raises(CacheError, match="at least 3"):
        control_curves([{"name": "x", "kind": "contour", "closed": True, "points": [[0, 0, 0], [1, 0, 0]]}])


SHOT = """
[shot]
name = "droplet_on_slab"  # the case cache's shot name
frames = [1, 1]

[domain]
min = [-0.06, -0.01, -0.06]
max = [0.06, 0.08, 0.06]

[[objects]]
name = "wax"
material = "paraffin"
shape = { type = "sphere", center = [0.0, 0.017, 0.0], radius = 0.016 }  # the shot's; the cache holds its own drop
spacing = 0.004

[[colliders]]
name = "slab"
shape = { type = "box", min = [-0.05, -0.008, -0.05], max = [0.05, 0.0, 0.05] }

[render]
resolution = [96, 64]
camera = { position = [0.0, 0.045, 0.08], look_at = [0.0, 0.004, 0.0], fov_deg = 40.0 }
controls = { show = true, width_px = 4.0, path_color = [0.0, 1.0, 0.0] }
"""


def test_the_stage_draws_the_manifest_curves(tmp_path):
    """render_stage reads the curves from the cache's manifest: what the PNG frame shows."""
    from PIL import Image

    from render.stage import render_stage

    (tmp_path / "shot.toml").write_text(SHOT)
    shot = load_shot(tmp_path / "shot.toml")
    dirs = RunDirs(tmp_path / "run")
    path = {**CONTROLS[0], "points": [[-0.03, 0.03, 0.0], [0.03, 0.03, 0.0]]}  # above the drop
    cases.write_case_cache("droplet_on_slab", dirs.cache, controls=[path])
    render_stage(shot, dirs, RunOptions(frames=(1, 1)))
    png = np.asarray(Image.open(dirs.render / "droplet_on_slab.0001.png").convert("RGB"))
    domain = (np.array(shot.spec.domain.min), np.array(shot.spec.domain.max))
    camera = view_camera(shot.spec.render.camera, shot.spec.render.resolution, domain)
    rows, cols, _ = _samples(camera, *path["points"])
    assert (png[rows, cols] == (0, 255, 0)).all()


def test_a_curve_running_past_the_eye_draws_only_its_part_in_front(gl):
    """The pass alone: a segment from 1 m in front of the camera to 1 m behind it is cut at the near
    plane, so it runs from its far end's image down off the frame, not across it."""
    from helpers import SIZE, depth_texture, straight_camera

    from pipeline.shot.render import RenderSpec
    from render.controls import control_curves
    from render.gpu import Target
    from render.passes.controls import ControlsPass

    camera = straight_camera()
    spec = RenderSpec.model_validate({"controls": {"show": True, "width_px": 3.0, "path_color": PATH}})
    curves = control_curves([{**CONTROLS[0], "points": [[0.0, -0.1, -1.0], [0.0, -0.1, 1.0]]}])
    nothing = depth_texture(gl, np.zeros(SIZE[::-1], "f4"))
    beauty = Target(gl.ctx, SIZE, {"beauty": "vector"}, depth=False)
    beauty.use_and_clear()
    try:
        ControlsPass(gl).run(curves, camera, spec, nothing["depth"], nothing["depth"], beauty)
        drawn = np.abs(beauty.read("beauty")[..., :3] - PATH).max(-1) < 1e-6
    finally:
        beauty.release()
        nothing.release()
    (far_end,), _ = _project(camera, [[0.0, -0.1, -1.0]])
    top_row = camera.height - 1 - int(far_end[1])
    rows, cols = np.nonzero(drawn)
    assert drawn[top_row + 2 :, camera.width // 2].all()  # from the far end down to the frame's bottom edge
    assert rows.min() >= top_row - 2 and np.abs(cols + 0.5 - camera.width / 2).max() <= 2.5
