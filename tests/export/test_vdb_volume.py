"""VDB volumes: written out of process, read back with pyopenvdb (in its own interpreter)."""

import sys

import numpy as np
import pytest

from pipeline.shot.export import VdbSpec
from render.export.vdb_volume import VdbWriterUnavailable, export_vdb, frame_path

from .conftest import FRAMES, fluid, needs_pyopenvdb, read_vdb

DX = 0.004


@pytest.fixture(scope="module")
def volumes(cache, tmp_path_factory):
    reader, arrays = cache
    out = tmp_path_factory.mktemp("vdb")
    calls = []
    figures = export_vdb(reader, out, VdbSpec(), DX, progress=lambda *a: calls.append(a))
    files = [frame_path(out, "synthetic", f) for f in arrays]
    return figures, read_vdb(files), arrays, calls, out


@needs_pyopenvdb
def test_one_file_per_frame_and_nothing_else(volumes):
    figures, summaries, arrays, calls, out = volumes
    assert sorted(p.name for p in out.iterdir()) == [f"synthetic.{f}.vdb" for f in arrays]  # no scratch left
    assert figures["frames"] == len(arrays)
    assert calls[-1] == ("vdb", len(arrays), len(arrays), f"frame {FRAMES[1]}")


@needs_pyopenvdb
def test_grid_names_classes_types_and_voxel_size(volumes):
    _, summaries, _, _, _ = volumes
    for s in summaries:
        grids = s["grids"]
        assert set(grids) == {"density", "temperature", "vel"}
        assert (grids["density"]["class"], grids["density"]["type"]) == ("fog volume", "float")
        assert (grids["temperature"]["class"], grids["temperature"]["type"]) == ("fog volume", "float")
        assert (grids["vel"]["type"], grids["vel"]["vector_type"]) == ("vec3s", "contravariant relative")
        assert [grids[g]["unit"] for g in ("density", "temperature", "vel")] == ["kg/m^3", "K", "m/s"]
        for g in grids.values():
            assert g["voxel_size"] == pytest.approx([DX] * 3)
        assert s["metadata"]["voxel_size_m"] == pytest.approx(DX)


@needs_pyopenvdb
def test_density_integrates_to_the_fluid_mass(volumes):
    _, summaries, arrays, _, _ = volumes
    for s, a in zip(summaries, arrays.values()):
        mass = float(fluid(a)["mass"].sum(dtype=np.float64))  # boundary particles carry no fluid mass
        assert s["grids"]["density"]["sum"] * DX**3 == pytest.approx(mass, rel=0.01)
    masses = [float(fluid(a)["mass"].sum()) for a in arrays.values()]
    assert len(set(np.round(masses, 9))) == len(masses)  # the count (and mass) changes every frame


@needs_pyopenvdb
def test_volumes_sit_where_the_particles_are(volumes):
    _, summaries, arrays, _, _ = volumes
    for s, a in zip(summaries, arrays.values()):
        f = fluid(a)
        lo, hi = (np.array(b) * DX for b in s["grids"]["density"]["bbox"])
        reach = f["h"].max() + DX
        assert (lo >= f["position"].min(0) - reach).all() and (hi <= f["position"].max(0) + reach).all()
        assert (lo <= f["position"].min(0)).all() and (hi >= f["position"].max(0)).all()
        t = s["grids"]["temperature"]
        assert f["temperature"].min() - 1e-3 <= t["active_min"] and t["active_max"] <= f["temperature"].max() + 1e-3
        assert s["grids"]["temperature"]["active"] == s["grids"]["density"]["active"]
        for name in ("density", "temperature"):  # empty voxels are background, not active zeros
            g = s["grids"][name]
            assert g["active"] == g["nonzero"] < g["bbox_voxels"]


@needs_pyopenvdb
def test_a_frame_subset_and_a_grid_subset(cache, tmp_path):
    reader, _ = cache
    figures = export_vdb(reader, tmp_path, VdbSpec(grids=("density",)), DX, frame_range=(1003, 1003))
    assert [p.name for p in tmp_path.iterdir()] == ["synthetic.1003.vdb"]
    (s,) = read_vdb([tmp_path / "synthetic.1003.vdb"])
    assert list(s["grids"]) == ["density"]
    assert figures["frames"] == 1


def test_a_missing_interpreter_names_the_fix(cache, tmp_path):
    reader, _ = cache
    with pytest.raises(VdbWriterUnavailable, match="apt-get install python3-openvdb") as err:
        export_vdb(reader, tmp_path, VdbSpec(python=str(tmp_path / "no-such-python")), DX)
    assert "no-such-python" in str(err.value)
    assert not list(tmp_path.iterdir())  # refused before any work


def test_an_interpreter_without_pyopenvdb_names_the_fix(cache, tmp_path):
    reader, _ = cache
    # this test environment's own interpreter: numpy 2 and no pyopenvdb
    with pytest.raises(VdbWriterUnavailable, match=r"has no pyopenvdb.*apt-get install python3-openvdb"):
        export_vdb(reader, tmp_path, VdbSpec(python=sys.executable), DX)
