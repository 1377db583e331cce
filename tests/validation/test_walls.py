"""Wall and viscosity validation (docs/validation.md, "Walls and rotation"), through the shot -> solver
path: the Nusselt film's no-slip plate and free surface, and the angular momentum of a spinning blob."""

import pytest

from pipeline.validation import walls


@pytest.mark.parametrize(
    "viscosity",
    ["", 'method = "implicit"\n'],
    ids=["explicit-default", "implicit-default"],
)
def test_a_spinning_blob_keeps_its_angular_momentum(viscosity):
    """The default operator (Weiler et al. 2018's, explicit and implicit) keeps a rigid spin."""
    result = walls.spinning_blob(quick=True, arch="cpu", viscosity=viscosity)
    assert result.passed, result.details


def test_the_pairwise_laplacians_brake_a_rigid_spin():
    """Morris et al.'s form acts along v_i − v_j: a rigid rotation loses most of its spin within the
    viscous time R²/ν = 0.1 s. This is why it is not the operator for a spinning melt."""
    result = walls.spinning_blob(quick=True, arch="cpu", viscosity='laplacian = "morris"\n')
    assert result.details["kept"]["t=0.25"] < 0.5, result.details


def test_the_film_is_no_slip_at_the_plate_and_converges():
    """Nusselt film through the ghost term at α = 0: within 3 % at the finest quick resolution, the
    error falling from 8 to 12 layers."""
    result = walls.film_flow(quick=True, arch="cpu")
    assert result.passed, result.details


def test_a_remnant_whose_support_melts_falls_rigid_and_rests_on_the_plate():
    """The support melts off the hot plate; the block, a rigid remnant, comes down onto the plate
    within 2 spacings of it and keeps its shape within 1e-4 of its size on the way."""
    result = walls.falling_remnant(quick=True, arch="cpu")
    assert result.passed, result.details
    assert result.details["phase_change"]["melted"] > 100  # the support did melt


def test_a_mesh_bowl_as_a_volume_map_holds_its_water():
    result = walls.bowl_map(quick=True, arch="cpu")
    assert result.passed, result.details
    assert result.details["boundary_particles"] == 0  # the bowl is its map alone
    assert result.details["lowest_y"] >= result.details["bowl_bottom_inside_y"]
