"""The domain walls as a closed-form map (solver/wall_map.py): its tables, its values against an
independent quadrature, its disk cache, and a shot with map walls through the solver."""

import numpy as np
import pytest
import taichi as ti

from pipeline.validation import flow
from solver import wall_map
from solver.kernels import KernelSet
from solver.seeding import kernel_w

H = 0.05  # support (m) of the probes
BOX = ([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])


@pytest.fixture(scope="module")
def cpu():
    from solver import runtime

    runtime.init("cpu")
    return "cpu"


def _box(family: str, open_top: bool = False, periodic=(False,) * 3, offset: float | None = None):
    k = KernelSet(family)
    tables = wall_map.cached_tables(k)
    off = wall_map.surface_offset(k, tables, 2.0) if offset is None else offset
    return wall_map.BoxWallMap(*BOX, open_top, periodic, tables, off)


def _probe(m):
    @ti.kernel
    def probe(x: ti.math.vec3, h: ti.f32) -> ti.math.vec4:
        phi, g = m.sample(x, h)
        return ti.math.vec4(phi, g[0], g[1], g[2])

    return lambda x, h=H: probe(ti.math.vec3(*x), h).to_numpy()


def _direct(family: str, x, h: float = H, cells: int = 60) -> float:
    """∫ W over the unit box's complement around x by a midpoint sum of its own (h / 30 cells)."""
    d = 2 * h / cells
    r = np.arange(-h, h, d) + d / 2
    X, Y, Z = np.meshgrid(r + x[0], r + x[1], r + x[2], indexing="ij")
    wall = (X < 0) | (X > 1) | (Y < 0) | (Y > 1) | (Z < 0) | (Z > 1)
    q = np.sqrt((X - x[0]) ** 2 + (Y - x[1]) ** 2 + (Z - x[2]) ** 2) / h
    w = kernel_w(family, q * h, h)
    return float((w * wall).sum() * d**3)


@pytest.mark.parametrize("family", ["cubic", "mcg03"])
def test_tables_by_symmetry(cpu, family):
    t = wall_map.build_tables(KernelSet(family))
    mid, omid = wall_map.LATTICE // 2, wall_map.LATTICE // (2 * wall_map.OCTANT_STRIDE)
    assert t["half"][0, 0] == pytest.approx(1.0, abs=1e-5)  # the whole support
    assert t["half"][-1, 0] == 0.0
    assert t["half"][mid, 0] == pytest.approx(0.5, abs=1e-5)  # a face through the centre
    assert t["quarter"][mid, mid, 0] == pytest.approx(0.25, abs=1e-5)
    assert t["octant"][omid, omid, omid, 0] == pytest.approx(0.125, abs=1e-5)
    q = t["quarter"][mid, mid]
    assert q[1] == pytest.approx(q[2], rel=1e-5) and q[1] > 0  # G points into the walls, equal on both axes


@pytest.mark.parametrize("family", ["cubic", "mcg03"])
def test_map_matches_an_independent_quadrature(cpu, family):
    m = _box(family, offset=0.0)  # the exact integral of the box's complement (the lattice calibration apart)
    probe = _probe(m)
    for x in (
        [0.5, 0.5, 0.5],
        [0.5, 0.01, 0.5],
        [0.5, -0.01, 0.5],
        [0.02, 0.01, 0.5],
        [0.01, 0.02, 0.03],
        [0.99, 0.97, 0.5],
    ):
        assert probe(x)[0] == pytest.approx(_direct(family, x), abs=2e-3), x


def test_cubic_gradient_is_the_maps_own(cpu):
    """For the cubic family ∫ ∇W is the gradient of ∫ W: compare with central differences."""
    m = _box("cubic", open_top=True)
    probe = _probe(m)
    e = 1e-3
    for x in ([0.5, 0.02, 0.5], [0.015, 0.03, 0.02], [0.97, 0.5, 0.99]):
        g = probe(x)[1:]
        num = [(probe(np.add(x, d))[0] - probe(np.subtract(x, d))[0]) / (2 * e) for d in np.eye(3) * e]
        np.testing.assert_allclose(g, num, atol=0.02 / H)


def test_open_top_and_periodic_axes_have_no_face(cpu):
    m = _box("cubic", open_top=True, periodic=(True, False, False))
    probe = _probe(m)
    assert probe([0.5, 0.995, 0.5])[0] == 0.0  # under the open top
    assert probe([0.001, 0.5, 0.5])[0] == 0.0  # at a periodic x face
    assert probe([0.5, 0.001, 0.5])[0] > 0.4  # the floor is there


def test_tables_cached_on_disk_and_a_damaged_file_rebuilt(cpu, tmp_path, monkeypatch):
    monkeypatch.setenv("TALLOW_CACHE_DIR", str(tmp_path))
    k = KernelSet("cubic")
    first = wall_map.cached_tables(k)
    (path,) = (tmp_path / "wall_maps").glob("*.npz")
    again = wall_map.cached_tables(k)
    for name in first:
        np.testing.assert_array_equal(first[name], again[name])
    path.write_bytes(b"not a table")
    rebuilt = wall_map.cached_tables(k)
    np.testing.assert_array_equal(first["half"], rebuilt["half"])
    assert np.load(path, allow_pickle=False)["half"].shape == first["half"].shape


def _assembled(text: str, tmp_path):
    from pipeline.shot import load_shot
    from solver.simulate import Simulation

    (tmp_path / "case.toml").write_text(text)
    return Simulation(load_shot(tmp_path / "case.toml"), "cpu")


