"""Heat plumbing: the shot schema's heat keys, compaction with stable ids, enthalpy round trip,
conservation of a uniform temperature, the heat terms compile nothing unless selected."""

import numpy as np
import pytest

from pipeline.shot import ShotError


def test_radiation_needs_a_source(cube_shot):
    with pytest.raises(ShotError, match="heat_sources"):
        cube_shot("[terms.radiation]\n")
    with pytest.raises(ShotError):
        cube_shot("[[heat_sources]]\nname = 'a'\nposition = [0.0, 0.0, 0.0]\npower_w = -1.0\nradius = 0.01\n")


def test_uniform_temperature_stays_uniform(cube_shot):
    from solver import runtime
    from solver.services.heat_budget import HeatBudget
    from solver.simulate import Simulation

    runtime.init("cpu")
    sim = Simulation(cube_shot("[terms.conduction]\n"), "cpu")
    e0 = sim.service(HeatBudget).energy()
    sim.advance_to(1.0, 1)
    t = sim.state.temperature.to_numpy()[: sim.state.n]
    assert np.ptp(t) < 1e-4 and t[0] == pytest.approx(313.15, abs=1e-4)
    assert sim.service(HeatBudget).energy() == pytest.approx(e0, rel=1e-12)


def test_compaction_keeps_order_and_ids(cube_shot):
    from solver import runtime
    from solver.simulate import Simulation

    runtime.init("cpu")
    sim = Simulation(cube_shot("[terms.phase_change]\n"), "cpu")
    s = sim.state
    ids = s.id.to_numpy()[: s.n].copy()
    keep = np.ones(s.capacity, np.int32)
    drop = [s.n_boundary + 3, s.n_boundary + 10, s.n - 1]
    keep[drop] = 0
    s.keep.from_numpy(keep)
    n0 = s.n
    assert s.compact(s.keep) == 3
    assert s.n == n0 - 3
    expected = np.delete(ids, drop)
    assert np.array_equal(s.id.to_numpy()[: s.n], expected)
    # kernels read the new count at run time (no recompilation)
    sim.advance_to(0.1, 1)
    assert s.n_dynamic == n0 - 3 - s.n_boundary


def test_evaporation_removes_and_accounts_mass(cube_shot):
    from solver import runtime
    from solver.simulate import Simulation

    runtime.init("cpu")
    sim = Simulation(cube_shot("[terms.phase_change]\n", temperature_c=250.0, phase="liquid"), "cpu")
    mass = float(sim.state.mass.to_numpy()[: sim.state.n].sum())
    sim.advance_to(0.01, 1)
    st = sim.stats()["phase_change"]
    assert sim.state.n_dynamic == 0 and st["evaporated"] == 216
    assert st["removed_mass_kg"] == pytest.approx(mass, rel=1e-6)


def test_latent_heat_delays_melting(cube_shot):
    """A particle at T_m with L to absorb stays solid until m L has gone in, then turns liquid."""
    from solver import runtime
    from solver.simulate import Simulation

    runtime.init("cpu")
    sim = Simulation(cube_shot("[terms.phase_change]\n"), "cpu")
    n = sim.state.n_dynamic
    sim.set_temperature(np.full(n, 328.15, np.float32))  # exactly T_m, solid: h = 0
    h = sim.state.enthalpy.to_numpy()
    h[:n] = 2.0e5 * 0.999  # just short of L
    sim.state.enthalpy.from_numpy(h)
    sim.advance_to(0.05, 1)
    assert (sim.state.phase.to_numpy()[:n] == 0).all()
    assert sim.state.temperature.to_numpy()[:n] == pytest.approx(328.15, abs=1e-3)
    h[:n] = 2.0e5 * 1.001
    sim.state.enthalpy.from_numpy(h)
    sim.advance_to(0.1, 2)
    assert (sim.state.phase.to_numpy()[:n] == 1).all()


def test_conduction_step_limit_takes_each_pairs_harmonic_mean_conductivity():
    from solver.terms.conduction import conduction_limit

    wax = {"rho_c": 900.0 * 50.0, "conductivity": 0.21}
    ceramic = {"rho_c": 0.0, "conductivity": 1.0}  # a collider: fixed temperature, no heat capacity of its own
    insulated = {"rho_c": 0.0, "conductivity": 0.0}
    dx, f = 1e-3, 0.1
    pair = 2 * 0.21 * 1.0 / 1.21  # what the pair sum uses between wax and ceramic, above wax's own 0.21
    assert conduction_limit([wax, ceramic, insulated], f, dx) == pytest.approx(f * 900 * 50 * dx**2 / pair)
    assert conduction_limit([wax, insulated], f, dx) == pytest.approx(f * 900 * 50 * dx**2 / 0.21)
    assert conduction_limit([insulated], f, dx) == float("inf")
    butter = {"rho_c": 911.0 * 2500.0, "conductivity": 0.17}
    both = conduction_limit([wax, butter], f, dx)  # wax with wax binds (wax: least rho c per conductivity)
    assert both == pytest.approx(f * 900 * 50 * dx**2 / 0.21)
