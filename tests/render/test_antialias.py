"""Anti-aliased silhouettes (the FXAA pass) and shadows (percentage-closer filtering), with real Mesa GL."""

import subprocess
import sys
from pathlib import Path

import cases
import numpy as np
import pytest
from scipy.ndimage import maximum_filter, minimum_filter

from pipeline.shot.model import BoxShape
from pipeline.shot.render import AntialiasSpec, RenderSpec
from render.collider_meshes import shape_mesh
from render.passes.antialias import AntialiasPass
from render.passes.shading import beauty_target
from render.stage import render_arrays

SLOPE = 0.13  # edges a little off the pixel grid: the hard case for aliasing


def half_plane(size=(128, 96), supersample=16):
    """A white half-plane over black below the line y = h/2 + SLOPE (x - w/2), as (hard, exact)
    RGBA images: hard samples each pixel's centre, exact averages `supersample`^2 samples a pixel."""
    w, h = size

    def inside(x, y):
        return (y < h / 2 + SLOPE * (x - w / 2)).astype("f4")

    ys, xs = np.mgrid[0:h, 0:w] + 0.5
    hard = inside(xs, ys)
    sub = (np.arange(supersample) + 0.5) / supersample - 0.5
    exact = np.mean([inside(xs + a, ys + b) for a in sub for b in sub], axis=0)
    return [np.repeat(c[..., None], 4, axis=2) for c in (hard, exact)]


def run_pass(gl, rgba: np.ndarray, spec: AntialiasSpec) -> np.ndarray:
    h, w = rgba.shape[:2]
    source, out = beauty_target(gl.ctx, (w, h)), beauty_target(gl.ctx, (w, h), classes=True)
    source["beauty"].write(np.ascontiguousarray(rgba, "f4").tobytes())  # GL rows bottom first: y up, as drawn
    try:
        AntialiasPass(gl).run(source["beauty"], spec, out)
        return out.read("beauty")[::-1]  # back to GL row order
    finally:
        source.release()
        out.release()


def test_fxaa_recovers_the_coverage_of_a_slanted_edge(gl):
    hard, exact = half_plane()
    result = run_pass(gl, hard, AntialiasSpec())
    edge = (exact[..., 3] > 0.0) & (exact[..., 3] < 1.0)
    error_hard = np.abs(hard[..., 3] - exact[..., 3])[edge].mean()
    error_aa = np.abs(result[..., 3] - exact[..., 3])[edge].mean()
    assert error_aa < 0.5 * error_hard  # a pixel's alpha follows the share of it the plane covers
    assert np.allclose(result[..., :3], result[..., 3:])  # colour and coverage take the same blend
    flat = maximum_filter(hard[..., 3], size=3) == minimum_filter(hard[..., 3], size=3)
    assert flat.mean() > 0.9 and np.array_equal(result[flat], hard[flat])  # no contrast: left as it is


def slanted_block():
    """A block of liquid wax whose top edge runs at ~7° across the view."""
    g = cases.grid((-0.03, 0.0, -0.004), (0.03, 0.02, 0.004), spacing=0.002)
    a = np.radians(7.0)
    rot = np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])
    arrays = cases.particles(g @ rot.T, phase=1, temperature_c=70.0)
    spacing = 0.002  # the particles' own size, not the cases' 4 mm
    arrays["mass"][:] = cases.RHO * spacing**3
    arrays["radius"][:] = spacing / 2
    arrays["h"][:] = 2 * spacing
    return arrays


