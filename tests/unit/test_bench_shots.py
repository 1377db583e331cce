"""`tallow bench shots`: one row per shot from a real run (its own process), with the limits that
bound its substeps, and the table, JSON and plot written."""

import json
from pathlib import Path

from pipeline.bench.shots import _limits
from pipeline.cli import main

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"


def test_limit_counts_are_summed_from_the_progress_details():
    details = ["substeps 7 (heating 6, cfl 1)", "substeps 3 (cfl 3)", "substeps 2 (dt_max 2)", "substeps 1"]
    assert _limits(details) == {"heating": 6, "cfl": 4, "dt_max": 2}
    assert list(_limits(details)) == ["heating", "cfl", "dt_max"]  # most binding first


def test_bench_shots_runs_each_shot_and_writes_its_row(tmp_path, capsys):
    shot = tmp_path / "tiny.toml"
    shot.write_text(TINY.read_text().replace("[render]\nenabled = false", "[render]\nresolution = [160, 90]"))
    assert main(["bench", "shots", str(shot), "--frames", "2", "--out", str(tmp_path / "bench")]) == 0
    report = json.loads((tmp_path / "bench" / "shots" / "shots.json").read_text())
    [row] = report["rows"]
    assert row["shot"] == "tiny_drop" and row["frames"] == 2 and row["particles"] > 0
    assert row["substeps_per_frame"] > 0 and sum(row["bound_by"].values()) == row["substeps_per_frame"] * 2
    assert row["simulate_s_per_frame"] > 0 and row["render_s_per_frame"] > 0 and row["peak_memory_mb"] > 0
    assert row["resolution"] == [160, 90]
    # one substep launches at least its scheme's passes (build, forces, integration) and reads back
    # at least the neighbour lists' overflow flag; per-kernel counts sum to no more than the total
    assert row["launches_per_substep"] >= 3 and row["host_syncs_per_substep"] >= 1
    assert sum(row["top_launches"].values()) <= row["launches_per_substep"] + 1e-9
    assert sum(row["host_syncs_by_kind"].values()) > 0
    assert 0 < sum(row["top_kernel_ms"].values()) <= row["kernel_ms_per_substep"] + 1e-9
    assert (tmp_path / "bench" / "shots" / "shots.png").stat().st_size > 0
    out = capsys.readouterr().out
    assert "tiny_drop" in out and "seed Table 2" in out
