"""The cache format's version: recorded in the manifest and in every frame's metadata; a cache of a
newer format refused naming both versions (exit 2 through info, render, export, run --resume, with
nothing written); an older one read where this reader still reads it, else refused with the
command that makes it again."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from pipeline.cache import (
    CORE_ATTRIBUTES,
    OLDEST_READABLE,
    SCHEMA_VERSION,
    CacheReader,
    CacheVersionError,
    CacheWriter,
    FrameVersionMismatch,
    Manifest,
    frame_filename,
    schema,
)
from pipeline.cache.schema import META_KEY
from pipeline.cli import main
from pipeline.shot import load_shot

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"


def _cache(folder: Path, shot_hash: str = "a" * 64, frames=(1001, 1003)) -> Path:
    m = Manifest("tiny_drop", shot_hash, "test", 60.0, frames[0], frames[1], CORE_ATTRIBUTES, {}, [])
    writer = CacheWriter(folder, m)
    for f in range(frames[0], frames[1] + 1):
        arrays = {a.name: np.zeros((4, *a.shape), dtype=a.dtype) for a in CORE_ATTRIBUTES}
        arrays["id"] = np.arange(4, dtype=np.int64)
        writer.write_frame(f, arrays, {"time": (f - frames[0]) / 60.0})
    writer.finalize("complete")
    return folder


def _set_manifest_version(folder: Path, version) -> None:
    path = folder / "manifest.json"
    d = json.loads(path.read_text())
    if version is None:
        del d["schema_version"]
    else:
        d["schema_version"] = version
    path.write_text(json.dumps(d))


def _set_frame_version(path: Path, version) -> None:
    with np.load(path) as npz:
        arrays = {k: npz[k] for k in npz.files}
    meta = json.loads(arrays[META_KEY].tobytes().decode())
    meta["schema_version"] = version
    arrays[META_KEY] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez(path, **arrays)


def test_the_manifest_and_every_frame_record_the_format_version(tmp_path):
    folder = _cache(tmp_path / "cache")
    assert json.loads((folder / "manifest.json").read_text())["schema_version"] == SCHEMA_VERSION
    reader = CacheReader(folder)
    assert reader.manifest.schema_version == SCHEMA_VERSION
    for f in reader.frames():
        with reader.frame(f) as fr:
            assert fr.meta["schema_version"] == SCHEMA_VERSION


def test_a_newer_cache_is_refused_naming_both_versions(tmp_path, capsys):
    folder = _cache(tmp_path / "cache")
    newer = SCHEMA_VERSION + 1
    _set_manifest_version(folder, newer)
    with pytest.raises(CacheVersionError) as info:
        CacheReader(folder)
    text = str(info.value)
    assert text.startswith(f"{folder / 'manifest.json'}: cache format version {newer} is newer than this tallow ")
    assert f"version {SCHEMA_VERSION}" in text.split("reads", 1)[1] and info.value.newer
    assert main(["info", str(folder)]) == 2
    err = capsys.readouterr().err
    assert f"cache format version {newer}" in err and "Traceback" not in err


@pytest.mark.parametrize("command", [["render"], ["export", "--stages", "usd"], ["run", "--resume"]])
def test_render_export_and_resume_refuse_a_newer_cache_writing_nothing(tmp_path, capsys, command):
    out = tmp_path / "run"
    _cache(out / "cache", load_shot(TINY).hash)
    _set_manifest_version(out / "cache", SCHEMA_VERSION + 1)
    before = sorted(out.rglob("*"))
    name, *rest = command
    extra = ["--set", "render.enabled=true"] if name == "render" else []
    assert main([name, str(TINY), "--out", str(out), "--frames", "1001:1003", *rest, *extra]) == 2
    err = capsys.readouterr().err
    assert f"cache format version {SCHEMA_VERSION + 1} is newer" in err, err
    assert sorted(out.rglob("*")) == before  # no log, no output folder


def test_an_older_format_this_reader_still_reads_is_read(tmp_path, monkeypatch):
    """As if this code wrote format 2 and still read 1: a version-1 cache reads as it is."""
    folder = _cache(tmp_path / "cache")
    monkeypatch.setattr(schema, "SCHEMA_VERSION", SCHEMA_VERSION + 1)
    reader = CacheReader(folder)
    assert reader.manifest.schema_version == SCHEMA_VERSION
    assert reader.scan().valid == [1001, 1002, 1003]


@pytest.mark.parametrize("version", ["too_old", None, "1", True])
def test_an_older_or_unversioned_cache_is_refused_with_the_command_that_makes_it_again(
    tmp_path, monkeypatch, capsys, version
):
    root = tmp_path / "run"
    folder = _cache(root / "cache")
    if version == "too_old":
        monkeypatch.setattr(schema, "SCHEMA_VERSION", SCHEMA_VERSION + 1)
        monkeypatch.setattr(schema, "OLDEST_READABLE", OLDEST_READABLE + 1)
        expected = f"cache format version {SCHEMA_VERSION} is older than this tallow reads"
    else:
        _set_manifest_version(folder, version)
        expected = f"no cache format version (schema_version {version!r})"
    with pytest.raises(CacheVersionError) as info:
        CacheReader(folder)
    assert expected in str(info.value) and not info.value.newer
    assert str(info.value).endswith(
        f"make it again with this tallow: tallow run tiny_drop.toml --out {root} --overwrite"
    )
    assert main(["info", str(folder)]) == 2
    assert expected in capsys.readouterr().err


def test_a_frame_of_a_newer_format_is_a_damaged_frame_naming_both_versions(tmp_path, capsys):
    folder = _cache(tmp_path / "cache")
    _set_frame_version(folder / frame_filename(1002), SCHEMA_VERSION + 1)
    reader = CacheReader(folder)
    problem = reader.check(1002)
    assert isinstance(problem, FrameVersionMismatch), problem
    assert f"cache format version {SCHEMA_VERSION + 1} is newer" in problem.problem
    assert f"(the manifest's is {SCHEMA_VERSION})" in problem.problem
    assert reader.scan().last_valid == 1001
    with pytest.raises(FrameVersionMismatch):
        reader.require([1001, 1002, 1003])
    shutil.rmtree(folder)
