import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHOTS = ROOT / "shots"
# one Taichi offline cache per xdist worker: two processes writing one cache can corrupt it
_worker = os.environ.get("PYTEST_XDIST_WORKER", "")
os.environ.setdefault("TALLOW_CACHE_DIR", str(ROOT / ".tallow-cache" / _worker if _worker else ROOT / ".tallow-cache"))


@pytest.fixture(scope="module", autouse=True)
def _fresh_taichi_program():
    """Each test module starts on a fresh Taichi program (solver.runtime.reset): the simulations of
    earlier modules would otherwise fill the program's field trees (at most 512, ~8 per simulation)."""
    if "solver.runtime" in sys.modules:
        from solver import runtime

        runtime.reset()
        runtime.init("cpu")


@pytest.fixture
def tallow_cmd():
    """The installed console script, run as a subprocess (real exit status, real argv)."""
    exe = Path(sys.executable).with_name("tallow")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "pipeline.cli"]


CUBE_SHOT = """
[shot]
name = "cube"
{shot_keys}
[domain]
min = [0.0, 0.0, 0.0]
max = [0.02, 0.02, 0.02]
walls = "none"
[[objects]]
name = "cube"
material = "paraffin"
shape = {{ type = "box", min = [0.004, 0.004, 0.004], max = [0.016, 0.016, 0.016] }}
spacing = 0.002
temperature_c = {temperature_c}
phase = "{phase}"
[solver]
gravity = [0.0, 0.0, 0.0]
dt_max = 0.05
[solver.wcsph]
sound_speed = {sound_speed}
"""


@pytest.fixture
def cube_shot(tmp_path):
    """A 6x6x6 paraffin cube without walls or gravity, plus `extra` TOML (terms, sources)."""
    from pipeline.shot import load_shot

    def make(
        extra: str = "",
        temperature_c: float = 40.0,
        phase: str = "solid",
        sound_speed: float = 1.0e-6,
        shot_keys: str = "",
    ):
        path = tmp_path / "cube.toml"
        path.write_text(
            CUBE_SHOT.format(temperature_c=temperature_c, phase=phase, sound_speed=sound_speed, shot_keys=shot_keys)
            + extra
        )
        return load_shot(path)

    return make


# Modules that run for minutes go to the workers first (xdist hands out whole modules in collection
# order): the short ones then fill in at the end instead of one worker idling behind a long module.
_LONG_FIRST = (
    "tests/validation/test_stability.py",
    "tests/validation/test_flow_control.py",
    "tests/validation/test_flow.py",
    "tests/validation/test_walls.py",
    "tests/validation/",
    "tests/unit/test_simulate.py",
    "tests/unit/test_splitting.py",
    "tests/batch/",
    "tests/export/",
)


def pytest_collection_modifyitems(session, config, items):
    def rank(item):
        path = Path(str(item.fspath)).relative_to(ROOT).as_posix()
        return next((k for k, prefix in enumerate(_LONG_FIRST) if path.startswith(prefix)), len(_LONG_FIRST))

    items.sort(key=rank)  # stable: each module keeps its own order
