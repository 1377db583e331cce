"""Colliders: UsdGeom.Mesh rebuilt from the shot's shapes, placed where the shot says."""

from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdGeom

from pipeline.shot import load_shot, shape_bounds
from pipeline.shot.export import UsdSpec
from render.export.usd_colliders import collider_mesh
from render.export.usd_points import export_usd

from .conftest import validation_errors

SHOTS = Path(__file__).resolve().parents[2] / "shots"


@pytest.mark.parametrize("layout", ["single", "clips"])
def test_collider_meshes_match_the_shot(cache, shot_file, tmp_path, layout):
    reader, _ = cache
    shot = load_shot(shot_file)
    stage = Usd.Stage.Open(export_usd(reader, tmp_path, UsdSpec(layout=layout), shot=shot)["entry"])
    for collider, prim_name in zip(shot.spec.colliders, ("plate", "post_1", "ball")):
        mesh = UsdGeom.Mesh(stage.GetPrimAtPath(f"/World/colliders/{prim_name}"))
        assert mesh, prim_name
        points = np.asarray(mesh.GetPointsAttr().Get())
        lo, hi = shape_bounds(collider.shape)
        tol = 1e-3 if collider.shape.type != "box" else 1e-6  # tessellated round shapes sit just inside
        np.testing.assert_allclose(points.min(0), lo, atol=tol)
        np.testing.assert_allclose(points.max(0), hi, atol=tol)
        np.testing.assert_allclose(np.asarray(mesh.GetExtentAttr().Get()), [points.min(0), points.max(0)], atol=1e-7)
        assert mesh.GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none
        counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
        assert counts.sum() == len(mesh.GetFaceVertexIndicesAttr().Get())
    assert validation_errors(stage) == []


def test_meshes_are_closed_and_face_outward(shot_file):
    shot = load_shot(shot_file)
    for collider in shot.spec.colliders:
        mesh = collider_mesh(collider.shape)
        assert mesh.is_watertight and mesh.volume > 0, collider.name  # positive volume: normals point out
    box = collider_mesh(shot.spec.colliders[0].shape)
    assert box.volume == pytest.approx(0.2 * 0.012 * 0.2)


def test_colliders_can_be_left_out(cache, shot_file, tmp_path):
    reader, _ = cache
    shot = load_shot(shot_file)
    spec = shot.spec.model_copy(
        update={
            "export": shot.spec.export.model_copy(
                update={"usd": shot.spec.export.usd.model_copy(update={"colliders": False})}
            )
        }
    )
    shot = type(shot)(path=shot.path, spec=spec, materials=shot.materials, assets=shot.assets, hash=shot.hash)
    stage = Usd.Stage.Open(export_usd(reader, tmp_path, spec.export.usd, shot=shot)["entry"])
    assert not stage.GetPrimAtPath("/World/colliders")


def test_a_mesh_collider_is_scaled_translated_and_rotated(tmp_path):
    import trimesh

    from pipeline.shot.model import MeshShape

    trimesh.creation.box(extents=(1.0, 2.0, 4.0)).export(tmp_path / "brick.obj")
    shape = MeshShape(type="mesh", path="brick.obj", scale=0.01, translate=(0.1, 0.2, 0.3), rotate_deg=(0.0, 90.0, 0.0))
    mesh = collider_mesh(shape, tmp_path / "brick.obj")
    np.testing.assert_allclose(mesh.bounds.mean(0), (0.1, 0.2, 0.3), atol=1e-9)  # about its own centre
    np.testing.assert_allclose(mesh.extents, (0.04, 0.02, 0.01), atol=1e-9)  # 90 deg about y swaps x and z
    assert mesh.volume == pytest.approx(8e-6)


@pytest.mark.parametrize("shot_path", sorted(SHOTS.glob("*.toml")), ids=lambda p: p.stem)
def test_every_shipped_shot_builds_its_collider_meshes(shot_path):
    shot = load_shot(shot_path)
    for i, collider in enumerate(shot.spec.colliders):
        mesh = collider_mesh(collider.shape, shot.assets.get(f"colliders[{i}].shape.path"))
        assert mesh.is_watertight and mesh.volume > 0
