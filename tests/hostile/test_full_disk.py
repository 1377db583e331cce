"""A full or read-only disk: a write that fails stops the command with exit status 1 and one line
naming the file and the free space, no traceback; every frame before it stays valid, the manifest
says where the run stopped, and `--resume` once there is room gives the cache an uninterrupted run
gives, bit for bit. Render and USD outputs the same: no half-written file left as if complete.

The full disk is a real one where this process may mount a small tmpfs (root); the other faults
(read-only, no permission, a quota) are injected as the OSError the writer's rename would raise,
the real writer running around it.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from pipeline.cache import CacheReader, CacheWriter, Manifest, WriteFailed, frame_filename
from pipeline.cache.schema import CORE_ATTRIBUTES
from pipeline.cli import main

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"
FRAMES = (1001, 1004)
RANGE = f"{FRAMES[0]}:{FRAMES[1]}"


def _run(out: Path, *extra: str) -> int:
    return main(
        ["run", str(TINY), "--out", str(out), "--frames", RANGE, "--arch", "cpu", "--stages", "simulate", *extra]
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted run's folder."""
    out = tmp_path_factory.mktemp("reference") / "run"
    assert _run(out) == 0
    return out


def _assert_same_cache(cache: Path, reference: Path) -> None:
    """Every frame of the reference run, bitwise (every array, the metadata too)."""
    frames = CacheReader(reference).frames()
    assert CacheReader(cache).frames() == frames
    for f in frames:
        with np.load(cache / frame_filename(f)) as a, np.load(reference / frame_filename(f)) as b:
            assert a.files == b.files, f
            for name in a.files:
                assert a[name].dtype == b[name].dtype and np.array_equal(a[name], b[name]), (f, name)


def _assert_stopped_at(cache: Path, frame: int) -> None:
    """Frames before `frame` valid, none damaged, no temp file, the manifest naming where it stopped."""
    scan = CacheReader(cache).scan()
    assert scan.valid == list(range(FRAMES[0], frame)) and not scan.damaged, scan
    assert not [p.name for p in cache.iterdir() if p.name.endswith(".tmp")]
    manifest = json.loads((cache / "manifest.json").read_text())
    assert manifest["status"] == "failed"
    assert manifest["stats"]["stopped"] == {"frame": frame, "last_frame_written": frame - 1}


def _one_line(err: str) -> str:
    assert "Traceback" not in err, err
    [line] = [x for x in err.splitlines() if x.startswith("tallow: run failed: ")]
    return line


# ---------------------------------------------------------------- a real full disk (tmpfs)
@pytest.fixture
def small_disk(tmp_path, reference):
    """A tmpfs that holds two and a half of the reference's frames (needs root; skipped otherwise)."""
    frame_bytes = (reference / "cache" / frame_filename(FRAMES[0])).stat().st_size
    mnt = tmp_path / "disk"
    mnt.mkdir()
    size = f"{int(2.5 * frame_bytes) // 1024}k"
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.decode().strip()}); the injected faults below run")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_a_full_disk_stops_the_run_and_resume_finishes_it_bitwise(small_disk, reference, capsys):
    out = small_disk / "run"
    assert _run(out) == 1
    line = _one_line(capsys.readouterr().err)
    failed = out / "cache" / frame_filename(1003)
    assert f"frame 1003: {failed}: could not write it: No space left on device [ENOSPC]; " in line, line
    assert " free of " in line and "--resume" in line, line
    _assert_stopped_at(out / "cache", 1003)
    assert not failed.exists()

    subprocess.run(["mount", "-o", "remount,size=8m", str(small_disk)], check=True)  # space freed
    assert _run(out, "--resume") == 0
    _assert_same_cache(out / "cache", reference / "cache")
    status = json.loads((reference / "cache" / "manifest.json").read_text())["status"]
    assert json.loads((out / "cache" / "manifest.json").read_text())["status"] == status == "partial"


# ---------------------------------------------------------------- injected faults
def _failing_replace(monkeypatch, names: set[str], code: int) -> list[str]:
    """os.replace raises OSError(code) for a target whose name is in `names`; the names it failed."""
    real, failed = os.replace, []

    def replace(src, dst, *args, **kwargs):
        if Path(dst).name in names:
            failed.append(Path(dst).name)
            raise OSError(code, os.strerror(code))
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "replace", replace)
    return failed


