"""Flow control (seed §3.5): the path forces of eqs. 30-35 on the control particles and their spread to
the neighbours, the control draw, the shape forces of eqs. 36-37 and the cooling along a contour, on
a small liquid cube without gravity (tests/conftest.py `cube_shot`: 216 particles, 0.004..0.016 m)."""

import numpy as np
import pytest
from cpu_sim import dynamic, simulation

CENTRE = 0.01  # the cube's centre on every axis (m)


def path_toml(points, control_fraction=0.25, droplet_attraction=0.0, **keys) -> str:
    extra = "".join(f"{k} = {v}\n" for k, v in keys.items())
    return f"""
[terms.path_control]
control_fraction = {control_fraction}
droplet_attraction = {droplet_attraction}
[[terms.path_control.paths]]
name = "p"
points = {[list(p) for p in points]}
{extra}"""


def contour_toml(points, **keys) -> str:
    extra = "".join(f"{k} = {v}\n" for k, v in keys.items())
    return f"""
[terms.shape_control]
[[terms.shape_control.contours]]
name = "c"
points = {[list(p) for p in points]}
{extra}"""


def control_forces(sim, fluid_accel=(0.0, 0.0, 0.0)):
    """F_c of every particle for the current positions, with the fluid's own acceleration set to
    `fluid_accel` everywhere (the feedback reads it)."""
    s = sim.state
    sim.scheme.build_and_density()
    acc = np.zeros((s.capacity, 3), np.float32)
    acc[:] = fluid_accel
    s.accel.from_numpy(acc)
    sim.term("path_control").control_forces()
    return dynamic(sim, "control_accel")


X_AXIS = [(0.001, CENTRE, CENTRE), (0.019, CENTRE, CENTRE)]


def test_control_particles_are_a_seeded_share_drawn_by_id(cube_shot):
    sim = simulation(cube_shot(path_toml(X_AXIS, influence=0.05, feedback=0.0), phase="liquid", temperature_c=60.0))
    f = control_forces(sim)
    control = np.linalg.norm(f, axis=1) > 0
    assert 0.15 < control.mean() < 0.35  # 216 draws at 0.25: 3 standard deviations either side
    again = simulation(cube_shot(path_toml(X_AXIS, influence=0.05, feedback=0.0), phase="liquid", temperature_c=60.0))
    same = np.linalg.norm(control_forces(again), axis=1) > 0
    ids, ids_again = dynamic(sim, "id"), dynamic(again, "id")
    assert set(ids[control].tolist()) == set(ids_again[same].tolist())


def test_velocity_force_runs_along_the_path_with_the_falloff(cube_shot):
    """Eq. 31 alone (W_a = 0, no feedback): F_c = W_v V̂_b (1 − (d/R)²)³ on every control particle."""
    reach, w_v = 0.02, 3.0
    shot = cube_shot(
        path_toml(X_AXIS, influence=reach, attraction=0.0, velocity=w_v, feedback=0.0),
        phase="liquid",
        temperature_c=60.0,
    )
    sim = simulation(shot)
    f = control_forces(sim)
    control = np.linalg.norm(f, axis=1) > 0
    x = dynamic(sim, "position")[control]
    d = np.linalg.norm(x[:, 1:] - CENTRE, axis=1)  # to the x axis through the centre (nodes 2 mm apart)
    expected = w_v * (1 - (d / reach) ** 2) ** 3
    np.testing.assert_allclose(f[control, 0], expected, rtol=0.06)  # the nearest node is up to 1 mm along
    assert np.abs(f[control, 1:]).max() < 1e-6
    # the neighbours follow: the whole cube picks up speed along the path, none across it
    sim.advance_to(0.05, 1)
    v = dynamic(sim, "velocity")
    assert 0.5 * w_v * 0.05 < v[:, 0].mean() < 1.05 * w_v * 0.05
    assert np.abs(v[:, 1:].mean(axis=0)).max() < 0.05 * v[:, 0].mean()


