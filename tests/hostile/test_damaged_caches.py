"""Damaged and foreign caches, and run folders shared by accident: a clear error naming the file and
frame (exit status 2, nothing written), never a traceback, a silent skip or a wrong picture.

Small synthetic caches written by the real CacheWriter (render/export/synthetic.py), then damaged
by hand; one resume test runs the tiny shot."""

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from pipeline.cache import (
    AttributeMismatch,
    CacheReader,
    MisplacedFrame,
    MissingFrame,
    NonFiniteFrame,
    UnreadableFrame,
    frame_filename,
)
from pipeline.cli import main
from render.export.synthetic import write_synthetic_cache

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"
FRAMES = (1001, 1005)
VDB_PYTHON = "/usr/bin/python3"

SHOT = """
[shot]
name = "synthetic"
frames = [1001, 1005]
fps = 24

[domain]
min = [-0.2, 0.0, -0.2]
max = [0.2, 0.3, 0.2]

[[objects]]
name = "blob"
material = "paraffin"
shape = { type = "sphere", center = [-0.03, 0.12, -0.03], radius = 0.02 }
spacing = 0.004

[[objects]]
name = "drip"
material = "paraffin"
shape = { type = "sphere", center = [0.065, 0.125, 0.005], radius = 0.005 }
spacing = 0.004

[[colliders]]
name = "plate"
shape = { type = "box", min = [-0.1, 0.0, -0.1], max = [0.1, 0.012, 0.1] }

[render]
resolution = [64, 48]

[export.vdb]
voxel_size = 0.004
"""


def has_pyopenvdb() -> bool:
    try:
        return subprocess.run([VDB_PYTHON, "-c", "import pyopenvdb"], capture_output=True).returncode == 0
    except OSError:
        return False


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pristine") / "cache"
    write_synthetic_cache(folder, particles=200, frames=FRAMES, boundary=30)
    return folder


@pytest.fixture
def run(pristine, tmp_path):
    """A run folder holding a copy of the pristine cache, and a shot file that matches it."""
    shutil.copytree(pristine, tmp_path / "run" / "cache")
    (tmp_path / "synthetic.toml").write_text(SHOT)
    return tmp_path / "run"


def shot_file(run: Path) -> Path:
    return run.parent / "synthetic.toml"


def cache_frame(run: Path, frame: int) -> Path:
    return run / "cache" / frame_filename(frame)


def rewrite_frame(run: Path, frame: int, change) -> None:
    """Rewrite a frame by hand (as a foreign tool would): its arrays and meta, changed by `change`."""
    reader = CacheReader(run / "cache")
    with reader.frame(frame) as f:
        arrays, meta = f.arrays(), dict(f.meta)
    change(arrays, meta)
    arrays["__meta__"] = np.frombuffer(json.dumps(meta).encode(), np.uint8)
    np.savez(cache_frame(run, frame), **arrays)


def truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def tallow(*args) -> int:
    return main([str(a) for a in args])


def export(run: Path, stages="usd") -> int:
    return tallow("export", shot_file(run), "--out", run, "--stages", stages)


def render(run: Path) -> int:
    return tallow("render", shot_file(run), "--out", run)


def info(cache: Path, capsys) -> dict:
    assert tallow("info", cache, "--json") == 0
    return json.loads(capsys.readouterr().out)


def refused(code: int, capsys, *needles) -> str:
    """Exit status 2, a one-line error naming every needle, no traceback."""
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, f"{needle!r} not in {err!r}"
    return err


def nothing_written(run: Path) -> None:
    for folder in ("render", "usd", "vdb"):
        assert not (run / folder).exists(), f"{folder}/ written for bad input"


# ---------------------------------------------------------------- damaged frames
def test_truncated_middle_frame(run, capsys):
    truncate(cache_frame(run, 1003))
    reader = CacheReader(run / "cache")
    with pytest.raises(UnreadableFrame, match="particles.1003.npz: frame 1003: not a readable"):
        reader.frame(1003)
    assert reader.last_complete_frame() == 1002  # what --resume starts from
    got = info(run / "cache", capsys)
    assert got["last_valid_frame"] == 1002 and list(got["damaged_frames"]) == ["1003"]
    assert "not a readable .npz" in got["damaged_frames"]["1003"]
    refused(export(run), capsys, "particles.1003.npz", "frame 1003")
    nothing_written(run)


