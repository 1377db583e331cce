"""`tallow export` / `tallow run --stages usd,vdb` on an existing cache, through the real console script."""

import json
import subprocess

from pxr import Usd, UsdGeom

from render.export.synthetic import write_synthetic_cache

from .conftest import has_pyopenvdb, read_vdb


def run(cmd, *args):
    return subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, timeout=300)


def test_export_a_frame_range(tallow_cmd, shot_file, tmp_path):
    out = tmp_path / "run"
    write_synthetic_cache(out / "cache", particles=300, boundary=50)
    stages = "usd,vdb" if has_pyopenvdb() else "usd"
    proc = run(tallow_cmd, "export", shot_file, "--out", out, "--frames", "1002:1003", "--stages", stages)
    assert proc.returncode == 0, proc.stderr
    figures = json.loads(proc.stdout)["stages"]
    assert figures["usd"]["frames"] == 2
    stage = Usd.Stage.Open(str(out / "usd" / "synthetic.usdc"))
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (1002, 1003)
    assert UsdGeom.Points(stage.GetPrimAtPath("/World/fluid/blob")).GetPointsAttr().GetTimeSamples() == [1002, 1003]
    assert UsdGeom.Mesh(stage.GetPrimAtPath("/World/colliders/plate"))  # from the shot
    if "vdb" in figures:
        files = sorted((out / "vdb").iterdir())
        assert [p.name for p in files] == ["synthetic.1002.vdb", "synthetic.1003.vdb"]
        assert [s["metadata"]["frame"] for s in read_vdb(files)] == [1002, 1003]


def test_run_stages_with_a_missing_vdb_interpreter(tallow_cmd, shot_file, tmp_path):
    out = tmp_path / "run"
    write_synthetic_cache(out / "cache", particles=100, boundary=0)
    shot_file.write_text(
        shot_file.read_text().replace("voxel_size = 0.004", 'voxel_size = 0.004\npython = "/nonexistent/python3"')
    )
    proc = run(tallow_cmd, "run", shot_file, "--out", out, "--stages", "vdb")
    assert proc.returncode == 1
    assert "apt-get install python3-openvdb" in proc.stderr and "/nonexistent/python3" in proc.stderr


def test_a_cache_of_another_shot_is_bad_input(tallow_cmd, shot_file, tmp_path):
    out = tmp_path / "run"
    write_synthetic_cache(out / "cache", particles=100, shot_name="other_shot")
    proc = run(tallow_cmd, "export", shot_file, "--out", out, "--stages", "usd")
    assert proc.returncode == 2
    assert "other_shot" in proc.stderr


def test_bench_export_prints_a_table_and_writes_a_plot(tallow_cmd, tmp_path):
    proc = run(tallow_cmd, "bench", "export", "--particles", "1500", "--out", tmp_path)
    assert proc.returncode == 0, proc.stderr
    for row in ("USD single", "USD clips") + (("VDB splat + write",) if has_pyopenvdb() else ()):
        assert row in proc.stdout
    assert (tmp_path / "export.png").stat().st_size > 0
    rows = json.loads((tmp_path / "export.json").read_text())["rows"]
    assert all(r["rate"] > 0 for r in rows)
