"""`tallow batch` on a real LocalCluster with 2 worker processes: a wedge run end to end (simulate,
render in frame chunks, USD) gives the same files as `tallow run` of each member one by one; a
re-run skips it all; a member that fails does not stop the others; Ctrl-C stops the batch cleanly.

The cache frames are compared array by array and their metadata key by key, not byte by byte: an
.npz is a zip whose members carry the time they were written. The manifests are compared minus
the two figures that time the run (`stats.loop_wall_s`, `stats.particle_steps_per_s`). PNGs (the
frames, the run's contact sheet) and the USD layer are compared byte by byte.
"""

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parents[2]
TIMED = ("loop_wall_s", "particle_steps_per_s")  # stats that time the run: differ by design

pytestmark = pytest.mark.slow


@pytest.fixture
def shot(tmp_path):
    """tests/shots/tiny_drop.toml cut to 4 frames, with a small render and the USD export on."""
    text = (ROOT / "tests" / "shots" / "tiny_drop.toml").read_text()
    text = text.replace("frames = [1001, 1006]", "frames = [1001, 1004]")
    text = text.replace("[render]\nenabled = false", "[render]\nresolution = [96, 64]")
    text = text.replace("[export.usd]\nenabled = false", "[export.usd]\nenabled = true")
    path = tmp_path / "tiny.toml"
    path.write_text(text)
    return path


def tallow(cmd, *args, timeout=240):
    return subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, timeout=timeout)


def outputs(root: Path) -> list[Path]:
    """What a run leaves besides its logs (and the batch's done records, which live under logs/)."""
    return sorted(p.relative_to(root) for p in root.rglob("*") if p.is_file() and "logs" not in p.parts)


def assert_same_run(batch: Path, single: Path) -> None:
    files = outputs(single)
    assert files == outputs(batch)
    kinds = {p.suffix for p in files}
    assert {".npz", ".json", ".png", ".usdc"} <= kinds, kinds
    for rel in files:
        a, b = batch / rel, single / rel
        if rel.suffix == ".npz":
            with np.load(a) as x, np.load(b) as y:
                assert x.files == y.files, rel
                for name in x.files:
                    assert x[name].dtype == y[name].dtype and np.array_equal(x[name], y[name]), (rel, name)
        elif rel.name == "manifest.json":
            x, y = json.loads(a.read_text()), json.loads(b.read_text())
            for m in (x, y):
                for key in TIMED:
                    m["stats"].pop(key)
            assert x == y
        else:
            assert a.read_bytes() == b.read_bytes(), rel


def test_wedge_on_two_workers_equals_runs_one_by_one_and_a_rerun_skips_it(tallow_cmd, shot, tmp_path):
    values = ("0.2", "0.4")
    out = tmp_path / "batch"
    proc = tallow(
        tallow_cmd, "batch", shot, "--wedge", f"terms.xsph.epsilon={','.join(values)}", "--workers", 2, "--chunk", 2,
        "--out", out, "--json",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)  # stdout is the summary alone
    assert "local cluster, 2 worker process(es)" in proc.stderr
    rows = {r["member"]: r for r in summary["members"]}
    names = [f"tiny_drop/terms.xsph.epsilon={v}" for v in values]
    assert sorted(rows) == names
    assert all(rows[n]["status"] == "done" and rows[n]["frames"] == "4/4" for n in names)
    # render ran in chunks of 2 frames, each its own task with its own log
    logs = sorted(p.name for p in (out / "tiny_drop" / "terms.xsph.epsilon=0.2" / "logs").glob("batch.render.*.log"))
    assert [name.split(".")[2] for name in logs] == ["1001-1002", "1003-1004"]

    for v in values:
        single = tmp_path / "single" / v
        run = tallow(tallow_cmd, "run", shot, "--set", f"terms.xsph.epsilon={v}", "--out", single)
        assert run.returncode == 0, run.stderr
        assert_same_run(out / "tiny_drop" / f"terms.xsph.epsilon={v}", single)
    # the wedge changed something: the members' last frames differ
    a, b = (np.load(out / "tiny_drop" / n.split("/")[1] / "cache" / "particles.1004.npz")["position"] for n in names)
    assert not np.array_equal(a, b)

    [sheet] = summary["wedge_sheets"]
    assert Path(sheet) == out / "tiny_drop" / "tiny_drop.wedge.1004.png"
    with Image.open(sheet) as im:
        assert im.size[0] == 2 * 320  # one thumbnail per member, side by side

    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and "logs" not in p.parts}
    again = tallow(tallow_cmd, "batch", shot, "--wedge", f"terms.xsph.epsilon={','.join(values)}", "--workers", 2,
                   "--chunk", 2, "--out", out, "--json")  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert [r["status"] for r in json.loads(again.stdout)["members"]] == ["skipped", "skipped"]
    after = {p: p.stat().st_mtime_ns for p in before if not p.name.endswith(".wedge.1004.png")}
    assert after == {p: t for p, t in before.items() if p in after}  # nothing but the wedge sheet rewritten