def test_attraction_pulls_towards_the_path_by_the_distance_off_it(cube_shot):
    """Eq. 30 alone: F_c = −W_a (V_a / R) sin θ, towards the path, |F_c| = W_a d / R."""
    reach, w_a = 0.03, 4.0
    off_side = [(0.001, CENTRE, 0.001), (0.019, CENTRE, 0.001)]  # along x, beside the cube at z = 1 mm
    sim = simulation(
        cube_shot(
            path_toml(off_side, influence=reach, attraction=w_a, velocity=0.0, feedback=0.0, node_spacing=0.0005),
            phase="liquid",
            temperature_c=60.0,
        )
    )
    f = control_forces(sim)
    control = np.linalg.norm(f, axis=1) > 0
    x = dynamic(sim, "position")[control]
    off = x - np.array([0.0, CENTRE, 0.001])
    off[:, 0] = 0.0  # the perpendicular from the path
    d = np.linalg.norm(off, axis=1)
    np.testing.assert_allclose(np.linalg.norm(f[control], axis=1), w_a * d / reach, rtol=0.02)
    cos = -(f[control] * off).sum(axis=1) / (np.linalg.norm(f[control], axis=1) * d)
    assert cos.min() > 0.99  # towards the path


@pytest.mark.parametrize(("fluid", "weight"), [((0, 0, 0), 2.0), ((9.81, 0, 0), 0.0), ((-9.81, 0, 0), 4.0)])
def test_feedback_weight_grows_as_the_fluid_force_turns_away(cube_shot, fluid, weight):
    """Eqs. 33-35 with k_p = 2: W_p = k_p (1 − cos θ_p); no fluid force counts as cos θ_p = 0."""
    shot = cube_shot(
        path_toml(X_AXIS, influence=0.02, attraction=0.0, velocity=1.0, feedback=2.0),
        phase="liquid",
        temperature_c=60.0,
    )
    sim = simulation(shot)
    plain = simulation(
        cube_shot(
            path_toml(X_AXIS, influence=0.02, attraction=0.0, velocity=1.0, feedback=0.0),
            phase="liquid",
            temperature_c=60.0,
        )
    )
    np.testing.assert_allclose(control_forces(sim, fluid), weight * control_forces(plain), atol=1e-6)


SQUARE = [(0.004, CENTRE, 0.004), (0.016, CENTRE, 0.004), (0.016, CENTRE, 0.016), (0.004, CENTRE, 0.016)]


def shape_accel(shot):
    """The shape-control acceleration of every particle (the steer kernel over one second, from rest)."""
    sim = simulation(shot)
    sim.state.velocity.fill(0.0)
    sim.term("shape_control").steer(1.0)
    return sim, dynamic(sim, "velocity")


@pytest.mark.parametrize("drawn", [SQUARE, SQUARE[::-1]])
def test_contour_repulsion_points_into_the_region_whichever_way_it_is_drawn(cube_shot, drawn):
    keys = dict(inner=0.003, outer=0.006, attraction=0.0, repulsion=1.0)
    sim, a = shape_accel(cube_shot(contour_toml(drawn, **keys), phase="liquid", temperature_c=60.0))
    x = dynamic(sim, "position")
    inward = np.array([CENTRE, 0.0, CENTRE]) - x * np.array([1, 0, 1])
    felt = np.linalg.norm(a, axis=1) > 1e-6
    assert felt.sum() >= 40  # the two layers 1 mm either side of the contour's plane, all round
    assert ((a[felt] * inward[felt]).sum(axis=1) > 0).all()
    assert np.abs(a[:, 1]).max() < 1e-6  # n × t lies in the contour's plane


