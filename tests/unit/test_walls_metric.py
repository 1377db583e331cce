"""`tallow bench walls`' metric (pipeline/bench/walls.py) on a cache written frame by frame: a drip
that runs down a solid's side keeps contact, one that free-falls beside it loses it."""

import numpy as np
import pytest

from pipeline.bench.walls import side_contact
from pipeline.cache import CORE_ATTRIBUTES, PHASES, CacheWriter, Manifest

SPACING = 0.0025
FLOOR = 0.0125


def frame(side_y: float, far_y: float, side_phase: int, collider: bool = False) -> dict[str, np.ndarray]:
    """A solid column (x ≤ 0, up to y = 0.06) with one drip on its side and one 6 spacings off it;
    with `collider`, a collider column (boundary particles) 7 spacings out, beside the second drip."""
    g = np.arange(0.0, 0.06 + 1e-9, SPACING)
    column = np.stack([np.full_like(g, -SPACING / 2), g, np.zeros_like(g)], axis=1)
    post = column + [7 * SPACING + SPACING / 2, 0.0, 0.0] if collider else np.zeros((0, 3))
    drips = np.array([[SPACING, side_y, 0.0], [6 * SPACING, far_y, 0.0]])
    position = np.concatenate([column, post, drips])
    n = len(position)
    phase = np.full(n, PHASES["solid"])
    phase[len(column) : len(column) + len(post)] = PHASES["boundary"]
    phase[-2:] = [side_phase, PHASES["liquid"]]
    mass = np.full(n, 1e-5)
    mass[-2:] = [3e-5, 1e-5]  # the side drip carries 3/4 of the leavers' mass
    return {
        "id": np.arange(n, dtype=np.int64),
        "position": position.astype(np.float32),
        "velocity": np.zeros((n, 3), np.float32),
        "mass": mass.astype(np.float32),
        "radius": np.full(n, SPACING / 2, np.float32),
        "h": np.full(n, 2 * SPACING, np.float32),
        "density": np.full(n, 900.0, np.float32),
        "temperature": np.full(n, 330.0, np.float32),
        "phase": phase.astype(np.uint8),
        "split_level": np.zeros(n, np.uint8),
        "object": np.zeros(n, np.int16),
    }


HEIGHTS = [0.062, 0.05, 0.035, 0.02, 0.01]  # the first above the rim (0.06 − 2 spacings)


def write_cache(tmp_path, sets: bool, collider: bool = False):
    heights = HEIGHTS
    manifest = Manifest(
        shot_name="walls",
        shot_hash="0" * 64,
        code_version="test",
        fps=24.0,
        frame_start=1,
        frame_end=len(heights),
        attributes=CORE_ATTRIBUTES,
        solver={"scheme": "test"},
        objects=[{"name": "candle", "kind": "object", "material": "paraffin"}],
    )
    writer = CacheWriter(tmp_path / "cache", manifest, overwrite=True)
    for k, y in enumerate(heights):
        side_phase = PHASES["solid"] if sets and k == 3 else PHASES["liquid"]  # sets on the side at 0.02
        writer.write_frame(k + 1, frame(y, y, side_phase, collider), meta={"time": k / 24.0})
    writer.finalize("complete")
    return tmp_path / "cache"


@pytest.mark.parametrize("sets", [False, True])
def test_the_side_drip_keeps_contact_and_the_falling_one_loses_it(tmp_path, sets):
    figures = side_contact(write_cache(tmp_path, sets), FLOOR)
    assert figures["leavers"] == 2
    assert figures["kept_share"] == pytest.approx(0.75, rel=1e-6)
    last = figures["rows"][-1]
    assert (last["kept"], last["lost"], last["running"]) == (1, 1, 0)


def test_a_drip_beside_a_collider_keeps_contact(tmp_path):
    """Contact counts collider particles as well as solid ones (a wick, a wall, a plate)."""
    figures = side_contact(write_cache(tmp_path, sets=False, collider=True), FLOOR)
    assert figures["leavers"] == 2
    assert figures["kept_share"] == pytest.approx(1.0)
    last = figures["rows"][-1]
    assert (last["kept"], last["lost"]) == (2, 0)
