"""Sampling: primitives and watertight meshes -> lattice particles; colliders -> boundary shells."""

import math

import numpy as np
import pytest
import trimesh

from pipeline.shot.model import BoxShape, CylinderShape, MeshShape, PlaneShape, SphereShape
from solver import seeding


def test_box_volume_exact():
    pts = seeding.sample_solid(BoxShape(type="box", min=(0, 0, 0), max=(0.1, 0.2, 0.05)), 0.01)
    assert len(pts) == 10 * 20 * 5
    assert pts.min() > 0 and pts[:, 1].max() < 0.2


@pytest.mark.parametrize(
    "shape,volume",
    [
        (SphereShape(type="sphere", center=(0, 0, 0), radius=0.05), 4 / 3 * math.pi * 0.05**3),
        (
            CylinderShape(type="cylinder", center=(0, 0, 0), radius=0.03, height=0.08, axis="x"),
            math.pi * 0.03**2 * 0.08,
        ),
    ],
)
def test_primitive_volume(shape, volume):
    s = 0.004
    pts = seeding.sample_solid(shape, s)
    assert len(pts) * s**3 == pytest.approx(volume, rel=0.05)
    assert np.all(seeding.signed_distance(shape, pts) <= 1e-12)


def test_mesh_sampling_matches_volume(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.04)
    path = tmp_path / "ball.stl"
    mesh.export(path)
    shape = MeshShape(type="mesh", path=str(path), translate=(0.1, 0.05, 0.0))
    loaded = seeding.load_mesh(shape, path)
    s = 0.004
    pts = seeding.sample_solid(shape, s, loaded)
    assert len(pts) * s**3 == pytest.approx(mesh.volume, rel=0.05)
    assert np.allclose(pts.mean(0), (0.1, 0.05, 0.0), atol=s)


def test_open_mesh_refused(tmp_path):
    from pipeline.shot import ShotError

    mesh = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    mesh.faces = mesh.faces[:-2]  # punch a hole
    path = tmp_path / "open.obj"
    mesh.export(path)
    with pytest.raises(ShotError, match="watertight"):
        seeding.load_mesh(MeshShape(type="mesh", path=str(path)), path)


def test_rotated_box_shell_and_normals():
    shape = BoxShape(type="box", min=(-0.1, 0.0, -0.05), max=(0.1, 0.02, 0.05), rotate_deg=(0, 0, -30))
    s = 0.005
    shell = seeding.sample_shell(shape, s, 2 * s)
    d = seeding.signed_distance(shape, shell)
    assert np.all((d <= 0) & (d >= -2 * s))
    normals = seeding.colour_field_normals(shell, 2 * s)
    top = shell[np.argmax(shell @ np.array([math.sin(math.radians(30)), math.cos(math.radians(30)), 0.0]))]
    i = np.argmin(np.linalg.norm(shell - top, axis=1))
    # the top face's outward normal is the box's rotated +y
    assert normals[i] @ np.array([math.sin(math.radians(30)), math.cos(math.radians(30)), 0.0]) > 0.8


def test_plane_collider_is_a_shell_below_its_surface():
    shape = PlaneShape(type="plane", point=(0, 0.01, 0), normal=(0, 1, 0), size=(0.1, 0.06))
    s = 0.005
    pts = seeding.sample_shell(shape, s, 2 * s)
    assert pts[:, 1].max() < 0.01 and pts[:, 1].min() >= 0.01 - 2 * s - 1e-9
    assert len(pts) == 20 * 12 * 2


def test_walls_surround_the_domain_but_not_the_open_top():
    pts = seeding.sample_walls((0, 0, 0), (0.1, 0.1, 0.1), 0.01, 0.02, True, (False, False, False))
    assert pts[:, 1].max() < 0.1  # open top
    assert pts[:, 1].min() < 0 and pts[:, 0].min() < 0 and pts[:, 0].max() > 0.1
    inside = np.all((pts > 0) & (pts < 0.1), axis=1)
    assert not inside.any()


def test_lattice_density_calibration():
    """Masses are set so that a full lattice has exactly the rest density."""
    for kernel in ("mcg03", "cubic"):
        total = seeding.lattice_density_sum(kernel, 0.01, 0.02)
        assert total * 0.01**3 == pytest.approx(1.0, rel=0.1)


@pytest.mark.parametrize(
    "shape",
    [
        SphereShape(type="sphere", center=(0.01, 0.02, 0.0), radius=0.05),
        BoxShape(type="box", min=(-0.1, 0.0, -0.05), max=(0.1, 0.02, 0.05), rotate_deg=(0, 0, -30)),
        CylinderShape(type="cylinder", center=(0, 0, 0), radius=0.03, height=0.08, axis="z"),
    ],
)
@pytest.mark.parametrize("max_points", [1, 50, 400, 1 << 18])
def test_solid_chunks_are_sample_solid_in_slabs(shape, max_points):
    """The preflight counts particles slab by slab: the same points as sample_solid, same order."""
    s = 0.006
    whole = seeding.sample_solid(shape, s, anchor=(-0.2, 0.0, -0.2))
    chunks = list(seeding.solid_chunks(shape, s, anchor=(-0.2, 0.0, -0.2), max_points=max_points))
    assert np.array_equal(np.concatenate(chunks), whole)
    assert len(chunks) > 1 or max_points == 1 << 18  # small budgets do split the lattice