@pytest.mark.parametrize("code", [errno.EROFS, errno.EACCES, errno.EDQUOT], ids=errno.errorcode.get)
def test_a_failed_frame_write_stops_the_run_and_resume_finishes_it_bitwise(
    tmp_path, reference, capsys, monkeypatch, code
):
    out = tmp_path / "run"
    failed = _failing_replace(monkeypatch, {frame_filename(1003)}, code)
    assert _run(out) == 1
    assert failed == [frame_filename(1003)]
    line = _one_line(capsys.readouterr().err)
    assert f"{out / 'cache' / frame_filename(1003)}: could not write it: " in line, line
    assert f"[{errno.errorcode[code]}]" in line and " free of " in line, line
    _assert_stopped_at(out / "cache", 1003)

    monkeypatch.undo()  # the disk is writable again
    assert _run(out, "--resume") == 0
    _assert_same_cache(out / "cache", reference / "cache")


def test_a_manifest_that_cannot_be_written_is_named(tmp_path, capsys, monkeypatch):
    """A resumed run whose first write, the manifest's, fails: the message names the manifest, the
    old manifest and frames stay as they were."""
    out = tmp_path / "run"
    assert _run(out, "--frames", "1001:1002") == 0
    before = (out / "cache" / "manifest.json").read_bytes()
    _failing_replace(monkeypatch, {"manifest.json"}, errno.ENOSPC)
    assert _run(out, "--resume") == 1
    line = _one_line(capsys.readouterr().err)
    manifest = out / "cache" / "manifest.json"
    assert f"{manifest}: could not write it: No space left on device [ENOSPC]; " in line, line
    assert line.endswith(f" on {out / 'cache'}"), line  # the free space of the cache's file system
    assert manifest.read_bytes() == before
    assert CacheReader(out / "cache").scan().valid == [1001, 1002]


def test_the_manifest_failing_after_a_frame_failed_is_said(tmp_path, capsys, monkeypatch):
    """The frame fails first; the manifest's update after it fails too: the message says both."""
    out = tmp_path / "run"
    real, state = os.replace, {"frame_failed": False}

    def replace(src, dst, *args, **kwargs):
        name = Path(dst).name
        if name == frame_filename(1003) or (name == "manifest.json" and state["frame_failed"]):
            state["frame_failed"] = True
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(src, dst, *args, **kwargs)

    monkeypatch.setattr(os, "replace", replace)
    assert _run(out) == 1
    line = _one_line(capsys.readouterr().err)
    assert line.startswith(f"tallow: run failed: frame 1003: {out / 'cache' / frame_filename(1003)}: ")
    assert "frames up to 1002 are in the cache; the manifest could not be updated either" in line, line
    assert json.loads((out / "cache" / "manifest.json").read_text())["status"] == "running"
    assert CacheReader(out / "cache").scan().valid == [1001, 1002]


# ---------------------------------------------------------------- the writer alone
def _manifest() -> Manifest:
    return Manifest("t", "h" * 64, "0", 24.0, 1, 3, CORE_ATTRIBUTES, {}, [])


def _arrays(n: int = 3) -> dict:
    out = {}
    for a in CORE_ATTRIBUTES:
        out[a.name] = np.arange(n, dtype=a.dtype) if a.name == "id" else np.zeros((n, *a.shape), dtype=a.dtype)
    return out


