"""The vtk stage: the .pvd series read back with VTK's own readers (through pyvista's PVD reader and
vtkXMLPolyDataReader), every attribute of every frame bit for bit; re-runs; damaged and missing frames."""

import json
import os
import shutil
import socket
import subprocess

import numpy as np
import pytest
import pyvista as pv
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkDataArray
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

from pipeline.cache import CacheReader
from pipeline.shot.export import VtkSpec
from render.export.synthetic import write_synthetic_cache
from render.export.vtk_series import SCRATCH_PREFIX, SurfacePlan, export_vtk

from .conftest import FRAMES


def run(cmd, *args, env=None):
    return subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, timeout=300, env=env)


def read_vtp(path) -> "vtkXMLPolyDataReader":
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    assert reader.GetErrorCode() == 0, path
    return reader.GetOutput()


def same_bits(got: np.ndarray, want: np.ndarray, what: str) -> None:
    assert got.dtype == want.dtype, f"{what}: {got.dtype}, the cache's {want.dtype}"
    assert got.shape == want.shape, f"{what}: {got.shape}, the cache's {want.shape}"
    assert got.tobytes() == want.tobytes(), f"{what}: differs from the cache"


@pytest.fixture(scope="module")
def series(cache, tmp_path_factory):
    reader, arrays = cache
    out = tmp_path_factory.mktemp("vtk")
    figures = export_vtk(reader, out, surface=SurfacePlan(0.004, 0.45, 10))
    return reader, arrays, out, figures


def test_the_series_holds_every_attribute_of_every_frame_bit_for_bit(series):
    reader, arrays, out, figures = series
    m = reader.manifest
    assert figures["frames"] == FRAMES[1] - FRAMES[0] + 1
    pvd = pv.get_reader(out / "synthetic.pvd")  # pyvista's PVD reader: VTK's XML readers per file
    frames = list(range(FRAMES[0], FRAMES[1] + 1))
    times = []
    for f in frames:
        with reader.frame(f) as fr:
            times.append(fr.meta["time"])
    assert pvd.time_values == times  # exactly the frames' simulated times, as floats
    assert times == [(f - m.frame_start) / m.fps for f in frames]
    for f, t in zip(frames, times):
        pvd.set_active_time_value(t)
        blocks = pvd.read()
        particles, surface = blocks[0], blocks[1]
        want = arrays[f]
        same_bits(np.asarray(particles.points), want["position"], f"frame {f} points")
        assert particles.n_verts == len(want["id"])  # one vertex cell per particle: ParaView draws them
        for attr in m.attributes:
            if attr.name != "position":
                same_bits(np.asarray(particles.point_data[attr.name]), want[attr.name], f"frame {f} {attr.name}")
        assert set(particles.point_data.keys()) == {a.name for a in m.attributes} - {"position"}
        units = dict(s.split("=", 1) for s in particles.field_data["units"])
        assert units == {a.name: a.unit for a in m.attributes}
        assert int(particles.field_data["frame"][0]) == f and float(particles.field_data["time"][0]) == t
        assert surface.n_cells > 0 and set(surface.point_data.keys()) >= {"temperature", "Normals"}
    # each array's unit also sits in VTK's own UNITS_LABEL key, read back by VTK's reader
    data = read_vtp(out / f"synthetic.{frames[0]:04d}.vtp")
    for attr in m.attributes:
        array = data.GetPoints().GetData() if attr.name == "position" else data.GetPointData().GetArray(attr.name)
        assert array.GetInformation().Get(vtkDataArray.UNITS_LABEL()) == attr.unit, attr.name
    same_bits(
        vtk_to_numpy(data.GetPointData().GetArray("id")), arrays[frames[0]]["id"], "id through vtkXMLPolyDataReader"
    )
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no scratch or temp files left


def test_boundary_particles_can_be_left_out(cache, tmp_path):
    reader, arrays = cache
    export_vtk(reader, tmp_path, VtkSpec(boundary=False, surface=False), frame_range=(1002, 1002))
    data = pv.read(tmp_path / "synthetic.1002.vtp")
    keep = arrays[1002]["phase"] != 2
    same_bits(np.asarray(data.point_data["id"]), arrays[1002]["id"][keep], "fluid ids")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["synthetic.1002.vtp", "synthetic.pvd"]


def test_export_command_writes_colliders_and_reruns_safely(tallow_cmd, shot_file, tmp_path):
    out = tmp_path / "run"
    write_synthetic_cache(out / "cache", particles=300, boundary=50)
    proc = run(tallow_cmd, "export", shot_file, "--out", out, "--stages", "vtk")
    assert proc.returncode == 0, proc.stderr
    figures = json.loads(proc.stdout)["stages"]["vtk"]
    assert figures["frames"] == 4 and figures["colliders"] == 3 and figures["surface"]
    pvd = pv.get_reader(out / "vtk" / "synthetic.pvd")
    blocks = pvd.read()
    assert len(blocks) == 2 + 3  # particles, surface, the shot's three colliders
    assert all(blocks[k].n_cells > 0 for k in range(2, 5))
    # again over part of the range: the series lists those frames only, the others' files are gone
    proc = run(tallow_cmd, "export", shot_file, "--out", out, "--stages", "vtk", "--frames", "1002:1003")
    assert proc.returncode == 0, proc.stderr
    assert pv.get_reader(out / "vtk" / "synthetic.pvd").time_values == [1 / 24, 2 / 24]
    names = sorted(p.name for p in (out / "vtk").iterdir())
    assert [n for n in names if n[len("synthetic.") :][:1].isdigit()] == ["synthetic.1002.vtp", "synthetic.1003.vtp"]
    assert not [n for n in names if n.startswith(".")]


