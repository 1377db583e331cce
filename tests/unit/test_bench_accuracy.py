"""`tallow bench accuracy`: the Pareto front and the convergence order on points whose answer is
known, and the quick set end to end (real runs, each study in its own process): rows per method and
resolution, the report, the JSON and the plots."""

import json
import math

import pytest

from pipeline.cli import main
from pipeline.validation import peer
from pipeline.validation.accuracy import PEER_DFSPH, analyse, loglog_slope, pareto


def test_pareto_keeps_only_the_points_nothing_beats():
    points = [(1.0, 0.5), (2.0, 0.2), (3.0, 0.3), (4.0, 0.1), (4.0, 0.2), (0.5, 0.9)]
    # (3, 0.3) loses to (2, 0.2); (4, 0.2) to (4, 0.1)
    assert pareto(points) == [True, True, False, True, False, True]
    assert pareto([(1.0, 1.0), (1.0, 1.0)]) == [True, True]  # ties dominate nothing


def test_the_order_is_the_slope_of_log_error_against_log_h():
    h = [0.4, 0.2, 0.1, 0.05]
    assert loglog_slope(h, [3.0 * x**2 for x in h]) == pytest.approx(2.0)
    assert loglog_slope(h, [0.0, 0.2**2, 0.0, 0.05**2]) == pytest.approx(2.0)  # exact points left out
    assert math.isnan(loglog_slope(h, [0.0, 0.0, 0.0, 1e-3]))
    rows = [
        {"case": "c", "method": m, "h": x, "error": k * x**p, "wall_s": 1 / x, "within_tolerance": x < 0.1}
        for m, k, p in (("a", 1.0, 1.0), ("b", 0.1, 2.0))
        for x in h
    ]
    info = analyse(rows)["c"]
    assert info["orders"] == pytest.approx({"a": 1.0, "b": 2.0})
    assert info["finest_within_tolerance"] == {"a": True, "b": True}
    # b is cheaper-or-equal and more accurate at every h: a is on the front nowhere
    assert [r["pareto"] for r in rows if r["method"] == "a"] == [False] * 4
    assert all(r["pareto"] for r in rows if r["method"] == "b")


def test_the_quick_report_has_every_point_and_the_figures_add_up(tmp_path, capsys):
    assert main(["bench", "accuracy", "--quick", "--out", str(tmp_path)]) == 0
    out = tmp_path / "accuracy"
    report = json.loads((out / "accuracy.json").read_text())
    rows = report["rows"]
    got = {(r["case"], r["method"]) for r in rows}
    expected = {("gaussian_conduction", "cubic"), ("hydrostatic", "WCSPH"), ("hydrostatic", "DFSPH")}
    if peer.installed():  # the dev install has it: the peer's column, measured in the same run
        expected.add(("hydrostatic", PEER_DFSPH))
    assert got == expected
    for case, method in got:
        mine = [r for r in rows if (r["case"], r["method"]) == (case, method)]
        assert len(mine) >= 3  # at least three resolutions each
        particles = [r["particles"] for r in mine]
        assert particles == sorted(particles) and particles[0] < particles[-1]  # finer means more
        for r in mine:
            assert r["substeps"] > 0 and r["wall_s"] > 0 and r["error"] >= 0
            assert r["particle_steps"] >= r["particles"] * 1  # one simulation: particles × substeps
            assert r["within_tolerance"] == (r["error"] <= r["tolerance"])
            assert r["study_peak_memory_mb"] > 0
    gauss = [r for r in rows if r["case"] == "gaussian_conduction"]
    assert gauss[-1]["error"] < gauss[0]["error"]  # conduction converges
    assert report["cases"]["gaussian_conduction"]["orders"]["cubic"] > 1.0
    assert any(r["pareto"] for r in rows if r["case"] == "hydrostatic")
    scaling = report["scaling"]
    assert len(scaling["points"]) == 3 and scaling["slope"] > 0
    assert all(p["solver_bytes_per_particle"] > 0 and p["substep_s"] > 0 for p in scaling["points"])
    text = (out / "report.md").read_text()
    assert "### gaussian_conduction" in text and "### hydrostatic" in text and "### scaling" in text
    for name in ("gaussian_conduction", "hydrostatic", "scaling"):
        assert (out / f"{name}.png").stat().st_size > 0
    assert report["failed"] == []
    assert "Observed order" in capsys.readouterr().out


def test_an_unknown_case_is_refused_and_nothing_is_written(tmp_path, capsys):
    assert main(["bench", "accuracy", "no_such_case", "--out", str(tmp_path)]) == 2
    assert "no_such_case" in capsys.readouterr().err
    assert not (tmp_path / "accuracy").exists()


@pytest.mark.skipif(not peer.installed(), reason="SPlisHSPlasH (pysplishsplash, in the dev install) is absent")
def test_the_peer_dam_break_is_scored_on_tallows_metric():
    """SPlisHSPlasH's dam break at a coarse spacing: its front history against Martin & Moyce, the
    error the worst of the per-T errors, and its cost its own substeps."""
    got = peer.dambreak(True, "cpu", spacing=0.1)
    per_t = {k: v for k, v in got.details.items() if k.startswith("T=")}
    assert len(per_t) == 4  # Martin & Moyce's points up to T = 3
    assert got.error == pytest.approx(max(abs(v) for v in per_t.values()), abs=1e-4)
    cost = got.details["peer_cost"]
    assert cost["substeps"] > 10 and cost["wall_s"] > 0 and cost["particles"] == got.particles > 100