@pytest.mark.parametrize("where", ["mkstemp", "fsync", "replace"])
def test_a_failing_write_keeps_the_old_frame_and_leaves_no_temp_file(tmp_path, monkeypatch, where):
    writer = CacheWriter(tmp_path, _manifest())
    path = writer.write_frame(1, _arrays())
    old = path.read_bytes()

    def fail(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    target = {"mkstemp": ("tempfile.mkstemp"), "fsync": "os.fsync", "replace": "os.replace"}[where]
    monkeypatch.setattr(target, fail)
    with pytest.raises(WriteFailed) as info:
        writer.write_frame(1, _arrays(5))
    monkeypatch.undo()
    assert str(info.value).startswith(f"{path}: could not write it: No space left on device [ENOSPC]; ")
    assert " free of " in str(info.value) and info.value.errno == errno.ENOSPC
    assert isinstance(info.value, OSError)  # callers that catch OSError still do
    assert path.read_bytes() == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["manifest.json", path.name]


# ---------------------------------------------------------------- render and USD
RENDER = ["--set", "render.enabled=true", "--set", "render.resolution=[64, 36]"]


def test_a_render_frame_that_cannot_be_written_is_not_left_half_written(tmp_path, reference, capsys, monkeypatch):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    _failing_replace(monkeypatch, {"tiny_drop.1003.png"}, errno.ENOSPC)
    assert main(["render", str(TINY), "--out", str(out), "--frames", RANGE, *RENDER]) == 1
    line = _one_line(capsys.readouterr().err)
    assert f"{out / 'render' / 'tiny_drop.1003.png'}: could not write it: No space left on device" in line, line
    names = sorted(p.name for p in (out / "render").iterdir())
    assert names == ["tiny_drop.1001.png", "tiny_drop.1002.png"], names  # no 1003, no temp file


def test_a_usd_file_that_cannot_be_written_is_not_left_half_written(tmp_path, reference, capsys, monkeypatch):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    usd = ["export", str(TINY), "--out", str(out), "--frames", RANGE, "--stages", "usd"]
    usd += ["--set", "export.usd.enabled=true"]
    assert main(usd) == 0
    entry = out / "usd" / "tiny_drop.usdc"
    assert entry.is_file()
    _failing_replace(monkeypatch, {entry.name}, errno.EROFS)
    assert main(usd) == 1
    line = _one_line(capsys.readouterr().err)
    assert f"{entry}: could not write it: Read-only file system [EROFS]; " in line, line
    # an export clears the previous one first (a stale entry never names missing clips): nothing is left
    assert not entry.exists()
    assert not [p for p in (out / "usd").rglob("*") if ".tmp" in p.name]


def test_an_exr_that_cannot_be_written_leaves_nothing(tmp_path, monkeypatch):
    from render.output import write_exr

    aovs = {
        "beauty": np.zeros((4, 6, 3), np.float32),
        "alpha": np.ones((4, 6), np.float32),
        "depth": np.zeros((4, 6), np.float32),
        "thickness": np.zeros((4, 6), np.float32),
        "normal": np.zeros((4, 6, 3), np.float32),
    }
    path = tmp_path / "shot.1001.exr"
    _failing_replace(monkeypatch, {path.name}, errno.ENOSPC)
    with pytest.raises(WriteFailed) as info:
        write_exr(path, aovs)
    assert str(info.value).startswith(f"{path}: could not write it: No space left on device [ENOSPC]; ")
    assert list(tmp_path.iterdir()) == []


class _FullDiskVdb:
    """Stands in for pyopenvdb: its write() leaves part of the file, then fails as a full disk does."""

    @staticmethod
    def write(path, grids, metadata):
        Path(path).write_bytes(b"half a vdb")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_the_vdb_writer_leaves_no_half_written_file(tmp_path):
    from render.export.vdb_writer import write_job

    out = tmp_path / "shot.1001.vdb"
    with pytest.raises(OSError):
        write_job(_FullDiskVdb, np, {"out": str(out), "voxel_size": 0.01, "grids": []})
    assert list(tmp_path.iterdir()) == []  # neither the file nor its temp


def test_a_failed_vdb_frame_names_the_free_space(tmp_path):
    from pipeline.errors import RunFailure
    from render.export.vdb_volume import _collect

    class Writer:
        scratch = tmp_path / ".tallow-vdb-scratch"

        @staticmethod
        def reply():
            return {"ok": False, "error": "OSError: [Errno 28] No space left on device"}

    with pytest.raises(RunFailure) as info:
        _collect(Writer, 1003)
    text = str(info.value)
    assert text.startswith("frame 1003: the VDB writer failed: OSError: [Errno 28] No space left on device; ")
    assert " free of " in text and text.endswith(f" on {tmp_path}") and "\n" not in text
