"""Flow control on the shipped shots (seed figs. 32-34), at reduced resolution: each shot runs with
its control and without it, through the normal shot -> simulate stage -> cache path, and the
figures of `tallow bench control` (pipeline/bench/control.py) are asserted:

- shots/candle_path.toml: the melt's mass-weighted mean distance to the path over the last half of
  the shot is at least 3 times smaller with the path than without;
- shots/butter_shape.toml: at the end at least 90 % of the melt's mass lies inside the heart drawn on
  the plate, against at most 50 % without the contour.
"""

from pathlib import Path

import pytest

from pipeline.bench.control import UNCONTROLLED, measure, without_controls
from pipeline.bench.shot_copy import shot_variant
from pipeline.shot import load_shot
from pipeline.stages import RunDirs, RunOptions, run_stages

pytestmark = pytest.mark.slow

SHOTS = Path(__file__).resolve().parents[2] / "shots"


def reduced(shot: Path, folder: Path, spacing: float) -> Path:
    """The shot at particle `spacing` (its objects), simulation only."""

    def edit(raw: dict) -> None:
        for obj in raw["objects"]:
            obj["spacing"] = spacing
        raw["render"] = {**raw.get("render", {}), "enabled": False}
        raw["export"] = {"usd": {"enabled": False}, "vdb": {"enabled": False}}

    return shot_variant(shot, folder, "reduced", "tests", edit, f"at spacing {spacing} m")


def run_both(shot: Path, tmp_path: Path, spacing: float) -> dict:
    controlled = reduced(shot, tmp_path, spacing)
    uncontrolled = without_controls(controlled, tmp_path)
    caches = []
    for name, path in (("controlled", controlled), (UNCONTROLLED, uncontrolled)):
        loaded = load_shot(path)
        run_stages(
            loaded, RunDirs(tmp_path / name), ["simulate"], RunOptions(frames=loaded.spec.shot.frames, arch="cpu")
        )
        caches.append(RunDirs(tmp_path / name).cache)
    return measure(*caches)


@pytest.fixture(scope="module")
def cpu():
    from solver import runtime

    runtime.init("cpu")


def test_candle_path_keeps_the_melt_on_the_path(cpu, tmp_path):
    figures = run_both(SHOTS / "candle_path.toml", tmp_path, 0.0033)["path"]
    assert figures["controlled_mean_distance_m"] is not None and figures["uncontrolled_mean_distance_m"] is not None
    assert figures["path_ratio"] >= 3.0, figures | {"rows": None}


def test_butter_shape_fills_the_heart(cpu, tmp_path):
    shares = run_both(SHOTS / "butter_shape.toml", tmp_path, 0.003)["shape"]["heart"]
    controlled, uncontrolled = shares["controlled"], shares["uncontrolled"]
    assert controlled["melt_kg"] > 0.3 * uncontrolled["melt_kg"] > 0, shares  # both melted, comparably
    assert controlled["inside_share"] >= 0.9, shares
    assert uncontrolled["inside_share"] <= 0.5, shares
