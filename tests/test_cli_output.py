"""What the `tallow` command prints: only its own output on stdout (JSON with --json; logs and
Taichi's banner on stderr), `--version`, and a quiet end when the reader closes stdout early."""

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np

import pipeline
from pipeline.cache import CORE_ATTRIBUTES, CacheWriter, Manifest
from render.export.synthetic import OBJECTS, frame_arrays, write_synthetic_cache

ROOT = Path(__file__).resolve().parents[1]
BANNER = "[Taichi] version"


def tallow(cmd, *args, timeout=300):
    return subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, timeout=timeout)


def test_version_prints_the_package_version(tallow_cmd):
    proc = tallow(tallow_cmd, "--version")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == f"tallow {pipeline.__version__}\n"
    # the version lives twice, in the package and in the project metadata: they must agree
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["version"] == pipeline.__version__


def test_validate_json_is_only_json(tallow_cmd):
    proc = tallow(tallow_cmd, "validate", "radiative_cooling", "--quick", "--json")
    assert proc.returncode in (0, 1), proc.stderr  # 1: a case failed its tolerance, still JSON
    results = json.loads(proc.stdout)
    assert [r["case"] for r in results] == ["radiative_cooling"]
    assert BANNER in proc.stderr and "Starting on arch" in proc.stderr


def test_validate_list_json_is_only_json(tallow_cmd):
    proc = tallow(tallow_cmd, "validate", "--list", "--json")
    assert proc.returncode == 0, proc.stderr
    cases = json.loads(proc.stdout)
    assert "radiative_cooling" in [c["case"] for c in cases] and all(c["description"] for c in cases)


def test_info_json_is_only_json(tallow_cmd, tmp_path):
    write_synthetic_cache(tmp_path / "cache", particles=200, frames=(1001, 1002), boundary=20)
    proc = tallow(tallow_cmd, "info", tmp_path / "cache", "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert info["shot"] == "synthetic" and info["frames_on_disk"] == 2


def test_run_json_is_only_json_though_the_solver_imports_taichi_before_init(tallow_cmd, cube_shot, tmp_path):
    """`assemble` imports the kernel modules (and so taichi) before it initialises the runtime."""
    cube_shot()
    run = ["run", tmp_path / "cube.toml", "--stages", "simulate", "--frames", "1001:1001", "--out", tmp_path / "run"]
    proc = tallow(tallow_cmd, *run)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["shot"] == "cube"
    assert BANNER in proc.stderr


def test_the_first_taichi_import_goes_to_stderr_wherever_it_happens():
    code = (
        "from solver import runtime; runtime.quiet_taichi_import(); import solver.kernels; "
        "import taichi; print('only this')"
    )
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == "only this\n"
    assert BANNER in proc.stderr


def test_a_reader_that_stops_after_the_first_line_gets_no_traceback(tallow_cmd, tmp_path):
    """`tallow info CACHE --json | head -1`, with an output larger than a pipe holds (64 KiB), so
    that the command is still writing when the reader goes."""
    manifest = Manifest(
        shot_name="big",
        shot_hash="0" * 64,
        code_version="tests",
        fps=24.0,
        frame_start=1001,
        frame_end=1001,
        attributes=CORE_ATTRIBUTES,
        solver={},
        objects=OBJECTS,
    )
    writer = CacheWriter(tmp_path / "cache", manifest, overwrite=True)
    writer.write_frame(1001, frame_arrays(0, 100, 0.004, 10, np.random.default_rng(0)))
    writer.finalize("complete", stats={f"escaped_particles_{i:05d}": i for i in range(5000)})  # ~200 KB of JSON
    proc = subprocess.Popen(
        [*tallow_cmd, "info", str(tmp_path / "cache"), "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    try:
        assert proc.stdout.readline() == b"{\n"
        proc.stdout.close()
        err = proc.stderr.read().decode()
        status = proc.wait(timeout=60)
    finally:
        proc.kill()
    assert status == 1, err
    assert "Traceback" not in err and "BrokenPipe" not in err, err
