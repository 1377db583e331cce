"""Adaptive splitting against its references: the quick variants of the `tallow validate` cases
split_mass and hydrostatic_band (docs/validation.md)."""

import pytest

from pipeline.validation import CASES

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def cpu():
    from solver import runtime

    runtime.init("cpu")
    return "cpu"


def test_split_mass(cpu):
    r = CASES["split_mass"](True, cpu)
    assert r.details["splits"] > 50 and r.details["particles_by_level"][1] > 0, r.details
    assert r.error <= 1e-6 and r.passed, r.details


def test_hydrostatic_band(cpu):
    r = CASES["hydrostatic_band"](True, cpu)
    assert r.details["band_particles"] > 500, r.details  # the band is there and stays split
    assert r.error <= 0.01, r.details
    assert r.details["rms_speed_over_sqrt_gH"] <= 0.01, r.details
    assert r.passed
