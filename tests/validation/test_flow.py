"""Flow validation (docs/validation.md), quick variants, through the shot -> solver path."""

import pytest

from pipeline.validation import CASES, flow


@pytest.mark.parametrize(
    "case", ["hydrostatic", "poiseuille", "dambreak", "hydrostatic_map", "poiseuille_map", "dambreak_map"]
)
def test_flow_case(case):
    result = CASES[case](quick=True, arch="cpu")
    assert result.error <= result.tolerance, result.details
    assert result.passed, result.details


def test_hydrostatic_keeps_every_particle():
    result = flow.hydrostatic(quick=True, arch="cpu")
    assert result.details["leaked_particles"] == 0


def test_poiseuille_reference_series():
    import numpy as np

    y = np.linspace(0, 1e-3, 11)
    steady = flow.poiseuille_reference(y, 1e3)
    np.testing.assert_allclose(steady.max(), 2e-4 * 1e-6 / (8 * 1e-6), rtol=1e-6)
    assert np.allclose(flow.poiseuille_reference(y, 0.0), 0.0, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("boundary", ["particles", "map"])
def test_stickiness_follows_alpha(boundary):
    result = flow.stickiness(quick=True, arch="cpu", boundary=boundary)
    travel = result.details["travel_m"]
    assert travel["0.2"] < travel["0.5"] < travel["0.8"], travel
    assert result.details["airborne_at"]["0.2"] == 0
