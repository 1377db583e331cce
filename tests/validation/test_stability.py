"""Stable at any viscosity. The quick variants of the `tallow validate` cases
(hydrostatic_dfsph, poiseuille_implicit, cantilever, viscosity_sweep) and the pieces under them."""

import numpy as np
import pytest

from pipeline.shot import ShotError
from pipeline.validation import CASES
from pipeline.validation.stability import _wax_slope_text

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def cpu():
    from solver import runtime

    runtime.init("cpu")
    return "cpu"


def test_cases_registered():
    for name in ("hydrostatic_dfsph", "poiseuille_implicit", "cantilever", "viscosity_sweep"):
        assert name in CASES


@pytest.mark.parametrize("case", ["hydrostatic_dfsph", "hydrostatic_dfsph_map"])
def test_hydrostatic_dfsph(cpu, case):
    r = CASES[case](True, cpu)
    assert r.details["leaked_particles"] == 0
    assert r.error <= 0.001, r.details  # docs/validation.md: incompressible schemes about 0.1 %
    assert r.passed
    assert r.details["density_iterations_per_step"] >= 2


def test_poiseuille_implicit_both_viscosities(cpu):
    r = CASES["poiseuille_implicit"](True, cpu)
    assert r.passed, r.details
    stiff = r.details["nu=0.01"]
    assert stiff["error"] <= 0.02
    assert stiff["dt_over_explicit_limit"] > 100  # far beyond what an explicit step may take
    assert stiff["cg"]["unconverged"] == 0 and stiff["cg"]["solves"] > 0


def test_cantilever_tip_deflection(cpu):
    r = CASES["cantilever"](True, cpu)
    assert r.details["anchored"] > 0
    assert r.details["settled_change"] < 0.01
    assert r.error <= 0.05, r.details
    assert r.passed


def test_viscosity_sweep(cpu):
    r = CASES["viscosity_sweep"](True, cpu)
    d = r.details["dfsph"]
    imp = d["implicit"]
    assert all(v["status"] == "ok" for v in imp.values()), imp
    speeds = [imp[k]["front_speed"] for k in ("0.001", "0.1", "10", "1000", "100000")]
    assert all(a > b for a, b in zip(speeds, speeds[1:])), speeds
    assert imp["100000"]["centroid_travel"] < 0.004  # less than one particle spacing
    assert imp["100000"]["cg_unconverged"] == 0
    # the explicit form runs where its limit allows and cannot take the stiff end: the run stops
    # with a diagnosis naming the viscosity term, not a crawl
    assert d["explicit"]["0.001"]["status"] == "ok"
    assert d["explicit"]["100000"]["status"] == "TimeStepTooSmall"
    assert "viscosity" in d["explicit"]["100000"]["note"]
    assert r.passed


# ---------------------------------------------------------------- the pieces
def test_quadratic_gradient_weights_exact_for_quadratic_fields():
    from scipy.spatial import cKDTree

    from solver.seeding import lattice
    from solver.terms.elasticity import MAX_REST_NEIGHBOURS, quadratic_gradient_weights

    s = 0.01
    x = lattice((0, 0, 0), (0.04, 0.06, 0.03), s)  # a small box: corners, edges, faces, inside
    h = np.full(len(x), 2 * s)
    nbr = np.full((len(x), MAX_REST_NEIGHBOURS), -1, np.int32)
    cnt = np.zeros(len(x), np.int32)
    for i, js in enumerate(cKDTree(x).query_ball_point(x, 2 * s * (1 - 1e-9))):
        js = [j for j in js if j != i]
        cnt[i] = len(js)
        nbr[i, : len(js)] = js
    g, g_rev = quadratic_gradient_weights(x, nbr, cnt, h, "cubic", ridge=1e-9)
    u = lambda p: np.stack([p[:, 0] ** 2 + 3 * p[:, 1], p[:, 1] * p[:, 2], 2 * p[:, 0] * p[:, 2]], axis=1)
    grad = lambda p: np.stack(
        [
            np.stack([2 * p[:, 0], 3 + 0 * p[:, 0], 0 * p[:, 0]], 1),
            np.stack([0 * p[:, 0], p[:, 2], p[:, 1]], 1),
            np.stack([2 * p[:, 2], 0 * p[:, 0], 2 * p[:, 0]], 1),
        ],
        axis=1,
    )
    ux = u(x)
    est = np.zeros((len(x), 3, 3))
    for i in range(len(x)):
        js = nbr[i, : cnt[i]]
        est[i] = (ux[js] - ux[i]).T @ g[i, : cnt[i]]
    inside = cnt == 26  # a full neighbourhood (support 2 spacings): three layers on every axis
    assert inside.sum() >= 8
    assert np.allclose(est[inside], grad(x)[inside], atol=1e-6)
    # faces and edges (one-sided): fields with cross terms, as a bent beam's u_x = −y θ(x), are exact
    # (a first-order fit is biased there: the surface strain of a beam would come out low)
    cross = lambda p: np.stack([p[:, 0] * p[:, 2] + p[:, 1], p[:, 1] * p[:, 2], p[:, 0] * p[:, 1] + 2 * p[:, 2]], 1)
    cross_grad = lambda p: np.stack(
        [
            np.stack([p[:, 2], 1 + 0 * p[:, 0], p[:, 0]], 1),
            np.stack([0 * p[:, 0], p[:, 2], p[:, 1]], 1),
            np.stack([p[:, 1], p[:, 0], 2 + 0 * p[:, 0]], 1),
        ],
        axis=1,
    )
    ux = cross(x)
    surface = (cnt >= 11) & (cnt < 26)
    assert surface.sum() > 20
    for i in np.nonzero(surface)[0]:
        js = nbr[i, : cnt[i]]
        assert np.allclose((ux[js] - ux[i]).T @ g[i, : cnt[i]], cross_grad(x[i : i + 1])[0], atol=1e-6)
    # every particle, corners included, reproduces a linear field (first-order consistency)
    A = np.array([[1.0, 2.0, -0.5], [0.3, -1.0, 0.7], [0.0, 0.4, 2.0]])
    lin = x @ A.T
    for i in range(len(x)):
        js = nbr[i, : cnt[i]]
        assert np.allclose((lin[js] - lin[i]).T @ g[i, : cnt[i]], A, atol=1e-5)
    # g_rev is g of the reversed pair
    i, m = 5, 3
    j = nbr[i, m]
    assert np.allclose(g_rev[i, m], g[j, list(nbr[j, : cnt[j]]).index(i)])


