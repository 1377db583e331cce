"""Invariants of each pass, on tiny scenes, with real Mesa GL."""

import numpy as np
import pytest
from helpers import SIZE, depth_texture, flat_ellipsoid_sheet, sphere_sheet, straight_camera

from pipeline.shot.render import SmoothingSpec
from render.passes.normals import NormalsPass, normals_target
from render.passes.smoothing import SmoothingPass, smoothing_target
from render.passes.splat_depth import SplatDepthPass, depth_target
from render.passes.sprites import SplatGeometry
from render.passes.thickness import ThicknessPass, thickness_target
from render.splats import SplatSet


def render_depth(gl, splats, camera=None):
    camera = camera or straight_camera()
    target = depth_target(gl.ctx, (camera.width, camera.height))
    geometry = SplatGeometry(gl.ctx, splats)
    SplatDepthPass(gl, splats.kind).run(geometry, camera, target)
    out = target.read("depth")
    geometry.release()
    target.release()
    return out


# ---------------------------------------------------------------- pass 1: sphere impostors
def test_sphere_impostor_matches_the_analytic_sphere(gl):
    d, r = 1.0, 0.1
    depth = render_depth(gl, SplatSet(np.array([[0, 0, -d]], "f4"), np.array([r], "f4"), np.ones((1, 3), "f4")))
    cam = straight_camera()
    tx, ty = cam.tan_half_fov
    h, w = depth.shape
    ys, xs = np.mgrid[0:h, 0:w]
    u = ((xs + 0.5) / w * 2 - 1) * tx
    v = (1 - (ys + 0.5) / h * 2) * ty
    ray = np.stack([u, v, -np.ones_like(u)], -1)
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    b = d * ray[..., 2]  # dot(eye - c, ray) with c = (0, 0, -d)
    disc = b * b - (d * d - r * r)
    hit = disc > 0
    t = -b - np.sqrt(np.maximum(disc, 0))  # distance along the ray to the front hit
    expected = np.where(hit, -t * ray[..., 2], 0.0)
    inside = hit & (disc > 1e-4)  # away from the silhouette's sampling ambiguity
    assert np.allclose(depth[inside], expected[inside], rtol=1e-4)
    assert np.abs(depth[~hit]).max() == 0.0
    assert depth.max() > 0 and depth[depth > 0].min() == pytest.approx(d - r, rel=2e-3)


def test_radius_grows_the_footprint(gl):
    small = render_depth(gl, SplatSet(np.array([[0, 0, -1.0]], "f4"), np.array([0.05], "f4"), np.ones((1, 3), "f4")))
    big = render_depth(gl, SplatSet(np.array([[0, 0, -1.0]], "f4"), np.array([0.1], "f4"), np.ones((1, 3), "f4")))
    assert (big > 0).sum() == pytest.approx(4 * (small > 0).sum(), rel=0.1)


@pytest.mark.parametrize("kind", ["sphere", "ellipsoid"])
def test_splat_centred_off_screen_still_draws_its_visible_part(gl, kind):
    """Point sprites are clipped by their centre: the guard band must keep the visible part."""
    cam = straight_camera()
    d, r = 1.0, 0.06
    x_edge = d * cam.tan_half_fov[0]  # the left image edge at depth d
    c = np.array([[-x_edge - 0.5 * r, 0.0, -d]], "f4")  # centre half a radius beyond the edge
    axes = None if kind == "sphere" else (np.eye(3) * r)[None].astype("f4")
    depth = render_depth(gl, SplatSet(c, np.array([r], "f4"), np.ones((1, 3), "f4"), axes))
    covered = depth > 0
    assert covered[:, 0].any() and not covered[:, -1].any()
    px_per_m = cam.width / (2 * x_edge)
    assert covered.any(axis=0).sum() == pytest.approx(0.5 * r * px_per_m, abs=1.5)  # half a radius shows


def test_sprite_footprint_covers_the_whole_sphere_off_axis(gl):
    """Near the image corner a sphere's silhouette is an ellipse larger than r: nothing is cut."""
    cam = straight_camera()
    d, r = 0.6, 0.05
    tx, ty = cam.tan_half_fov
    c = np.array([[0.7 * d * tx, 0.7 * d * ty, -d]], "f4")
    depth = render_depth(gl, SplatSet(c, np.array([r], "f4"), np.ones((1, 3), "f4")))
    h, w = depth.shape
    ys, xs = np.mgrid[0:h, 0:w]
    ray = np.stack([((xs + 0.5) / w * 2 - 1) * tx, (1 - (ys + 0.5) / h * 2) * ty, -np.ones((h, w))], -1)
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    miss2 = np.sum(c[0] ** 2) - np.einsum("hwk,k->hw", ray, c[0]) ** 2  # squared ray-centre distance
    inside = miss2 < (r * r) * 0.98  # clearly inside the silhouette
    assert inside.sum() > 50 and (depth[inside] > 0).all()


