"""The term registry and the parts' declarations: every listed term resolves to its class, the
classes say where they run, and a simulation holds exactly what its selected parts declare."""

import pytest

from pipeline.shot.model import TermsSection
from pipeline.shot.terms import TERMS

HEAT_FIELDS = {"heat_rate", "enthalpy"}
SURFACE_FIELDS = {"colour", "surface_normal", "surface_area"}


@pytest.fixture
def sim_with(cube_shot):
    """A simulation of a liquid paraffin cube with the given [terms] tables."""
    from solver import runtime
    from solver.simulate import Simulation

    runtime.init("cpu")
    return lambda terms: Simulation(cube_shot(terms, temperature_c=60.0, phase="liquid", sound_speed=1.0), "cpu")


def test_every_entry_resolves_to_its_class():
    from solver.parts import Phase
    from solver.terms.base import Term
    from solver.terms.registry import term_class

    for name, entry in TERMS.items():
        cls = term_class(name)
        assert issubclass(cls, Term) and cls.name == name, name
        assert cls.Params is entry.params, name
        assert isinstance(cls.phase, Phase), name


def test_shot_schema_has_one_table_per_term():
    assert list(TermsSection.model_fields) == list(TERMS)


def test_hook_order_follows_the_declared_phases():
    from solver.terms.registry import selected_classes

    order = [n for n, _ in selected_classes(reversed(list(TERMS)))]
    # heat first (seed fig. 10), solids move before the ghost boundary is read, XSPH after the forces
    # (seed fig. 9), splitting last (on the moved particles); flow control with the heat terms (its
    # cooling and absorption feed the heat budget; its forces come after the velocity update anyway)
    assert order == [
        "radiation",
        "emission",
        "conduction",
        "phase_change",
        "path_control",
        "shape_control",
        "elasticity",
        "rigid_remnants",
        "ghost",
        "viscosity",
        "viscoelasticity",  # after the viscosity: reads its μ, then replaces it for its solve
        "surface_tension",
        "adhesion",
        "xsph",
        "splitting",
    ]


def test_no_terms_allocate_nothing(sim_with):
    sim = sim_with("")
    assert sim.state.extra == [] and sim.terms == []
    assert [type(s).__name__ for s in sim.ctx.services.values()] == ["ObjectTables"]  # the scheme's


def test_a_term_brings_its_fields_and_services_only(sim_with):
    sim = sim_with("[terms.xsph]\n")
    assert set(sim.state.extra) == {"xsph_velocity"}
    sim = sim_with("[terms.conduction]\n")
    assert set(sim.state.extra) == HEAT_FIELDS
    assert [a.name for a in sim.attributes()][-1] == "enthalpy"  # the budget's restart state
    sim = sim_with("[terms.emission]\n")
    assert set(sim.state.extra) == HEAT_FIELDS | SURFACE_FIELDS


def test_a_terms_method_picks_the_fields_it_allocates(sim_with):
    """The viscosity's explicit force and its implicit solve from v* hold μ only; the warm-started
    solve adds each particle's last Δv, which the cache then carries as restart state."""
    for table in ("[terms.viscosity]\n", '[terms.viscosity]\nmethod = "implicit"\n'):
        sim = sim_with(table)
        assert set(sim.state.extra) == {"mu"} and "viscous_dv" not in [a.name for a in sim.attributes()]
    sim = sim_with('[terms.viscosity]\nmethod = "implicit"\nwarm_start = true\n')
    assert set(sim.state.extra) == {"mu", "viscous_dv"} and [a.name for a in sim.attributes()][-1] == "viscous_dv"


def test_heat_budget_closes_after_the_heat_terms(sim_with):
    from solver.services.heat_budget import HeatBudget

    sim = sim_with("[terms.conduction]\n[terms.phase_change]\n[terms.xsph]\n")
    names = [p.name for p in sim.parts]
    assert names.index("heating") == names.index("phase_change") + 1 < names.index("xsph")
    assert sim.service(HeatBudget).latent  # phase change asked for the latent heat


def test_an_undeclared_service_is_refused(sim_with):
    from solver.services.surface import SurfaceField

    sim = sim_with("[terms.xsph]\n")
    with pytest.raises(RuntimeError, match="SurfaceField"):
        sim.ctx.require(SurfaceField)


def test_splitting_brings_mixed_sizes_only_when_selected(sim_with):
    sim = sim_with("[terms.xsph]\n")
    assert not sim.ctx.kernels.mixed and not sim.ctx.mixed_sizes
    assert not any(name.startswith("split_") for name in sim.state.extra)
    assert sim.state.capacity == sim.state.n  # no room reserved: nothing adds particles
    base = sim.grid.max_neighbors
    sim = sim_with("[terms.xsph]\n[terms.splitting]\n")
    assert sim.ctx.kernels.mixed and sim.ctx.mixed_sizes and not sim.grid.uniform_h
    assert {"split_flag", "split_back", "split_source", "split_claimed"} <= set(sim.state.extra)
    assert sim.state.capacity == sim.state.n_boundary + 4 * sim.state.n_dynamic
    assert sim.grid.max_neighbors == base * 2  # (s + 2) / 2 with s = 2
