"""`tallow bench solver --set`: changes tallow's dam-break shots, and a bad key stops the run first."""

from pipeline.cli import main


def test_a_bad_set_is_refused_before_any_size_runs(tmp_path, capsys):
    out = tmp_path / "bench"
    code = main(["bench", "solver", "--sizes", "28k-dfsph", "--set", "solver.dfsph.no_such_key=1", "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert "dambreak_28k_dfsph.toml" in err and "no_such_key" in err
    assert not out.exists()
