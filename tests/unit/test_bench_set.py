"""`tallow bench ... --set`: the benchmarks that run shots apply it to every run they make (a variant
without a term leaves out the changes inside that term's table), check it before anything runs, and
the others refuse it instead of ignoring it."""

from pathlib import Path

import pytest

from pipeline.bench.shot_copy import overrides_without
from pipeline.cli import main
from pipeline.shot.overrides import parse_override

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"


@pytest.mark.parametrize("bench", ["thread", "control", "walls"])
def test_a_bad_set_is_refused_before_anything_runs(bench, tmp_path, capsys):
    out = tmp_path / "bench"
    code = main(["bench", bench, "--set", "solver.no_such_key=1", "--arch", "cpu", "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert "no_such_key" in err and ".toml" in err
    assert not out.exists()


@pytest.mark.parametrize("bench", ["render", "loops", "accuracy"])
def test_a_bench_that_runs_no_shot_refuses_set(bench, tmp_path, capsys):
    out = tmp_path / "bench"
    assert main(["bench", bench, "--set", "solver.cfl=0.3", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"bench {bench}" in err and "--set solver.cfl=0.3" in err and "shots" in err
    assert not out.exists()


def test_a_copy_without_a_term_keeps_only_the_changes_outside_its_table():
    given = [parse_override(t) for t in ("terms.splitting.children=3", "terms.xsph.epsilon=0.2", "solver.cfl=0.3")]
    kept = overrides_without(given, ("splitting",))
    assert [ov.text for ov in kept] == ["terms.xsph.epsilon=0.2", "solver.cfl=0.3"]


def test_each_run_takes_the_set(tmp_path):
    """bench thread's run of a shot (the tiny drop: no splitting) ends where --set says."""
    from pipeline.bench.thread import run_variant
    from solver import runtime

    runtime.init("cpu")
    short = run_variant(TINY, tmp_path / "run", "as given", "cpu", [parse_override("shot.frames=[1001, 1002]")])
    assert [r["frame"] for r in short["rows"]] == [1001, 1002]