# ---------------------------------------------------------------- pass 2: ellipsoids
def test_flat_sheet_gives_constant_depth(gl):
    depth = render_depth(gl, flat_ellipsoid_sheet(depth=1.0, radius=0.05, half=0.5))
    covered = depth > 0
    assert covered.all()  # the sheet fills the view
    # constant up to the discs' own 1e-4 m thickness (the sheet is 1 m away)
    assert np.abs(depth - 1.0).max() <= 1e-4 + 1e-6


def test_ellipsoid_stretched_along_x_is_wider_than_tall(gl):
    axes = np.array([[[0.15, 0, 0], [0, 0.05, 0], [0, 0, 0.05]]], "f4")
    depth = render_depth(
        gl, SplatSet(np.array([[0, 0, -1.0]], "f4"), np.array([0.07], "f4"), np.ones((1, 3), "f4"), axes)
    )
    cols, rows = (depth > 0).any(axis=0).sum(), (depth > 0).any(axis=1).sum()
    assert cols == pytest.approx(3 * rows, rel=0.1)
    assert depth[depth > 0].min() == pytest.approx(0.95, rel=2e-3)  # the z semi-axis is 0.05


def test_isotropic_ellipsoid_equals_sphere(gl):
    c = np.array([[0.02, -0.01, -0.8]], "f4")
    sphere = render_depth(gl, SplatSet(c, np.array([0.06], "f4"), np.ones((1, 3), "f4")))
    ellipsoid = render_depth(
        gl, SplatSet(c, np.array([0.06], "f4"), np.ones((1, 3), "f4"), (np.eye(3) * 0.06)[None].astype("f4"))
    )
    both = (sphere > 0) & (ellipsoid > 0)
    assert ((sphere > 0) ^ (ellipsoid > 0)).sum() <= 4  # silhouette pixels may round differently
    assert np.allclose(sphere[both], ellipsoid[both], rtol=1e-4)