@pytest.mark.parametrize("legacy", [False, True], ids=["frame-number", "legacy-time-only"])
def test_swapped_frame_file(run, capsys, legacy):
    """Frame 1002's file copied over 1004's: the frame number (or, in a cache written before the
    writer recorded it, the time) in its own metadata gives it away."""
    if legacy:  # a cache of the older writer: no frame number or shot hash in the meta
        for f in range(FRAMES[0], FRAMES[1] + 1):
            rewrite_frame(run, f, lambda a, m: [m.pop("frame"), m.pop("shot_hash")])
        assert CacheReader(run / "cache").last_complete_frame() == 1005  # old caches stay readable
    shutil.copyfile(cache_frame(run, 1002), cache_frame(run, 1004))
    with pytest.raises(MisplacedFrame, match="frame 1004") as exc:
        CacheReader(run / "cache").frame(1004)
    assert "1002" in str(exc.value)
    refused(render(run), capsys, "particles.1004.npz", "frame 1004", "1002")
    refused(export(run), capsys, "particles.1004.npz", "frame 1004", "1002")
    nothing_written(run)


def test_nan_position(run, capsys):
    def poison(arrays, meta):
        arrays["position"][7, 1] = np.nan

    rewrite_frame(run, 1003, poison)
    with pytest.raises(NonFiniteFrame, match="frame 1003: 1 non-finite position"):
        CacheReader(run / "cache").frame(1003)
    refused(render(run), capsys, "particles.1003.npz", "non-finite position")
    refused(export(run, "usd,vdb"), capsys, "particles.1003.npz", "non-finite position")
    nothing_written(run)


def test_missing_attribute(run, capsys):
    rewrite_frame(run, 1003, lambda arrays, meta: arrays.pop("temperature"))
    reader = CacheReader(run / "cache")
    with pytest.raises(AttributeMismatch, match=r"frame 1003: lacks attribute\(s\) \['temperature'\]"):
        reader.read(1003, ["temperature"])
    with reader.frame(1003, validate=False) as f:  # even unvalidated: a CacheError, not a KeyError
        with pytest.raises(AttributeMismatch, match="'temperature' is missing"):
            f["temperature"]
    refused(render(run), capsys, "particles.1003.npz", "temperature")
    refused(export(run), capsys, "particles.1003.npz", "temperature")
    assert info(run / "cache", capsys)["last_valid_frame"] == 1002
    nothing_written(run)


def test_wrong_dtype_and_shape(run):
    rewrite_frame(run, 1002, lambda arrays, meta: arrays.update(mass=arrays["mass"].astype(np.float64)))
    rewrite_frame(run, 1004, lambda arrays, meta: arrays.update(h=arrays["h"][:-1]))
    reader = CacheReader(run / "cache")
    with pytest.raises(AttributeMismatch, match="'mass': dtype float64, the manifest says float32"):
        reader.frame(1002)
    with pytest.raises(AttributeMismatch, match=r"'h': shape \(\d+,\), expected \(\d+,\)"):
        reader.frame(1004)
    scan = reader.scan()
    assert scan.valid == [1001, 1003, 1005] and sorted(scan.damaged) == [1002, 1004] and scan.last_valid == 1001


def test_missing_frame_render_and_export_agree(run, capsys):
    cache_frame(run, 1003).unlink()
    with pytest.raises(MissingFrame):
        CacheReader(run / "cache").frame(1003)
    refused(render(run), capsys, "particles.1003.npz", "frame 1003", "not in the cache")
    refused(export(run), capsys, "particles.1003.npz", "frame 1003", "not in the cache")
    nothing_written(run)
    assert info(run / "cache", capsys)["missing_frames"] == [1003]
    # a range that avoids the gap still exports
    assert tallow("export", shot_file(run), "--out", run, "--stages", "usd", "--frames", "1004:1005") == 0


# ---------------------------------------------------------------- resume past a damaged last frame
def simulate(out: Path, *extra) -> int:
    return tallow("run", TINY, "--out", out, "--stages", "simulate", "--arch", "cpu", *extra)