def test_a_failing_member_does_not_stop_the_others(tallow_cmd, shot, tmp_path):
    """Three values of solver.max_speed: 100 runs; 0.01 passes validation and stops at run time
    (the blob falls faster than that); -1 is refused by validation and writes nothing."""
    out = tmp_path / "batch"
    proc = tallow(tallow_cmd, "batch", shot, "--wedge", "solver.max_speed=100,0.01,-1", "--workers", 2, "--out", out)
    assert proc.returncode == 1, proc.stderr  # a run-time failure
    table = proc.stdout
    lines = {line.split()[0]: line.split() for line in table.splitlines()[1:4]}
    assert lines["tiny_drop/solver.max_speed=100"][1:2] == ["done"]
    assert lines["tiny_drop/solver.max_speed=100"][3] == "4/4"
    assert lines["tiny_drop/solver.max_speed=0.01"][1:2] == ["failed"]
    assert lines["tiny_drop/solver.max_speed=-1"][1:3] == ["bad", "input"]
    assert "exceeds solver.max_speed = 0.01" in table and "not run: render 1001-1004 (simulate failed)" in table
    assert "solver.max_speed (--set solver.max_speed=-1)" in table
    # the failure's log is named, and its last lines are on stderr
    failed = out / "tiny_drop" / "solver.max_speed=0.01"
    [log] = failed.glob("logs/batch.simulate.*.log")
    assert f"log: {log}" in proc.stderr and "RunFailure" in proc.stderr and "RunFailure" in log.read_text()
    assert not (out / "tiny_drop" / "solver.max_speed=-1").exists()
    done = out / "tiny_drop" / "solver.max_speed=100"
    assert len(list((done / "render").glob("tiny_drop.100?.png"))) == 4 and (done / "usd" / "tiny_drop.usdc").is_file()
    assert not any(p.name == ".lock" for p in out.rglob(".lock"))


def test_ctrl_c_cancels_the_running_tasks_and_a_rerun_resumes(tallow_cmd, shot, tmp_path):
    out = tmp_path / "batch"
    argv = [*tallow_cmd, "batch", str(shot), "--set", "shot.frames=[1001, 1030]", "--workers", "2", "--out", str(out)]
    argv += ["--wedge", "terms.xsph.epsilon=0.2,0.4"]
    # a shell's background job ignores SIGINT; give the batch the default handler a terminal gives it
    proc = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    cache = out / "tiny_drop" / "terms.xsph.epsilon=0.2" / "cache"
    deadline = time.monotonic() + 120
    while not (cache / "particles.1002.npz").exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    workers = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True, text=True).stdout.split()
    assert len(workers) >= 2  # the two worker processes (and multiprocessing's resource tracker)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "interrupted: cancelling" in stderr
    assert stdout.count("cancelled") >= 2
    assert not list(out.rglob(".lock"))  # the run folders' locks given back
    deadline = time.monotonic() + 10
    while any(_alive(int(pid)) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not [pid for pid in workers if _alive(int(pid))]  # the cluster's processes are gone
    # the frames written before Ctrl-C are a valid cache: the same batch again resumes from them
    frames = sorted(cache.glob("particles.*.npz"))
    assert frames and frames[-1].name < "particles.1030.npz"
    again = tallow(argv[: len(tallow_cmd)], *argv[len(tallow_cmd) :], "--json")
    assert again.returncode == 0, again.stderr
    rows = json.loads(again.stdout)["members"]
    assert [(r["status"], r["frames"]) for r in rows] == [("done", "30/30")] * 2
    [log, _] = sorted(cache.parent.glob("logs/batch.simulate.*.log"), key=lambda p: p.stat().st_mtime, reverse=True)
    assert "resuming from frame" in log.read_text()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().rsplit(")", 1)[-1].split()[0] != "Z"


def test_a_scheduler_address_runs_the_same_tasks_on_that_cluster(tallow_cmd, shot, tmp_path):
    """--scheduler: the batch is a client of a cluster it did not start (here one on loopback, one
    worker process), which it leaves running."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        out = tmp_path / "batch"
        proc = tallow(tallow_cmd, "batch", shot, "--scheduler", cluster.scheduler_address, "--out", out, "--json")
        assert proc.returncode == 0, proc.stderr
        assert f"scheduler {cluster.scheduler_address}, 1 worker(s)" in proc.stderr
        [row] = json.loads(proc.stdout)["members"]
        assert (row["member"], row["status"], row["frames"]) == ("tiny_drop", "done", "4/4")
        assert len(list((out / "tiny_drop" / "render").glob("tiny_drop.100?.png"))) == 4
        with Client(cluster) as client:
            assert len(client.nthreads()) == 1  # the cluster outlives the batch