def test_contour_attraction_draws_the_outer_band_onto_the_line(cube_shot):
    """Eq. 36 alone: particles between h₁ and h₂ of a node accelerate towards it; those nearer feel nothing."""
    inner, outer = 0.003, 0.008
    line = [(0.001, 0.001, 0.001), (0.001, 0.019, 0.001)]  # along y beside the cube's (x, z) corner, 5.7 mm off
    sim, a = shape_accel(
        cube_shot(
            contour_toml(line, closed="false", inner=inner, outer=outer, attraction=1.0, repulsion=0.0),
            phase="liquid",
            temperature_c=60.0,
        )
    )
    x = dynamic(sim, "position")
    off = x * np.array([1, 0, 1]) - np.array([0.001, 0.0, 0.001])
    d = np.linalg.norm(off, axis=1)
    band = (d > inner + 1e-4) & (d < outer - 1e-4)
    assert band.sum() > 5
    assert ((a[band] * -off[band]).sum(axis=1) > 0).all()
    assert np.linalg.norm(a[d > outer + 5e-4], axis=1).max() == 0.0


def test_cooling_along_a_contour_takes_the_melt_down_to_setting(cube_shot):
    """Particles within h₂ of the contour lose `cooling_rate` K/s of sensible heat until they are
    set_margin_k below melting (and set); the others keep their temperature."""
    melting_c, rate, margin = 55.0, 20.0, 2.0  # paraffin melts at 55 °C (materials.toml)
    line = [(0.004, CENTRE, 0.004), (0.016, CENTRE, 0.004)]  # along x at the cube's z = 4 mm face
    keys = dict(closed="false", inner=0.002, outer=0.004, attraction=0.0, repulsion=0.0, cooling_rate=rate)

    def run(start_c, seconds):
        extra = f"set_margin_k = {margin}\n[terms.phase_change]\nlatent_heat = false\n"
        sim = simulation(cube_shot(contour_toml(line, **keys) + extra, phase="liquid", temperature_c=start_c))
        x0 = dynamic(sim, "position")[np.argsort(dynamic(sim, "id"))]
        sim.advance_to(seconds, 1)
        by_id = np.argsort(dynamic(sim, "id"))  # the cell-order sort moves particles to other indices
        off = np.hypot(x0[:, 2] - 0.004, x0[:, 1] - CENTRE)  # from the line (the cube lies along all of it)
        return off, dynamic(sim, "temperature")[by_id] - 273.15, dynamic(sim, "phase")[by_id]

    off, t, _ = run(64.0, 0.1)  # 2 K of cooling: still above the stop
    far, near = off > 0.0045, off < 0.0035
    assert near.sum() > 10
    np.testing.assert_allclose(t[far], 64.0, atol=0.02)
    np.testing.assert_allclose(t[near], 64.0 - rate * 0.1, atol=0.1)
    off, t, phase = run(56.0, 0.25)  # 5 K of cooling asked: it stops at melting − margin, and sets
    near = off < 0.0035
    assert (np.abs(t[near] - (melting_c - margin)) < rate * 2e-3 + 0.05).all()
    assert (phase[near] == 0).all() and (phase[off > 0.0045] == 1).all()


