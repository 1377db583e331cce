"""The thread benchmark's metric (pipeline/bench/thread.py) on synthetic point sets, its cache rows,
the shot copy without [terms.splitting], and shots/thread.toml. Fast: no simulation runs here."""

from pathlib import Path

import numpy as np
import pytest

from pipeline.bench.thread import (
    BOUNDARY,
    LIQUID,
    SPLIT_TERM,
    cache_rows,
    chain_length,
    compare,
    has_splitting,
    liquid_components,
    without_splitting,
)
from pipeline.cache import CORE_ATTRIBUTES, CacheWriter, Manifest
from pipeline.cache.schema import PHASES
from pipeline.cli import build_parser, main
from pipeline.shot import load_shot

ROOT = Path(__file__).resolve().parents[2]
THREAD = ROOT / "shots" / "thread.toml"
DOWN = (0.0, -9.81, 0.0)
SPACING = 0.002
H = 2.0 * SPACING  # the solver's default support: two spacings
SOLID = PHASES["solid"]


def column(n: int, top: float = 0.1, x: float = 0.0, step: float = SPACING) -> np.ndarray:
    """n points straight down from (x, top, 0), `step` apart."""
    return np.array([[x, top - k * step, 0.0] for k in range(n)])


def liquid(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return points, np.full(len(points), H), np.full(len(points), LIQUID, dtype=np.uint8)


def test_a_straight_chain_measures_its_length():
    n = 12
    assert chain_length(*liquid(column(n)), DOWN) == pytest.approx((n - 1) * SPACING)


def test_the_chain_is_measured_along_gravity():
    n = 12
    flat = column(n)[:, [1, 0, 2]]  # the same chain lying along x
    assert chain_length(*liquid(flat), DOWN) == pytest.approx(0.0)
    assert chain_length(*liquid(flat), (-9.81, 0.0, 0.0)) == pytest.approx((n - 1) * SPACING)


def test_a_gap_wider_than_h_breaks_the_chain_into_its_longer_piece():
    upper, lower = column(5), column(9, top=0.1 - 4 * SPACING - 1.5 * H)  # 1.5 h between the pieces
    x, h, phase = liquid(np.concatenate([upper, lower]))
    assert liquid_components(x, h, phase)[1] == 2
    assert chain_length(x, h, phase, DOWN) == pytest.approx(8 * SPACING)


def test_particles_join_within_the_larger_support():
    """A split particle (small h) still joins a neighbour whose support reaches it."""
    x = column(2, step=1.5 * SPACING)
    h = np.array([SPACING, H])  # 1.5 spacings apart: outside the first's support, inside the second's
    phase = np.full(2, LIQUID, dtype=np.uint8)
    assert liquid_components(x, h, phase)[1] == 1
    assert chain_length(x, h, phase, DOWN) == pytest.approx(1.5 * SPACING)
    assert liquid_components(x, np.full(2, SPACING), phase)[1] == 2


def test_a_blob_and_a_separate_drop():
    g = np.arange(6) * SPACING
    blob = np.stack(np.meshgrid(g, g + 0.1, g, indexing="ij"), axis=-1).reshape(-1, 3)  # 5 spacings tall
    drop = column(3, top=0.05)  # well below the blob, 2 spacings tall
    x, h, phase = liquid(np.concatenate([blob, drop]))
    assert liquid_components(x, h, phase)[1] == 2
    assert chain_length(x, h, phase, DOWN) == pytest.approx(5 * SPACING)
    long_drop = column(10, top=0.05)  # now the drop is the longer piece
    assert chain_length(*liquid(np.concatenate([blob, long_drop])), DOWN) == pytest.approx(9 * SPACING)


def test_solids_and_boundary_are_ignored():
    upper, lower = column(4), column(6, top=0.1 - 3 * SPACING - 2 * H)
    bridge = column(8, top=0.1 - 3 * SPACING, x=0.5 * SPACING)  # boundary particles across the gap
    solid = column(40, x=0.2)  # a long solid column far off
    x = np.concatenate([upper, lower, bridge, solid])
    phase = np.concatenate(
        [np.full(len(upper) + len(lower), LIQUID), np.full(len(bridge), BOUNDARY), np.full(len(solid), SOLID)]
    ).astype(np.uint8)
    h = np.full(len(x), H)
    assert liquid_components(x, h, phase)[1] == 2
    assert chain_length(x, h, phase, DOWN) == pytest.approx(5 * SPACING)


def test_no_liquid_and_no_gravity():
    x, h, _ = liquid(column(4))
    assert chain_length(x, h, np.full(4, SOLID, dtype=np.uint8), DOWN) == 0.0
    with pytest.raises(ValueError, match="gravity"):
        chain_length(*liquid(column(4)), (0.0, 0.0, 0.0))


def _frame(position: np.ndarray, phase: np.ndarray, split_level: np.ndarray) -> dict:
    n = len(position)
    zeros = np.zeros(n, np.float32)
    return {
        "id": np.arange(n, dtype=np.int64),
        "position": position.astype(np.float32),
        "velocity": np.zeros((n, 3), np.float32),
        "mass": zeros + 1e-6,
        "radius": zeros + SPACING / 2,
        "h": zeros + H,
        "density": zeros + 900.0,
        "temperature": zeros + 350.0,
        "phase": phase.astype(np.uint8),
        "split_level": split_level.astype(np.uint8),
        "object": np.zeros(n, np.int16),
    }


def test_cache_rows_per_frame(tmp_path):
    """A whole thread, then the same thread broken (with split particles), above a boundary plate."""
    fps = 24.0
    manifest = Manifest(
        shot_name="thread_rows",
        shot_hash="0" * 64,
        code_version="test",
        fps=fps,
        frame_start=1001,
        frame_end=1002,
        attributes=CORE_ATTRIBUTES,
        solver={"solver": {"gravity": list(DOWN)}},
        objects=[{"name": "drop", "kind": "object", "material": "paraffin"}],
    )
    plate = column(3, top=0.0, x=0.01)
    writer = CacheWriter(tmp_path, manifest)
    whole = column(20)
    broken = np.concatenate([column(8), column(8, top=0.1 - 12 * SPACING)])
    for frame, thread, level in ((1001, whole, 0), (1002, broken, 2)):
        position = np.concatenate([thread, plate])
        phase = np.concatenate([np.full(len(thread), LIQUID), np.full(len(plate), BOUNDARY)])
        levels = np.concatenate([np.full(len(thread), level), np.zeros(len(plate))])
        writer.write_frame(frame, _frame(position, phase, levels), meta={"time": (frame - 1001) / fps})
    writer.finalize("complete")
    rows = cache_rows(tmp_path)
    assert [r["frame"] for r in rows] == [1001, 1002]
    assert rows[0]["time"] == 0.0 and rows[1]["time"] == pytest.approx(1 / fps)
    assert [r["dynamic"] for r in rows] == [20, 16]
    assert [r["liquid"] for r in rows] == [20, 16]
    assert [r["components"] for r in rows] == [1, 2]
    assert [r["chain_length"] for r in rows] == pytest.approx([19 * SPACING, 7 * SPACING])
    assert [r["max_split_level"] for r in rows] == [0, 2]


def test_the_copy_without_splitting_is_the_same_shot(tmp_path):
    """[terms.splitting] removed, nothing else: the copy loads to the shot without the table."""
    text = THREAD.read_text()
    table = f"[terms.{SPLIT_TERM}]\n"
    assert table in text and has_splitting(THREAD)
    copy = without_splitting(THREAD, tmp_path)
    assert not has_splitting(copy)
    by_hand = tmp_path / "by_hand.toml"
    by_hand.write_text(text.replace(table, ""))
    loaded, expected = load_shot(copy), load_shot(by_hand)
    assert loaded.spec == expected.spec and loaded.spec.terms.splitting is None


def test_the_copy_keeps_mesh_paths_working(tmp_path):
    import trimesh

    src = tmp_path / "src"
    src.mkdir()
    trimesh.creation.box(extents=(0.02, 0.01, 0.02)).export(src / "ledge.obj")
    text = THREAD.read_text().replace(
        'shape = { type = "box", min = [-0.04, 0.135, -0.025], max = [0.0, 0.15, 0.025] }',
        'shape = { type = "mesh", path = "ledge.obj", translate = [-0.01, 0.14, 0.0] }',
    )
    assert "ledge.obj" in text
    (src / "thread.toml").write_text(text)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    copy = without_splitting(src / "thread.toml", elsewhere)
    assert load_shot(copy).assets == load_shot(src / "thread.toml").assets


def test_thread_shot_loads_and_checks(capsys):
    shot = load_shot(THREAD)
    assert shot.spec.terms.enabled() == ["ghost", "viscosity", "xsph", "splitting"]
    assert main(["check", str(THREAD)]) == 0
    assert "ok" in capsys.readouterr().out


def test_bench_thread_is_a_bench_choice():
    args = build_parser().parse_args(["bench", "thread", "--shot", str(THREAD)])
    assert args.what == "thread" and args.shot == THREAD
    assert build_parser().parse_args(["bench", "thread"]).shot is None


def test_compare_ratios_and_costs():
    def variant(chains, wall, particles):
        rows = [
            {"frame": 1001 + k, "time": k / 24.0, "chain_length": c, "components": 1, "dynamic": particles}
            for k, c in enumerate(chains)
        ]
        return {"rows": rows, "loop_wall_s": wall, "steady_wall_s": wall / 2, "particles_end": particles}

    split = variant([0.02, 0.06, 0.12], 30.0, 3000)
    base = variant([0.02, 0.03, 0.0], 10.0, 2000)
    out = compare(split, base, at=1 / 24.0)
    assert [r["ratio"] for r in out["ratios"]] == pytest.approx([1.0, 2.0, None])  # no chain: no ratio
    assert out["compare_frame"] == 1002 and out["chain_ratio_at_compare"] == pytest.approx(2.0)
    assert out["loop_wall_ratio"] == out["steady_wall_ratio"] == pytest.approx(3.0)
    assert out["particle_ratio_end"] == pytest.approx(1.5)