def test_implicit_viscosity_leaves_uniform_motion_alone(cpu, tmp_path):
    """A uniform velocity feels no viscous force, however stiff (μ = 1e5, dt ≫ limit)."""
    from pipeline.shot import load_shot
    from solver.simulate import Simulation

    text = """
[shot]
name = "uniform"
frames = [1, 10]
[domain]
min = [0.0, 0.0, 0.0]
max = [0.06, 0.06, 0.06]
walls = "none"
periodic = [true, true, true]
[[objects]]
name = "goo"
material = "water"
shape = { type = "box", min = [0.0, 0.0, 0.0], max = [0.06, 0.06, 0.06] }
spacing = 0.005
phase = "liquid"
velocity = [0.3, -0.1, 0.2]
material_overrides = { viscosity_table = [[20.0, 1.0e5]] }
[solver]
scheme = "dfsph"
kernel = "cubic"
gravity = [0.0, 0.0, 0.0]
dt_max = 1.0e-3
[terms.viscosity]
method = "implicit"
"""
    (tmp_path / "u.toml").write_text(text)
    sim = Simulation(load_shot(tmp_path / "u.toml"), cpu)
    sim.advance_to(0.005, 1)
    v = sim.state.velocity.to_numpy()[sim.state.n_boundary : sim.state.n]
    assert np.allclose(v, [0.3, -0.1, 0.2], atol=1e-4)
    visc = next(t for t in sim.terms if t.name == "viscosity")
    assert visc.cg_stats["solves"] == sim.substeps and visc.cg_stats["unconverged"] == 0


def test_auto_viscosity_is_explicit_when_the_step_allows(cpu):
    from pipeline.validation.flow import poiseuille

    r = poiseuille(True, cpu, laplacian="morris", nu=1e-2, method="auto", times=(3e-4,))
    assert r.details["cg"]["solves"] > 0 and r.details["cg"]["explicit_steps"] == 0  # dt ≫ limit: CG
    assert r.error <= 0.02


def test_explicit_viscosity_stops_with_a_diagnosis_at_the_stiff_end(cpu):
    from pipeline.validation.common import _shot
    from solver.simulate import Simulation, TimeStepTooSmall

    sim = Simulation(_shot(_wax_slope_text(1e5, "explicit")), cpu)
    with pytest.raises(TimeStepTooSmall, match="'viscosity'"):
        sim.advance_to(0.01, 1)


def test_shot_schema_for_the_new_options(tmp_path):
    from pipeline.shot import load_shot

    good = (
        _wax_slope_text(1.0, "implicit")
        .replace('scheme = "wcsph"', 'scheme = "dfsph"')
        .replace(
            "[terms.xsph]",
            "[solver.dfsph]\nmax_density_error = 0.001\n\n[terms.elasticity]\nsoftening_k = 3.0\n\n[terms.xsph]",
        )
    )
    (tmp_path / "good.toml").write_text(good)
    shot = load_shot(tmp_path / "good.toml")
    assert shot.spec.solver.scheme == "dfsph" and shot.spec.terms.viscosity.operator == "morris"
    assert shot.spec.terms.elasticity.softening_k == 3.0
    bad = _wax_slope_text(1.0, "implicit").replace('laplacian = "morris"', 'laplacian = "mcg03"')  # explicit only
    (tmp_path / "bad.toml").write_text(bad)
    with pytest.raises(ShotError, match="terms.viscosity"):
        load_shot(tmp_path / "bad.toml")
    bad2 = _wax_slope_text(1.0, "implicit").replace("[solver]", "[solver.dfsph]\nmax_iterations = 0\n\n[solver]")
    (tmp_path / "bad2.toml").write_text(bad2)
    with pytest.raises(ShotError):
        load_shot(tmp_path / "bad2.toml")


def test_dfsph_ghost_explicit_viscosity_stiff_wax_stays_bounded(cpu):
    """DFSPH + ghost (air ghosts) + explicit viscosity at μ = 1e3 on the wax slope: dt is the viscous
    limit (~1e-6 s). The viscous acceleration must not shrink the scheme's own step Δt_s that scales
    the density solve's standing-error correction: it did, and the run diverged within 5 substeps."""
    from pipeline.validation.common import _shot
    from solver.simulate import Simulation

    sim = Simulation(_shot(_wax_slope_text(1e3, "explicit", "dfsph")), cpu)
    sim.scheme.prime()
    sim._primed = True
    dt, reason = min(sim.dt_limits())
    assert reason == "viscosity"
    sim.advance_to(300 * dt, 1)  # raises SimulationDiverged on a runaway
    assert sim.substeps >= 300
    assert sim.scheme._own_dt > 100 * dt  # the standing error is still corrected over Δt_s, not one dt
    v = sim.state.velocity.to_numpy()[sim.state.n_boundary : sim.state.n]
    assert np.isfinite(v).all()
