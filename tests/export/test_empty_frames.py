"""A frame where the fluid has all evaporated (only boundary particles left) still exports."""

import numpy as np
import pytest
import trimesh
from pxr import Usd, UsdGeom

from pipeline.cache import CORE_ATTRIBUTES, CacheReader, CacheWriter, Manifest
from pipeline.shot.export import UsdSpec, VdbSpec
from render.export.synthetic import OBJECTS, frame_arrays
from render.export.usd_points import export_usd
from render.export.vdb_volume import export_vdb, frame_path

from .conftest import needs_pyopenvdb, read_vdb, validation_errors


@pytest.fixture(scope="module")
def evaporating(tmp_path_factory):
    folder = tmp_path_factory.mktemp("evaporating")
    manifest = Manifest(
        shot_name="synthetic",
        shot_hash="0" * 64,
        code_version="test",
        fps=30.0,
        frame_start=1,
        frame_end=2,
        attributes=CORE_ATTRIBUTES,
        solver={},
        objects=OBJECTS,
    )
    writer = CacheWriter(folder, manifest)
    rng = np.random.default_rng(0)
    full = frame_arrays(0, 200, 0.004, 50, rng)
    boundary_only = {k: v[full["phase"] == 2] for k, v in full.items()}
    writer.write_frame(1, full)
    writer.write_frame(2, boundary_only)
    writer.finalize("complete")
    return CacheReader(folder)


@pytest.mark.parametrize("layout", ["single", "clips"])
def test_usd_points_go_empty(evaporating, tmp_path, layout):
    stage = Usd.Stage.Open(export_usd(evaporating, tmp_path, UsdSpec(layout=layout))["entry"])
    assert stage.GetTimeCodesPerSecond() == 30.0
    blob = UsdGeom.Points(stage.GetPrimAtPath("/World/fluid/blob"))
    assert len(blob.GetPointsAttr().Get(1)) > 0
    assert len(blob.GetPointsAttr().Get(2)) == 0 and len(blob.GetIdsAttr().Get(2)) == 0
    assert validation_errors(stage) == []


@needs_pyopenvdb
def test_vdb_grids_go_empty(evaporating, tmp_path):
    figures = export_vdb(evaporating, tmp_path, VdbSpec(), 0.004)
    first, second = read_vdb([frame_path(tmp_path, "synthetic", f) for f in (1, 2)])
    assert first["grids"]["density"]["active"] > 0
    assert set(second["grids"]) == {"density", "temperature", "vel"}
    assert all(g["active"] == 0 for g in second["grids"].values())
    assert figures["mass_kg"] == pytest.approx(first["grids"]["density"]["sum"] * 0.004**3, rel=1e-6)


@pytest.mark.parametrize("layout", ["single", "clips"])
def test_surface_and_volume_go_empty(evaporating, tmp_path, layout):
    from render.export.usd_shot import FieldPlan

    plan = FieldPlan(
        voxel_size=0.004,
        volume_grids=("density", "temperature", "vel"),
        vdb_dir=tmp_path / "vdb",
        surface=True,
        surface_iso=0.45,
        surface_smoothing=10,
        surface_files=("obj",),
        color=None,
    )
    usd_dir = tmp_path / "usd"
    figures = export_usd(evaporating, usd_dir, UsdSpec(layout=layout), fields=plan)
    stage = Usd.Stage.Open(figures["entry"])
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/surface/synthetic"))
    assert len(mesh.GetPointsAttr().Get(1)) > 0 and len(mesh.GetFaceVertexIndicesAttr().Get(1)) > 0
    assert len(mesh.GetPointsAttr().Get(2)) == 0 and len(mesh.GetFaceVertexIndicesAttr().Get(2)) == 0
    assert figures["vdb_pending"] == 2
    assert sorted(p.name for p in (usd_dir / "surface").iterdir()) == ["synthetic.0001.obj", "synthetic.0002.obj"]
    assert len(trimesh.load(usd_dir / "surface" / "synthetic.0001.obj", force="mesh").faces) > 0
    assert "\nv " not in (usd_dir / "surface" / "synthetic.0002.obj").read_text()
    # the files are missing (no VDB stage here): those are the only findings
    errors = validation_errors(stage)
    assert len(errors) == 2 and all("UnresolvableDependency" in e for e in errors), errors