@pytest.mark.slow
def test_truncated_last_frame_resume_falls_back(tmp_path, capsys, caplog):
    """A run killed while the disk filled (say) leaves a truncated last frame: --resume restarts from
    the frame before it, rewrites the damaged one and ends where an uninterrupted run ends."""
    full, part = tmp_path / "full", tmp_path / "part"
    assert simulate(full) == 0
    shutil.copytree(full / "cache", part / "cache")
    truncate(part / "cache" / "particles.1006.npz")
    capsys.readouterr()
    got = info(part / "cache", capsys)
    assert got["last_valid_frame"] == 1005 and list(got["damaged_frames"]) == ["1006"]
    with caplog.at_level("WARNING", logger="tallow"):
        assert simulate(part, "--resume") == 0
    assert "particles.1006.npz: frame 1006" in caplog.text and "resuming from frame 1005" in caplog.text
    a, b = CacheReader(full / "cache"), CacheReader(part / "cache")
    assert b.scan().valid == list(range(1001, 1007)) and b.manifest.status == "complete"
    for f in range(1001, 1007):
        fa, fb = a.read(f), b.read(f)
        assert fa.keys() == fb.keys()
        for k in fa:
            np.testing.assert_array_equal(fa[k], fb[k], err_msg=f"frame {f} attribute {k}")


# ---------------------------------------------------------------- the run folder's lock
HOLDER = textwrap.dedent("""
    import sys
    from pathlib import Path
    from pipeline.stages import RunDirs, lock_run
    lock_run(RunDirs(Path(sys.argv[1])))
    print("locked", flush=True)
    sys.stdin.read()  # hold it until the test closes stdin
""")


def child_env() -> dict:
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))


def test_concurrent_run_is_locked_out(run, capsys):
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLDER, str(run)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=child_env(),
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        err = refused(export(run), capsys, str(run / ".lock"), f"pid {holder.pid}", "locked by another tallow run")
        assert "\n" not in err.strip()
        refused(render(run), capsys, str(run / ".lock"))
        nothing_written(run)
        assert not (run / "logs").exists()  # refused before its log was opened
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
    assert not (run / ".lock").exists()  # the holder gave it back on exit
    assert export(run) == 0
    assert not (run / ".lock").exists()


def test_stale_lock_is_recovered(run, capsys, caplog):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid = int(dead.stdout)  # that process has exited
    import socket

    holder = {"pid": pid, "host": socket.gethostname(), "command": "tallow run killed.toml", "started": "earlier"}
    (run / ".lock").write_text(json.dumps(holder))
    with caplog.at_level("WARNING", logger="tallow"):
        assert export(run) == 0
    assert f"removed a stale lock of pid {pid}" in caplog.text and "no longer running" in caplog.text
    assert (run / "usd" / "synthetic.usdc").is_file()
    assert not (run / ".lock").exists()
    logs = list((run / "logs").glob("*.log"))
    assert len(logs) == 1 and "stale lock" in logs[0].read_text()  # the run's own log says so too


# ---------------------------------------------------------------- VDB scratch of a killed export
KILLED_EXPORT = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    from pipeline.cache import CacheReader
    from pipeline.shot.export import VdbSpec
    from render.export import vdb_volume
    splat = vdb_volume._splat_frame
    def stall(*args, **kw):
        out = splat(*args, **kw)
        print("splatted", flush=True)
        time.sleep(120)  # killed here, its scratch folder on disk
        return out
    vdb_volume._splat_frame = stall
    vdb_volume.export_vdb(CacheReader(sys.argv[1]), Path(sys.argv[2]), VdbSpec(), 0.004)
""")


@pytest.mark.skipif(not has_pyopenvdb(), reason=f"{VDB_PYTHON} lacks pyopenvdb: apt-get install python3-openvdb")
def test_killed_vdb_export_scratch_removed_by_the_next(run):
    from pipeline.shot.export import VdbSpec
    from render.export.scratch import host_tag
    from render.export.vdb_volume import SCRATCH_PREFIX, export_vdb

    out = run / "vdb"
    proc = subprocess.Popen(
        [sys.executable, "-c", KILLED_EXPORT, str(run / "cache"), str(out)],
        stdout=subprocess.PIPE,
        text=True,
        env=child_env(),
    )
    try:
        assert proc.stdout.readline().strip() == "splatted"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    left = [p for p in out.iterdir() if p.name.startswith(SCRATCH_PREFIX)]
    assert len(left) == 1 and f"-{proc.pid}-" in left[0].name, "the killed export left no scratch folder"
    legacy = out / ".tallow-vdb-k3j4h5g6"  # an older export's unnamed scratch
    legacy.mkdir()
    live = out / f"{SCRATCH_PREFIX}{host_tag()}-{os.getppid()}-abc123"  # a running export's: kept
    live.mkdir()
    figures = export_vdb(CacheReader(run / "cache"), out, VdbSpec(), 0.004)
    assert figures["frames"] == 5
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [live.name] + [f"synthetic.{f}.vdb" for f in range(FRAMES[0], FRAMES[1] + 1)]
    )