@pytest.mark.parametrize("scheme", ["wcsph", "dfsph"])
def test_seeded_column_at_rest_density_against_map_walls(cpu, tmp_path, scheme):
    """The lattice seeded half a spacing from the faces has the interior's density in its first
    layer (the map's surface offset) and no wall particles."""
    solver = f'[solver]\nscheme = "{scheme}"\nkernel = "cubic"'
    sim = _assembled(flow.hydrostatic_shot(0.025, "map_rest", solver=solver, walls="map"), tmp_path)
    s = sim.state
    assert s.n_boundary == 0
    sim.scheme.build_and_density()
    x = s.position.to_numpy()[: s.n]
    rho = s.density.to_numpy()[: s.n] / 1000.0
    below_surface = x[:, 1] < 0.4 - 0.05
    near = below_surface & ((np.abs(x[:, 0]) > 0.075) | (np.abs(x[:, 2]) > 0.075) | (x[:, 1] < 0.025))
    inner = below_surface & ~near
    assert abs(rho[near].mean() - rho[inner].mean()) < 2e-3
    assert rho[below_surface].max() < 1.005


def test_contact_keeps_centres_inside_the_map_walls(cpu, tmp_path):
    """A drop thrown at the tank's corner stays in the domain (contact on the map's faces)."""
    text = flow.hydrostatic_shot(0.025, "map_throw", walls="map").replace(
        'phase = "liquid"', 'phase = "liquid"\nvelocity = [-3.0, -3.0, -3.0]'
    )
    sim = _assembled(text, tmp_path)
    sim.advance_to(0.1, 1)
    x = sim.state.position.to_numpy()[: sim.state.n]
    assert x[:, [0, 2]].min() >= -0.1 and x[:, 1].min() >= 0.0
    assert sim.state.n_dynamic == 1024


def test_implicit_viscosity_is_no_slip_at_map_walls(cpu):
    """The implicit solve's wall block: the steady flow between map-wall plates within 1 % (a
    solve that dropped the walls' block slips at the plates)."""
    r = flow.poiseuille(True, cpu, method="implicit", walls="map", times=(1.0,))
    assert r.error <= 0.01, r.details


def test_map_drag_matches_the_wall_lattice_at_the_first_layer(cpu):
    from solver.boundary_map import BoundaryMaps

    m = BoundaryMaps(KernelSet("cubic"), 8, 2.0, box=(*BOX, False, (False,) * 3))
    m.enable_drag(2.0)
    s = 0.01  # spacing; h = 2 s
    lattice = wall_map._lattice_drag("cubic", 2.0, 2.0) / s**2  # its sum in units of s

    @ti.kernel
    def drag(x: ti.math.vec3) -> ti.f32:
        return m.drag(x, 2 * s)[1, 1]  # the floor's normal: α = 0 here, and whole at any α

    assert drag(ti.math.vec3(0.5, s / 2, 0.5)) == pytest.approx(lattice, rel=1e-3)
    assert drag(ti.math.vec3(0.5, 0.5, 0.5)) == 0.0
    assert drag(ti.math.vec3(0.5, 1.5 * s, 0.5)) > drag(ti.math.vec3(0.5, s / 2, 0.5))  # weaker further in (negative)


def test_the_ghost_terms_friction_splits_the_walls_drag_and_xsph_share(cpu):
    """With α = 1 (free slip) a face keeps only its normal part, in the drag and in XSPH's share."""
    from solver.boundary_map import BoundaryMaps

    m = BoundaryMaps(KernelSet("cubic"), 8, 2.0, box=(*BOX, False, (False,) * 3, 1.0))
    m.enable_drag(2.0)

    @ti.kernel
    def both(x: ti.math.vec3) -> ti.types.matrix(2, 3, ti.f32):
        d, g = m.drag(x, 0.02), m.ghost_share(x, 0.02)
        return ti.Matrix([[d[0, 0], d[1, 1], d[2, 2]], [g[0, 0], g[1, 1], g[2, 2]]])

    out = both(ti.math.vec3(0.5, 0.005, 0.5)).to_numpy()  # over the floor, away from the side walls
    assert out[0, 1] < 0.0 and out[0, 0] == 0.0 and out[0, 2] == 0.0
    assert out[1, 1] > 0.1 and out[1, 0] == 0.0 and out[1, 2] == 0.0


def test_the_adhesion_table_does_the_calibrated_work_of_adhesion(cpu):
    """Between half-spaces the map's adhesion does W = ρ0² β ∫₀¹ u J(u) du, and the adhesion
    coefficient is calibrated on W = (π/4) ρ0² β ∫₀¹ r⁴ A(r) dr (surface_tension.py): the two
    integrals agree; the direction points out of the wall (the term pulls against it)."""
    from solver.boundary_map import BoundaryMaps
    from solver.terms.surface_tension import ADHESION_MOMENT

    t = wall_map.adhesion_table()
    u = np.linspace(-1.0, 1.0, len(t))
    ahead = u >= 0
    work = np.trapezoid(u[ahead] * t[ahead], u[ahead])
    assert work == pytest.approx(np.pi / 4 * ADHESION_MOMENT, rel=2e-3)
    assert t[-1] == 0.0 and t[len(t) // 2] > 0.0

    m = BoundaryMaps(KernelSet("cubic"), 8, 2.0, box=(*BOX, False, (False,) * 3))
    m.enable_adhesion()

    @ti.kernel
    def adhesion(x: ti.math.vec3) -> ti.math.vec3:
        return m.adhesion(x, 0.02)

    over_floor = adhesion(ti.math.vec3(0.5, 0.005, 0.5)).to_numpy()
    assert over_floor[1] > 0.0 and over_floor[0] == 0.0 and over_floor[2] == 0.0
    assert np.all(adhesion(ti.math.vec3(0.5, 0.5, 0.5)).to_numpy() == 0.0)