# ---------------------------------------------------------------- pass 3: thickness
def thickness_at_centre(gl, layers):
    cam = straight_camera()
    splats = sphere_sheet(depth=1.0, radius=0.05, half=0.0, layers=layers)
    geometry = SplatGeometry(gl.ctx, splats)
    depth = depth_target(gl.ctx, SIZE)
    SplatDepthPass(gl, "sphere").run(geometry, cam, depth)
    target = thickness_target(gl.ctx, SIZE)
    ThicknessPass(gl, "sphere").run(geometry, cam, depth["depth"], 1.0, target)
    t = target.read("thickness")
    for x in (geometry, depth, target):
        x.release()
    return t[SIZE[1] // 2, SIZE[0] // 2], t


@pytest.mark.parametrize("layers", [2, 4])
def test_thickness_grows_with_layer_count(gl, layers):
    one, _ = thickness_at_centre(gl, 1)
    many, image = thickness_at_centre(gl, layers)
    assert one == pytest.approx(0.1, rel=0.02)  # a chord through the middle of one sphere: 2 r
    assert many == pytest.approx(layers * one, rel=0.02)
    assert image.min() >= 0


# ---------------------------------------------------------------- pass 4: smoothing
FILTERS = ["gaussian", "bilateral", "narrow_range"]


def smooth(gl, values, filter_name, **kw):
    spec = SmoothingSpec(filter=filter_name, iterations=kw.pop("iterations", 2), **kw)
    src = depth_texture(gl, values)
    spare = smoothing_target(gl.ctx, (values.shape[1], values.shape[0]))
    out = SmoothingPass(gl, filter_name).run(
        src, spare, spec, particle_radius=0.01, camera=straight_camera((values.shape[1], values.shape[0]))
    )
    result = out.read("depth")
    src.release()
    spare.release()
    return result


@pytest.mark.parametrize("filter_name", FILTERS)
def test_smoothing_keeps_a_constant(gl, filter_name):
    values = np.zeros((64, 64), "f4")
    values[8:56, 8:56] = 0.75
    out = smooth(gl, values, filter_name)
    assert np.all(out[values == 0] == 0)  # background stays background
    inner = values[16:48, 16:48]
    assert np.allclose(out[16:48, 16:48], inner, rtol=1e-6)
    if filter_name != "narrow_range":  # the narrow-range filter rounds silhouettes (by at most mu)
        assert np.allclose(out[values > 0], 0.75, rtol=1e-6)


@pytest.mark.parametrize("filter_name", FILTERS)
def test_smoothing_reduces_noise(gl, filter_name):
    rng = np.random.default_rng(0)
    values = (1.0 + rng.uniform(-0.002, 0.002, (64, 64))).astype("f4")
    out = smooth(gl, values, filter_name)
    assert out[8:56, 8:56].std() < 0.5 * values[8:56, 8:56].std()


def test_narrow_range_keeps_a_depth_discontinuity_the_gaussian_blurs(gl):
    near, step, r = 1.0, 0.1, 0.01  # the far half is 10 particle radii behind
    values = np.full((48, 64), near, "f4")
    values[:, 32:] = near + step
    gauss = smooth(gl, values, "gaussian", radius=4.0)
    nrf = smooth(gl, values, "narrow_range", radius=4.0)
    edge = slice(29, 35)  # three columns either side of the step
    mu = SmoothingSpec().range_mu * r
    assert np.abs(gauss[:, edge] - values[:, edge]).max() > 0.2 * step  # blurred across the step
    assert np.abs(nrf[:, edge] - values[:, edge]).max() <= mu + 1e-6  # kept, up to the silhouette's mu
    assert np.allclose(nrf[:, 32:], near + step, rtol=1e-6)  # the far side is untouched


# ---------------------------------------------------------------- pass 5: normals
@pytest.mark.parametrize("tilt_deg", [0.0, 30.0])
def test_normals_of_a_plane_are_its_normal(gl, tilt_deg):
    cam = straight_camera((64, 64))
    t = np.radians(tilt_deg)
    tx, ty = cam.tan_half_fov
    ys, xs = np.mgrid[0:64, 0:64]
    u = ((xs + 0.5) / 64 * 2 - 1) * tx
    # plane through (0, 0, -1) with normal m = (sin t, 0, cos t): eye depth z = cos t / (cos t - u sin t)
    z = (np.cos(t) / (np.cos(t) - u * np.sin(t))).astype("f4")
    src = depth_texture(gl, z)
    target = normals_target(gl.ctx, (64, 64))
    NormalsPass(gl).run(src["depth"], cam, target)
    n = target.read("normal")[..., :3]
    assert np.allclose(n[2:-2, 2:-2], [np.sin(t), 0.0, np.cos(t)], atol=1e-3)
    src.release()
    target.release()


@pytest.mark.parametrize("normal", [(1, 1, 1), (2, 1, 0), (2, 1, 1)])
def test_culled_lattice_surfaces_have_no_holes(gl, normal):
    """Lattice surfaces facing oblique directions, seen along their normal, interior particles
    culled: every pixel inside the silhouette must see the front layers, not through the body
    (with six face neighbours as the cull rule, the (2, 1, 0) surface shows holes)."""
    from render.camera import Camera, look_at, perspective
    from render.splat_shapes import interior_mask

    s = 0.004
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    g = np.stack(np.meshgrid(*[np.arange(16)] * 3, indexing="ij"), -1).reshape(-1, 3)
    g = g[g @ n <= 12.7]  # a staircase surface
    x = ((g + 0.5) * s).astype("f4")  # particles at their cell centres
    keep = ~interior_mask(x, s)
    assert keep.sum() < 0.9 * len(x)  # the cull does cull
    radius = 1.6 * s / 2  # the default render radius at this spacing
    splats = SplatSet(x[keep], np.full(keep.sum(), radius, "f4"), np.ones((keep.sum(), 3), "f4"))
    centre = x.mean(0)
    centre = centre + n * ((12.7 + 0.5 * n.sum()) * s - centre @ n)  # on the surface plane
    cam = Camera(look_at(centre + 0.3 * n, centre), perspective(4.0, 1.0, 0.05, 2.0), 160, 160, False, 4.0)
    core = render_depth(gl, splats, cam)[40:120, 40:120]  # well inside the silhouette
    assert (core > 0).all()
    assert (core - core.min() > 4 * s).sum() == 0  # no pixel sees deeper than the first layers
