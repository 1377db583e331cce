"""`tallow batch` planning without a cluster: wedges -> members and folders, a member's tasks,
the done records that let a re-run skip complete work, and the command's refusals."""

import os
from pathlib import Path

import pytest

from pipeline.batch import records
from pipeline.batch.plan import folder_label, member_tasks, parse_wedge, plan_members
from pipeline.cli import main
from pipeline.shot.overrides import OverrideError, parse_override
from pipeline.stages import DEFAULT_STAGES, STAGES

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"


def test_parse_wedge_splits_values_at_top_level_commas():
    w = parse_wedge("shot.frames=[1001,1002],[1001,1003]")
    assert w.key == "shot.frames" and [v.value for v in w.values] == [[1001, 1002], [1001, 1003]]
    assert [v.text for v in w.values] == ["shot.frames=[1001,1002]", "shot.frames=[1001,1003]"]
    for bad in ("terms.ghost.friction", "terms.ghost.friction=", "terms.ghost.friction=0.1,,0.2"):
        with pytest.raises(OverrideError):
            parse_wedge(bad)


def test_folder_label_names_the_values():
    values = (parse_override("terms.ghost.friction=0.3"), parse_override('solver.kernel="cubic"'))
    assert folder_label(values) == "terms.ghost.friction=0.3+solver.kernel=cubic"
    assert folder_label((parse_override("objects[0].spacing=0.01"),)) == "objects.0.spacing=0.01"
    assert folder_label((parse_override("shot.frames=[1001, 1003]"),)) == "shot.frames=_1001,1003_"


def test_members_are_every_combination_each_validated(tmp_path):
    wedges = [parse_wedge("terms.ghost.friction=0.2,-1"), parse_wedge("terms.xsph.epsilon=0.1,0.3")]
    members = plan_members(
        [TINY], [parse_override("solver.reorder_every=5")], wedges, tmp_path, list(DEFAULT_STAGES), False
    )
    assert len(members) == 4
    good = [m for m in members if m.problem is None]
    bad = [m for m in members if m.problem is not None]
    assert [m.label for m in good] == [
        "terms.ghost.friction=0.2+terms.xsph.epsilon=0.1",
        "terms.ghost.friction=0.2+terms.xsph.epsilon=0.3",
    ]
    assert all("terms.ghost.friction (--set terms.ghost.friction=-1)" in m.problem for m in bad)
    assert all(m.shot.spec.solver.reorder_every == 5 for m in good)  # --set applies to every member
    assert good[0].root == tmp_path / "tiny_drop" / good[0].label
    assert good[0].shot.hash != good[1].shot.hash
    assert good[0].stages == ["simulate"]  # tiny_drop switches render and both exports off
    assert not any(tmp_path.iterdir())  # planning writes nothing


def test_a_member_whose_cache_is_another_shot_version_is_refused_without_overwrite(tmp_path):
    run = tmp_path / "tiny_drop" / "cache"
    run.mkdir(parents=True)
    (run / "manifest.json").write_text('{"shot": {"name": "tiny_drop", "hash": "0123456789abcdef"}}')
    [m] = plan_members([TINY], [], [], tmp_path, list(DEFAULT_STAGES), False)
    assert "holds a run of another shot version" in m.problem and "--overwrite" in m.problem
    [m] = plan_members([TINY], [], [], tmp_path, list(DEFAULT_STAGES), True)
    assert m.problem is None


def test_member_tasks_chunk_render_and_vdb_and_export_usd_and_vtk_once(tmp_path):
    on = [parse_override("render.enabled=true"), parse_override("export.usd.enabled=true")]
    on += [parse_override("export.vdb.enabled=true"), parse_override("shot.frames=[1001, 1010]")]
    [m] = plan_members([TINY], on, [], tmp_path, list(STAGES), False)
    tasks = member_tasks(m, "b", 4, None, False)
    assert [t.name for t in tasks] == [
        "simulate",
        "render 1001-1004",
        "render 1005-1008",
        "render 1009-1010",
        "usd",
        "vdb 1001-1004",
        "vdb 1005-1008",
        "vdb 1009-1010",
        "vtk",  # named in --stages (list(STAGES)): one series over the whole range
        "sheet",
    ]
    assert {t.shot_hash for t in tasks} == {m.shot.hash} and tasks[0].frames == (1001, 1010)


def test_done_record_holds_while_inputs_and_outputs_are_unchanged(tmp_path):
    inp, out = tmp_path / "particles.1001.npz", tmp_path / "a.png"
    inp.write_bytes(b"frame")
    out.write_bytes(b"png")
    rec = records.record_path(tmp_path, "render", (1001, 1001))
    assert not records.is_done(rec, "h", [inp])
    records.write_record(rec, "h", [inp], [out])
    assert records.is_done(rec, "h", [inp])
    assert not records.is_done(rec, "other hash", [inp])
    st = inp.stat()
    os.utime(inp, ns=(st.st_atime_ns, st.st_mtime_ns + 1))  # the frame simulated again
    assert not records.is_done(rec, "h", [inp])
    records.write_record(rec, "h", [inp], [out])
    out.unlink()
    assert not records.is_done(rec, "h", [inp])


def test_batch_with_a_bad_set_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "batch"
    code = main(
        [
            "batch",
            str(TINY),
            "--set",
            "terms.ghost.friction=-1",
            "--wedge",
            "terms.xsph.epsilon=0.1,0.2",
            "--out",
            str(out),
        ]
    )
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("terms.ghost.friction (--set terms.ghost.friction=-1)") == 2  # each member names it
    assert not out.exists()


def test_batch_argument_errors_exit_2(tmp_path, capsys):
    for argv in (["--wedge", "terms.xsph.epsilon"], ["--workers", "0"], ["--set", "nonsense"]):
        with pytest.raises(SystemExit) as info:
            main(["batch", str(TINY), "--out", str(tmp_path / "b"), *argv])
        assert info.value.code == 2
    assert (
        main(["batch", str(TINY), "--scheduler", "tcp://127.0.0.1:1", "--workers", "2", "--out", str(tmp_path / "b")])
        == 2
    )
    assert "--workers" in capsys.readouterr().err and not (tmp_path / "b").exists()