def test_a_curve_drawn_in_usd_gives_the_cache_of_the_same_polyline_inline(tmp_path, cube_shot):
    """Units and axes converted (a Z-up, centimetre stage under a translated parent): the nodes, and so
    every array of every frame, are the inline polyline's bit for bit."""
    from pxr import Gf, Usd, UsdGeom, Vt

    from pipeline.cache import CacheReader
    from pipeline.stages import RunDirs, RunOptions, run_stages

    inline = [(0.001, 0.010, 0.010), (0.010, 0.012, 0.010), (0.019, 0.010, 0.006)]
    stage = Usd.Stage.CreateNew(str(tmp_path / "drawn.usda"))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    parent = UsdGeom.Xform.Define(stage, "/World")
    parent.AddTranslateOp().Set(Gf.Vec3d(0.5, 0.0, 0.0))  # cm
    curve = UsdGeom.BasisCurves.Define(stage, "/World/run")
    curve.CreateTypeAttr(UsdGeom.Tokens.linear)
    # Y up (x, y, z) is Z up (x, −z, y); in centimetres, less the parent's 0.5 cm along x
    cm = [(100 * x - 0.5, -100 * z, 100 * y) for x, y, z in inline]
    curve.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*p) for p in cm]))
    curve.CreateCurveVertexCountsAttr([len(cm)])
    stage.Save()

    caches = {}
    for name, source in (
        ("inline", f"points = {[list(p) for p in inline]}"),
        ("usd", 'file = "drawn.usda"\nprim = "/World/run"'),
    ):
        path_table = f"""
[terms.path_control]
[[terms.path_control.paths]]
name = "run"
{source}
influence = 0.01
heat = {{ gain = 4.0 }}
"""
        shot = cube_shot(
            path_table + HEATED_CUBE,
            temperature_c=60.0,
            phase="liquid",
            sound_speed=1.0,
            shot_keys="frames = [1001, 1003]\nfps = 60\nseed = 4",
        )
        run_stages(shot, RunDirs(tmp_path / name), ["simulate"], RunOptions(frames=shot.spec.shot.frames, arch="cpu"))
        caches[name] = CacheReader(tmp_path / name / "cache")
    a, b = caches["inline"], caches["usd"]
    points = [c["points"] for c in a.manifest.controls]
    assert points == [c["points"] for c in b.manifest.controls] and len(points[0]) > 2
    assert a.frames() == b.frames() and len(a.frames()) == 3
    for f in a.frames():
        fa, fb = a.read(f), b.read(f)
        assert fa.keys() == fb.keys()
        for k in fa:
            np.testing.assert_array_equal(fa[k], fb[k], err_msg=f"frame {f}, {k}")
    moved = np.abs(a.read(a.frames()[-1])["velocity"]).max()
    assert moved > 0  # the path steered something


HEATED_CUBE = """
[[heat_sources]]
name = "lamp"
position = [0.01, 0.019, 0.01]
power_w = 5.0
radius = 0.002
[terms.radiation]
resolution = 32
[terms.phase_change]
[render]
enabled = false
[export.usd]
enabled = false
[export.vdb]
enabled = false
"""


def first_liquid(sim, until: float, step: float = 0.01) -> np.ndarray:
    """Positions of the liquid particles in the first step that has any (the run stops there)."""
    t = 0.0
    while t < until:
        t += step
        sim.advance_to(t, 1)
        liquid = dynamic(sim, "phase") == 1
        if liquid.any():
            return dynamic(sim, "position")[liquid]
    raise AssertionError(f"nothing melted in {until} s")


def test_heat_modulation_makes_melting_begin_at_the_path_start(cube_shot):
    """Fig. 17: a lamp over the cube's top face melts its middle first; with a path starting at a corner
    of that face and its `heat` table, the first particles to melt lie within 2 R of that corner."""
    start, reach = (0.005, 0.0155, 0.005), 0.0025
    lamp = """
[[heat_sources]]
name = "lamp"
position = [0.01, 0.019, 0.01]
power_w = 4.0
radius = 0.002
[terms.radiation]
resolution = 64
[terms.phase_change]
latent_heat = false
"""
    path = path_toml([start, (0.015, 0.0155, 0.005)], influence=reach, attraction=0.0, velocity=0.0)
    plain = first_liquid(simulation(cube_shot(path + lamp, temperature_c=54.0)), 2.0)
    assert np.linalg.norm(plain - start, axis=1).min() > 2 * reach  # the middle melts first
    heated = path + "heat = { gain = 20.0, sigma = 0.002 }\n"
    first = first_liquid(simulation(cube_shot(heated + lamp, temperature_c=54.0)), 2.0)
    assert np.linalg.norm(first - start, axis=1).max() <= 2 * reach


