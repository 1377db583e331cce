"""The viscoelastic melt's validation cases (docs/validation.md, "Viscoelastic melt"), quick variants,
and the analytic references they stand on."""

import math

import numpy as np
import pytest

from pipeline.validation import CASES
from pipeline.validation.flow import poiseuille_reference
from pipeline.validation.viscoelastic import maxwell_poiseuille_reference


@pytest.fixture(scope="module")
def cpu():
    from solver import runtime

    runtime.init("cpu")
    return "cpu"


def test_the_maxwell_series_tends_to_the_newtonian_one_as_lambda_goes_to_zero():
    L, F, nu = 1e-3, 2e-4, 1e-6
    y = np.linspace(0, L, 41)[1:-1]
    for t in (0.05, 0.2):
        u, _ = maxwell_poiseuille_reference(y, t, L, nu, F, 1e-7, 1000.0)
        np.testing.assert_allclose(u, poiseuille_reference(y, t, L=L, nu=nu, F=F), rtol=1e-3)


def test_the_maxwell_series_starts_from_rest_and_ends_at_the_steady_profile():
    L, F, nu, rho, lam = 1e-3, 2e-4, 1e-6, 1000.0, 0.05
    y = np.linspace(0, L, 41)[1:-1]
    u0, tau0 = maxwell_poiseuille_reference(y, 0.0, L, nu, F, lam, rho)
    assert np.abs(u0).max() < 1e-3 * F * L * L / (8 * nu) and np.abs(tau0).max() < 1e-2 * rho * F * L
    u, tau = maxwell_poiseuille_reference(y, 5.0, L, nu, F, lam, rho)
    np.testing.assert_allclose(u, F / (2 * nu) * y * (L - y), rtol=1e-3)
    np.testing.assert_allclose(tau, rho * F * (L / 2 - y), atol=1e-3 * rho * F * L)
    # elastic: the centre overshoots its steady speed, which a Newtonian start-up never does
    centre = [maxwell_poiseuille_reference([L / 2], t, L, nu, F, lam, rho)[0][0] for t in (0.2, 0.3)]
    assert max(centre) > 1.03 * F * L * L / (8 * nu) and not math.isnan(centre[0])


@pytest.mark.slow
@pytest.mark.parametrize("case", ["maxwell_relaxation", "maxwell_poiseuille", "maxwell_newtonian_limit"])
def test_case_passes(cpu, case):
    r = CASES[case](True, cpu)
    assert r.passed, r.details
    assert r.error <= r.tolerance


@pytest.mark.slow
def test_the_stability_sweep_is_finite_and_gains_no_energy(cpu):
    r = CASES["viscoelastic_sweep"](True, cpu)
    assert r.passed, r.details
    runs = {k: v for k, v in r.details.items() if k.startswith("G=")}
    assert len(runs) == 9
    assert all(math.isfinite(d["energy_growth"]) for d in runs.values())
    assert r.details["max_speed_over_front"] <= 1.0
