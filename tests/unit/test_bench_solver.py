"""`tallow bench solver`: `--set` changes tallow's dam-break shots and a bad key stops the run first;
`--peer` runs the peer's case of every DFSPH size, map walls included."""

from pipeline.bench.solver import peer_cases
from pipeline.cli import main


def test_a_bad_set_is_refused_before_any_size_runs(tmp_path, capsys):
    out = tmp_path / "bench"
    code = main(["bench", "solver", "--sizes", "28k-dfsph", "--set", "solver.dfsph.no_such_key=1", "--out", str(out)])
    assert code == 2
    err = capsys.readouterr().err
    assert "dambreak_28k_dfsph.toml" in err and "no_such_key" in err
    assert not out.exists()


def test_the_peer_runs_once_per_dfsph_case_whatever_the_walls():
    # the map sizes were left out before: `--sizes 28k-dfsph-map --peer splishsplash` ran no peer
    assert peer_cases(["28k-dfsph-map"]) == ["28k"]
    assert peer_cases(["28k-dfsph", "28k-dfsph-map", "101k-dfsph-map"]) == ["28k", "101k"]
    assert peer_cases(["28k", "28k-ghost-map", "101k"]) == []


def test_a_peer_without_a_dfsph_size_is_refused(tmp_path, capsys):
    out = tmp_path / "bench"
    code = main(["bench", "solver", "--sizes", "28k-ghost", "--peer", "splishsplash", "--out", str(out)])
    assert code == 2
    assert "--peer splishsplash" in capsys.readouterr().err
    assert not out.exists()