def test_droplet_attraction_draws_the_neighbours_of_control_particles_in(cube_shot):
    """With every particle a control particle and no path force in reach, a face particle of the cube
    has neighbours only inwards: it is pulled in; the centre ones are pulled evenly (nothing net)."""
    far = [(0.019, 0.019, 0.001), (0.019, 0.019, 0.002)]  # a path out of reach: F_c = 0
    keys = dict(influence=0.001, control_fraction=1.0, droplet_attraction=2.0, feedback=0.0)
    shot = cube_shot(path_toml(far, **keys), phase="liquid", temperature_c=60.0)
    sim = simulation(shot)
    control_forces(sim)
    sim.state.velocity.fill(0.0)
    sim.term("path_control").steer(1.0)
    a, x = dynamic(sim, "velocity"), dynamic(sim, "position") - CENTRE
    outer = np.abs(x).max(axis=1) > 0.0045  # the outer layer (particles at ±5 mm)
    assert ((a[outer] * -x[outer]).sum(axis=1) > 0).all()
    inner = np.abs(x).max(axis=1) < 0.0015
    assert np.linalg.norm(a[inner], axis=1).max() < 0.05 * np.linalg.norm(a[outer], axis=1).mean()
    assert np.linalg.norm(a, axis=1).max() <= 2.0 + 1e-5  # at most C_d: a weighted mean of unit pulls


def test_projected_curves_lie_on_the_surface_they_were_drawn_on(cube_shot):
    """project_onto: nodes moved onto the object's surface (a sphere here, drawn as a straight chord
    1 mm outside it), resampled evenly, with the surface normal under each node."""
    from solver.curves import build_curve
    from solver.seeding import signed_distance

    shot = cube_shot(
        path_toml([(0.003, 0.017, 0.01), (0.017, 0.017, 0.01)], project_onto='"ball"', node_spacing=0.001)
        + """
[[colliders]]
name = "ball"
shape = { type = "sphere", center = [0.01, 0.01, 0.01], radius = 0.006 }
""",
        phase="liquid",
        temperature_c=60.0,
    )
    source = shot.spec.terms.path_control.paths[0]
    curve = build_curve(shot, source, "path", 0.002, lambda spacing: {"influence": 4 * spacing})
    ball = shot.spec.colliders[0].shape
    assert np.abs(signed_distance(ball, curve.nodes)).max() < 1e-6
    gaps = np.linalg.norm(np.diff(curve.nodes, axis=0), axis=1)
    assert len(curve.nodes) > 10 and gaps.max() < 1.2e-3 and gaps.min() > 0.8e-3
    radial = (curve.nodes - 0.01) / np.linalg.norm(curve.nodes - 0.01, axis=1, keepdims=True)
    np.testing.assert_allclose(curve.normals, radial, atol=1e-3)
    assert curve.ranges == {"influence": 0.004}


def test_the_control_force_falls_off_with_the_distance_to_the_control_particles(cube_shot):
    """A few control particles (5 %), all pushed alike: the others feel a fraction, by the kernel
    weight of the control particles near them over W(0): at most the full force, less the farther."""
    w_v = 1.0
    keys = dict(influence=1.0, attraction=0.0, velocity=w_v, feedback=0.0, control_fraction=0.05)
    sim = simulation(cube_shot(path_toml(X_AXIS, **keys), phase="liquid", temperature_c=60.0))
    f = control_forces(sim)
    control = np.linalg.norm(f, axis=1) > 0
    assert 3 <= control.sum() <= 25
    sim.state.velocity.fill(0.0)
    sim.term("path_control").steer(1.0)
    a = np.linalg.norm(dynamic(sim, "velocity"), axis=1)
    np.testing.assert_allclose(a[control], w_v, rtol=1e-3)  # a control particle moves with its own force
    others = ~control
    assert a[others].max() <= w_v * (1 + 1e-5)
    assert (a[others] == 0).sum() > 0.2 * others.sum()  # out of every control particle's reach
    reached = others & (a > 0)
    assert a[reached].mean() < 0.6 * w_v  # a fraction, not the full force
