"""Heat validation through the shot path (docs/validation.md, heat): quick variants of the
`tallow validate` cases, plus the reference formulas themselves."""

import math

import pytest

from pipeline.validation import heat as vh


@pytest.fixture(scope="module", autouse=True)
def _taichi():
    from solver import runtime

    runtime.init("cpu")


def test_reference_formulas():
    for st, lam in vh.STEFAN_TABLE:  # the λ table of docs/validation.md
        assert vh.stefan_lambda(st) == pytest.approx(lam, abs=1e-4)
    # the paraffin example: St = 0.31, λ = 0.377, s(60 s) = 1.78 mm, s(600 s) = 5.64 mm
    alpha = 0.21 / (900 * 2500)
    lam = vh.stefan_lambda(2500 * 25 / 2e5)
    assert lam == pytest.approx(0.377, abs=1e-3)
    assert 2 * lam * math.sqrt(alpha * 60) == pytest.approx(1.78e-3, rel=3e-3)
    assert 2 * lam * math.sqrt(alpha * 600) == pytest.approx(5.64e-3, rel=3e-3)
    # a 1 cm wax sphere, ε = 0.95, cools from 350 K to 320 K in 845 s with T∞ = 293 K
    k = 0.95 * vh.SIGMA_SB * 3 / (900 * 0.01 * 2500)
    assert vh.radiative_time(320.0, 350.0, 293.0, k) == pytest.approx(845, abs=1)


def test_gaussian_conduction():
    r = vh.gaussian_conduction(True, "cpu")
    runs = r.details["runs"]
    assert runs[-1]["rel_l2"] <= 0.01, r.details
    assert all(run["energy_drift_rel_excess"] <= 1e-5 for run in runs), r.details
    assert runs[-1]["rel_l2"] < runs[0]["rel_l2"], r.details
    assert min(r.details["orders"]) >= 1.5, r.details  # second order on the lattice
    assert r.passed


@pytest.mark.parametrize("boundary", ["particles", "map"])
def test_stefan_paraffin(boundary):
    """The held face as boundary particles or as a map collider's conduction integral."""
    r = vh.stefan(True, "cpu", boundary=boundary)
    assert r.passed, r.details
    assert set(r.details["rel_errors"]) == {"t=60", "t=600"}


def test_stefan_needs_latent_heat():
    """The seed's model (no latent heat) runs far ahead of the front: the case can fail."""
    r = vh.stefan(True, "cpu", latent_heat=False)
    assert not r.passed and r.error > 0.2, r.details


def test_radiative_cooling():
    r = vh.radiative_cooling(True, "cpu")
    assert r.passed, r.details


@pytest.mark.parametrize("boundary", ["particles", "map"])
def test_point_source_irradiance_and_shadow(boundary):
    """The screen as boundary particles or as a map collider (whose surface samples cast the shadow)."""
    r = vh.point_source(True, "cpu", boundary=boundary)
    assert r.details["lit"] > 10 and r.details["shadowed"] > 10
    assert r.error <= 0.02, r.details
    assert r.details["max_shadowed_W"] == 0.0 and r.details["max_behind_face_W"] == 0.0
    assert r.passed, r.details