@pytest.mark.parametrize("method", ["fxaa", "none"])
def test_silhouette_edge_pixels_get_partial_coverage_only_with_antialiasing(gl, method):
    spec = RenderSpec.model_validate(
        {
            "resolution": (160, 120),
            "camera": {"position": (0.0, 0.01, 0.12), "look_at": (0.0, 0.01, 0.0), "fov_deg": 40.0},
            "colliders": {"mode": "none"},
            "translucency": {"enabled": False},
            "antialias": {"method": method},
        }
    )
    alpha = render_arrays(gl, slanted_block(), spec).aovs()["alpha"]
    covered = alpha >= 0.5
    silhouette = np.zeros_like(covered)
    silhouette[1:] |= covered[1:] != covered[:-1]  # pixels where coverage changes down a column
    partial = (alpha > 0.02) & (alpha < 0.98)
    levels = len(np.unique(np.round(alpha[partial], 2)))
    if method == "none":
        assert not partial.any() and levels == 0  # every pixel is in or out
    else:
        assert levels >= 10  # a ramp of coverages along the slanted edge
        assert partial[silhouette].mean() > 0.5


def shadow_scene(gl, filter_radius: int | None):
    """A floating block of solid wax over a plate, lit from above: its shadow's straight side on the plate."""
    block = cases.particles(cases.grid((-0.01, 0.03, -0.01), (0.01, 0.04, 0.01)), phase=0, temperature_c=20.0)
    plate = shape_mesh(BoxShape(type="box", min=(-0.05, -0.004, -0.05), max=(0.05, 0.0, 0.05)), "plate")
    spec = RenderSpec.model_validate(
        {
            "resolution": (160, 120),
            "camera": {"position": (0.0, 0.10, 0.09), "look_at": (0.0, 0.0, 0.02), "fov_deg": 40.0},
            "colliders": {"mode": "mesh"},
            "translucency": {"enabled": False},
            "antialias": {"method": "none"},  # the shadow's own filtering, not the image's
            "key_light": {
                "direction": (0.0, -1.0, -0.15),
                "shadow_resolution": 128,
                "shadow_filter": "none" if filter_radius is None else "pcf",
                "shadow_filter_radius": filter_radius or 0,
                "shadow_strength": 1.0,
            },
        }
    )
    result = render_arrays(gl, block, spec, meshes=[plate])
    plate_only = (result.targets["colliders"].read("depth") > 0) & (result.aovs()["depth"] == 0)
    return result.beauty().sum(axis=2), plate_only


def penumbra_widths(gl, filter_radius: int | None) -> np.ndarray:
    """Per image row through the shadow: pixels of the plate between 10 % and 90 % of the way from
    shadow to light, across the shadow's left side."""
    lum, plate = shadow_scene(gl, filter_radius)
    h, w = lum.shape
    widths = []
    for row in range(h):
        cols = np.flatnonzero(plate[row, : w // 2])  # the left half holds the shadow's left side
        if len(cols) < 10:
            continue
        values = lum[row, cols]
        lit, dark = values.max(), values.min()
        if dark > 0.5 * lit:  # no shadow on this row
            continue
        between = (values > dark + 0.1 * (lit - dark)) & (values < lit - 0.1 * (lit - dark))
        widths.append(between.sum())
    assert len(widths) > 10
    return np.array(widths)


def test_percentage_closer_filtering_softens_the_shadow_edge(gl):
    hard, bilinear, wide = penumbra_widths(gl, None), penumbra_widths(gl, 0), penumbra_widths(gl, 2)
    assert hard.max() <= 1  # one comparison: lit or not, pixel by pixel
    assert np.median(bilinear) >= 1  # a texel of the 128-texel map spans more than a pixel: a ramp
    assert np.median(wide) > 2 * np.median(bilinear)  # five texels wide


@pytest.mark.parametrize(
    "key, value, expected",
    [
        ("render.antialias.method", '"msaa"', "'fxaa' or 'none'"),
        ("render.key_light.shadow_filter_radius", "9", "less than or equal to 8"),
        ("render.key_light.shadow_filter", '"soft"', "'pcf' or 'none'"),
    ],
)
def test_bad_filter_keys_are_refused_naming_the_key(key, value, expected):
    shot = Path(__file__).parents[2] / "shots" / "candle.toml"
    proc = subprocess.run(
        [sys.executable, "-m", "pipeline.cli", "check", str(shot), "--set", f"{key}={value}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "candle.toml" in proc.stderr + proc.stdout and key in proc.stderr + proc.stdout
    assert expected in proc.stderr + proc.stdout
