"""Shading, shadow map, translucent shadow map and colliders, as whole renders of tiny scenes."""

import cases
import numpy as np
import pytest

from pipeline.shot.model import BoxShape
from render.collider_meshes import shape_mesh
from render.stage import render_arrays

# translucency off; anti-aliasing off where two renders are compared pixel by pixel (its blend
# follows each image's own edges)
OFF = {"translucency": {"enabled": False}, "antialias": {"method": "none"}}


def render(gl, name, arrays, **overrides):
    spec = cases.case_spec(name, **overrides)
    return render_arrays(gl, arrays, spec, melt_by_object=cases.MELT_C, collider_objects={1})


def test_hot_liquid_is_warmer_than_cold_solid(gl, case_arrays):
    result = render(gl, "hot_cold_pair", case_arrays["hot_cold_pair"], lights=(), **OFF)
    beauty, depth = result.beauty(), result.aovs()["depth"]
    h, w = depth.shape
    left, right = depth[:, : w // 2] > 0, depth[:, w // 2 :] > 0
    cold, hot = beauty[:, : w // 2][left].mean(0), beauty[:, w // 2 :][right].mean(0)
    assert hot[0] / hot[2] > 1.3 * cold[0] / cold[2]  # cold solid on the left, hot liquid on the right


def test_thicker_fluid_hides_more_of_what_is_behind(gl, case_arrays):
    arrays = cases.resting_pool()
    wax = arrays["phase"] == 1
    means = []
    for absorption in (20.0, 200.0, 2000.0):
        spec = {
            "shading": {
                "absorption": (absorption,) * 3,
                "liquid_color": (0.0, 0.0, 0.0),
                "hot_color": (0.0, 0.0, 0.0),
                "specular": 0.0,
            },
            "background": (1.0, 1.0, 1.0),
        }
        result = render(gl, "resting_pool", arrays, lights=(), colliders={"mode": "none"}, **spec, **OFF)
        mask = result.aovs()["depth"] > 0
        means.append(result.beauty()[mask].mean())
    assert wax.any() and means[0] > means[1] > means[2]  # black wax, white background behind


def test_shadow_map_darkens_the_slab(gl, case_arrays):
    arrays = case_arrays["droplet_on_slab"]
    toward_camera = (0.0, -1.0, 0.9)  # the shadow falls in front of the droplet
    lit = render(
        gl, "droplet_on_slab", arrays, key_light={"shadow": False, "direction": toward_camera}, lights=(), **OFF
    )
    shadowed = render(gl, "droplet_on_slab", arrays, key_light={"direction": toward_camera}, lights=(), **OFF)
    slab = (lit.targets["colliders"].read("depth") > 0) & (lit.aovs()["depth"] == 0)
    difference = lit.beauty()[slab].sum(1) - shadowed.beauty()[slab].sum(1)
    assert difference.min() >= -1e-6  # a shadow never brightens
    assert (difference > 0.05).mean() > 0.02  # the droplet's shadow falls on the slab


def test_translucent_shadow_map_lights_thin_wax_from_behind(gl):
    arrays = cases.resting_pool()
    flame_behind = ({"name": "flame", "position": (0.0, 0.006, -0.06), "intensity": 0.003},)
    base = dict(
        lights=flame_behind, colliders={"mode": "none"}, key_light={"intensity": 0.0}, antialias=OFF["antialias"]
    )
    with_tsm = render(gl, "resting_pool", arrays, **base)
    without = render(gl, "resting_pool", arrays, **base, translucency=OFF["translucency"])
    assert "translucent_shadow_map" in with_tsm.timings
    mask = with_tsm.aovs()["depth"] > 0
    gain = with_tsm.beauty()[mask].sum(1) - without.beauty()[mask].sum(1)
    assert gain.min() >= -1e-6  # never darker
    assert (gain > 1e-3).mean() > 0.2 and gain.max() > 0.05  # light scattered through the pool (edges most)


def test_box_collider_mesh_is_opaque_at_its_face(gl):
    arrays = {k: v[:0] for k, v in cases.resting_pool().items()}  # no particles at all
    spec = cases.case_spec(
        "resting_pool",
        colliders={"mode": "mesh"},
        camera={"position": (0.0, 0.0, 0.3), "look_at": (0.0, 0.0, 0.0), "fov_deg": 30.0},
    )
    box = shape_mesh(BoxShape(type="box", min=(-0.05, -0.05, -0.05), max=(0.05, 0.05, 0.05)), "box")
    result = render_arrays(gl, arrays, spec, meshes=[box], bounds=box.bounds())
    depth = result.targets["colliders"].read("depth")
    h, w = depth.shape
    assert depth[h // 2, w // 2] == pytest.approx(0.25, rel=1e-4)  # the face at z = 0.05
    beauty = result.beauty()
    assert not np.allclose(beauty[h // 2, w // 2], spec.background)
    assert np.allclose(beauty[0, 0], spec.background, atol=1e-6)  # the corner sees the background


def test_gpu_srgb_encode_matches_the_cpu_transfer_curve(gl, case_arrays):
    """PNG frames take the GPU-encoded 8-bit beauty; it must equal render.output.to_8bit."""
    from render.output import to_8bit

    result = render_arrays(
        gl,
        case_arrays["hot_cold_pair"],
        cases.case_spec("hot_cold_pair"),
        melt_by_object=cases.MELT_C,
        collider_objects={1},
    )
    gpu, cpu = result.beauty_srgb8().astype(int), to_8bit(result.beauty()).astype(int)
    assert gpu.shape == cpu.shape and gpu.dtype == cpu.dtype
    diff = np.abs(gpu - cpu)
    assert diff.max() <= 1 and (diff > 0).mean() < 0.01  # float32 pow may round the last level apart
    assert len(np.unique(cpu)) > 50  # a real image, not a flat one


def _lattice_cylinder():
    s = 0.0025
    g = cases.grid((-0.014, 0.013, -0.014), (0.014, 0.063, 0.014), s)
    body = cases.particles(g[np.hypot(g[:, 0], g[:, 2]) <= 0.014], phase=0, temperature_c=20.0)
    body["mass"][:] = cases.RHO * s**3
    body["radius"][:] = s / 2
    body["h"][:] = 2 * s
    return body


@pytest.mark.parametrize("offset", [0.0, None])
def test_convex_lattice_body_does_not_shadow_itself_unless_the_offset_is_off(gl, offset):
    """A lattice-seeded cylinder (the candle) is convex: with the key light's shadow on it must look
    as with the shadow off. Without the normal offset the smoothed surface lies inside the raw
    splats that the shadow map holds, and shadows itself in dots along the lattice columns."""
    from pipeline.shot.render import RenderSpec

    body = _lattice_cylinder()

    def lum(**key):
        spec = RenderSpec.model_validate(
            {
                "resolution": (320, 240),
                "colliders": {"mode": "none"},
                "camera": {"position": (0.0, 0.07, 0.16), "look_at": (0.0, 0.04, 0.0), "fov_deg": 30.0},
                "translucency": {"enabled": False},
                "key_light": key,
            }
        )
        result = render_arrays(gl, body, spec)
        return result.beauty().mean(2), result.aovs()["depth"] > 0

    free, on_body = lum(shadow=False)
    shadowed, _ = lum() if offset is None else lum(shadow_normal_offset=offset)
    self_shadowed = ((free - shadowed)[on_body] > 0.02).mean()
    if offset is None:  # the default offset
        assert self_shadowed == 0.0
    else:  # the check can see the dots
        assert self_shadowed > 0.05


def _flame_render(gl, arrays, light, **flame):
    spec = cases.case_spec("hot_cold_pair", lights=({"name": "f", **light},), flame=flame, **OFF)
    result = render_arrays(gl, arrays, spec, melt_by_object=cases.MELT_C, collider_objects={1})
    return result.beauty(), result.aovs()["depth"], spec


def test_flame_is_drawn_upright_at_a_flame_light_only(gl, case_arrays):
    arrays = case_arrays["hot_cold_pair"]
    above = {"position": (0.0, 0.04, 0.0)}  # between and above the two balls, against the background
    lit, _, spec = _flame_render(gl, arrays, {**above, "flame": True}, glow=0.0)
    plain, _, _ = _flame_render(gl, arrays, {**above, "flame": False})
    off, _, _ = _flame_render(gl, arrays, {**above, "flame": True}, enabled=False)
    assert np.array_equal(plain, off)  # flame = false and [render.flame] enabled = false draw nothing
    added = (lit - plain).sum(2)
    assert added.min() >= 0  # it only adds light
    bright = added > 0.5
    assert bright.sum() > 10
    rows, cols = np.nonzero(bright)
    assert np.ptp(rows) > 1.8 * np.ptp(cols)  # taller than wide: a flame, not a dot
    h, w = added.shape
    assert abs(cols.mean() - (w - 1) / 2) < 2  # at the light: x = 0 is the image centre column
    assert added[:, : w // 8].max() == 0 and added[:, -w // 8 :].max() == 0  # nothing far from it
    glowing, _, _ = _flame_render(gl, arrays, {**above, "flame": True})
    assert ((glowing - lit).sum(2) > 0).sum() > 4 * bright.sum()  # the glow reaches around it


def test_flame_behind_the_wax_is_hidden_by_it(gl, case_arrays):
    arrays = case_arrays["hot_cold_pair"]
    behind = {"position": (0.018, 0.014, -0.03)}  # straight behind the hot ball, seen from the camera
    lit, depth, _ = _flame_render(gl, arrays, {**behind, "flame": True}, glow=0.0, height=0.05)
    plain, _, _ = _flame_render(gl, arrays, {**behind, "flame": False})
    added = (lit - plain).sum(2)
    assert added[depth > 0].max() == 0  # no flame pixel over the wax in front of it
    assert (added > 0.5).sum() > 0  # its tip still shows above the ball


def test_heat_sources_become_flame_lights():
    from types import SimpleNamespace

    from pipeline.shot.render import RenderSpec
    from render.lights import scene_lights

    spec = RenderSpec.model_validate({"lights": ({"name": "lamp", "position": (0, 1, 0)},)})
    rig = scene_lights(spec, (SimpleNamespace(name="wick", position=(0.0, 0.07, 0.0)),))
    assert [p.name for p in rig.flames] == ["wick"]
    assert [p.name for p in rig.points] == ["lamp", "wick"]