@pytest.mark.parametrize("damage", ["truncated", "missing"])
def test_a_damaged_or_missing_frame_exits_2_naming_it_and_writes_nothing(tallow_cmd, shot_file, tmp_path, damage):
    out = tmp_path / "run"
    write_synthetic_cache(out / "cache", particles=200, boundary=20)
    assert run(tallow_cmd, "export", shot_file, "--out", out, "--stages", "vtk").returncode == 0
    before = {p.name: p.read_bytes() for p in (out / "vtk").iterdir()}
    bad = out / "cache" / "particles.1003.npz"
    if damage == "truncated":
        bad.write_bytes(bad.read_bytes()[:500])
    else:
        bad.unlink()
    proc = run(tallow_cmd, "export", shot_file, "--out", out, "--stages", "vtk")
    assert proc.returncode == 2, proc.stderr
    assert str(bad) in proc.stderr and "frame 1003" in proc.stderr
    assert ("not in the cache" if damage == "missing" else "not a readable .npz") in proc.stderr
    after = {p.name: p.read_bytes() for p in (out / "vtk").iterdir()}
    assert after == before  # the previous export as it was, nothing half-written beside it
    fresh = tmp_path / "fresh"
    shutil.copytree(out / "cache", fresh / "cache")
    proc = run(tallow_cmd, "export", shot_file, "--out", fresh, "--stages", "vtk")
    assert proc.returncode == 2 and str(fresh / "cache" / "particles.1003.npz") in proc.stderr
    assert not (fresh / "vtk").exists() or not list((fresh / "vtk").iterdir())


def test_a_killed_exports_scratch_folder_goes_with_the_next_export(tmp_path):
    folder = tmp_path / "cache"
    write_synthetic_cache(folder, particles=100, boundary=0, frames=(1001, 1001))
    out = tmp_path / "vtk"
    out.mkdir()
    host = "".join(c if c.isalnum() or c == "." else "_" for c in socket.gethostname())
    stale = out / f"{SCRATCH_PREFIX}{host}-{_dead_pid()}-abc123"
    stale.mkdir()
    (stale / "synthetic.1001.vtp").write_bytes(b"half")
    export_vtk(CacheReader(folder), out, VtkSpec(surface=False))
    assert not stale.exists()
    assert sorted(p.name for p in out.iterdir()) == ["synthetic.1001.vtp", "synthetic.pvd"]


def _dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    try:
        os.kill(proc.pid, 0)
    except ProcessLookupError:
        return proc.pid
    pytest.skip("the pid of an exited process was reused at once")


def test_a_write_that_fails_part_way_leaves_the_previous_export_whole(tallow_cmd, shot_file, tmp_path):
    """A file-size limit (RLIMIT_FSIZE: CPython ignores SIGXFSZ, so the write fails with EFBIG) stops
    VTK's writer on the first large frame file: exit 1, the previous series and files untouched."""
    import resource

    out = tmp_path / "run"
    write_synthetic_cache(out / "cache", particles=3000, boundary=0)
    assert run(tallow_cmd, "export", shot_file, "--out", out, "--stages", "vtk").returncode == 0
    before = {p.name: p.read_bytes() for p in (out / "vtk").iterdir()}
    limit = 60_000  # bytes: above the logs and colliders, below an uncompressed frame of 3,000+ particles

    def small_files():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    args = [*tallow_cmd, "export", shot_file, "--out", out, "--stages", "vtk", "--set", 'export.vtk.compression="none"']
    proc = subprocess.run(list(map(str, args)), capture_output=True, text=True, timeout=300, preexec_fn=small_files)
    assert proc.returncode == 1, proc.stderr[-2000:]
    assert f"{out / 'vtk' / 'synthetic.1001.vtp'}: VTK's writer failed" in proc.stderr
    assert {p.name: p.read_bytes() for p in (out / "vtk").iterdir()} == before  # no scratch left, nothing changed


def test_batch_runs_the_vtk_stage_once_and_skips_it_when_complete(tallow_cmd, shot_file, tmp_path):
    """`tallow batch --stages vtk` on an existing cache (a local Dask cluster of one worker)."""
    write_synthetic_cache(tmp_path / "synthetic" / "cache", particles=200, boundary=20)
    args = ("batch", shot_file, "--stages", "vtk", "--workers", "1", "--out", tmp_path, "--json")
    proc = run(tallow_cmd, *args)
    assert proc.returncode == 0, proc.stderr[-2000:]
    [member] = json.loads(proc.stdout)["members"]
    assert member["status"] == "done" and member["frames"] == "4/4"
    assert pv.get_reader(tmp_path / "synthetic" / "vtk" / "synthetic.pvd").time_values == [f / 24 for f in range(4)]
    proc = run(tallow_cmd, *args)
    assert proc.returncode == 0 and json.loads(proc.stdout)["members"][0]["status"] == "skipped", proc.stderr
