"""Shared fixtures: small synthetic caches, the USD validators, and a pyopenvdb reader subprocess."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pipeline.cache import CacheReader
from render.export.synthetic import write_synthetic_cache

HERE = Path(__file__).resolve().parent
VDB_PYTHON = "/usr/bin/python3"
FRAMES = (1001, 1004)


@pytest.fixture(scope="session")
def cache(tmp_path_factory):
    """(reader, arrays per frame): 3 objects (blob, plate collider, drip), a count that changes every frame."""
    folder = tmp_path_factory.mktemp("cache")
    arrays = write_synthetic_cache(folder, particles=600, frames=FRAMES, boundary=150)
    counts = [len(a["id"]) for a in arrays.values()]
    assert len(set(counts)) == len(counts), "the fixture must change the particle count every frame"
    return CacheReader(folder), arrays


def fluid(arrays: dict, object_index: int | None = None) -> dict:
    keep = arrays["phase"] != 2
    if object_index is not None:
        keep &= arrays["object"] == object_index
    return {k: v[keep] for k, v in arrays.items()}


def validation_errors(stage) -> list[str]:
    """Run every registered USD validator; return the errors and warnings as text."""
    from pxr import UsdValidation

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    assert len(validators) >= 20, f"only {len(validators)} validators registered"
    found = UsdValidation.ValidationContext(validators).Validate(stage)
    return [
        f"{e.GetType().displayName} {e.GetName()}: {e.GetMessage()}"
        for e in found
        if e.GetType() in (UsdValidation.ValidationErrorType.Error, UsdValidation.ValidationErrorType.Warn)
    ]


def has_pyopenvdb(python: str = VDB_PYTHON) -> bool:
    try:
        return subprocess.run([python, "-c", "import pyopenvdb"], capture_output=True).returncode == 0
    except OSError:
        return False


needs_pyopenvdb = pytest.mark.skipif(
    not has_pyopenvdb(), reason=f"{VDB_PYTHON} lacks pyopenvdb: apt-get install python3-openvdb (make system does)"
)


def read_vdb(paths: list[Path]) -> list[dict]:
    """Read .vdb files back with OpenVDB itself (in its own interpreter): grids, classes, sums."""
    proc = subprocess.run(
        [VDB_PYTHON, str(HERE / "vdb_read.py"), *map(str, paths)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def assert_close_arrays(got, want, **kw):
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), **kw)


SHOT_TOML = """
[shot]
name = "synthetic"
frames = [1001, 1004]
fps = 24

[domain]
min = [-0.2, 0.0, -0.2]
max = [0.2, 0.3, 0.2]

[[objects]]
name = "blob"
material = "paraffin"
shape = { type = "sphere", center = [-0.03, 0.12, -0.03], radius = 0.02 }
spacing = 0.004

[[objects]]
name = "drip"
material = "paraffin"
shape = { type = "sphere", center = [0.065, 0.125, 0.005], radius = 0.005 }
spacing = 0.004

[[colliders]]
name = "plate"
shape = { type = "box", min = [-0.1, 0.0, -0.1], max = [0.1, 0.012, 0.1], rotate_deg = [0.0, 0.0, -30.0] }

[[colliders]]
name = "post-1"
shape = { type = "cylinder", center = [0.1, 0.05, 0.0], radius = 0.01, height = 0.1, axis = "x" }

[[colliders]]
name = "ball"
shape = { type = "sphere", center = [0.0, 0.2, 0.1], radius = 0.03 }

[render]
enabled = false

[export.vdb]
voxel_size = 0.004
"""


@pytest.fixture(scope="session")
def small_candle_cache(tmp_path_factory):
    """The cache of the small real candle (scene_shot.py), simulated once for the stage tests."""
    from .scene_shot import small_candle_toml, tallow

    folder = tmp_path_factory.mktemp("small_candle_sim")
    shot = folder / "candle.toml"
    shot.write_text(small_candle_toml())
    proc = tallow("run", shot, "--out", folder / "run", "--stages", "simulate")
    assert proc.returncode == 0, proc.stderr[-2000:]
    return folder / "run" / "cache"


@pytest.fixture
def shot_file(tmp_path):
    """A shot whose objects and colliders match the synthetic cache's names."""
    path = tmp_path / "synthetic.toml"
    path.write_text(SHOT_TOML)
    return path
