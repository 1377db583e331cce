"""The cache contract: round trip of every dtype/shape, atomic frames, no unpickling, hash guard."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from pipeline.cache import CORE_ATTRIBUTES, Attribute, CacheError, CacheReader, CacheWriter, Manifest, frame_filename


def manifest(hash_="a" * 64, attributes=CORE_ATTRIBUTES, frames=(1001, 1005)):
    return Manifest(
        shot_name="t",
        shot_hash=hash_,
        code_version="test",
        fps=24.0,
        frame_start=frames[0],
        frame_end=frames[1],
        attributes=tuple(attributes),
        solver={"scheme": "wcsph"},
        objects=[{"name": "blob", "kind": "object", "material": "paraffin"}],
    )


def sample(n, rng, attributes=CORE_ATTRIBUTES):
    out = {}
    for a in attributes:
        dt = np.dtype(a.dtype)
        shape = (n, *a.shape)
        if dt.kind == "f":
            out[a.name] = rng.standard_normal(shape).astype(dt)
        else:
            info = np.iinfo(dt)
            out[a.name] = rng.integers(info.min, info.max, size=shape, dtype=dt, endpoint=True)
    return out


def test_round_trip_every_attribute(tmp_path):
    rng = np.random.default_rng(1)
    extra = (
        Attribute("stress", "float32", (3, 3), "Pa", "a matrix attribute"),
        Attribute("energy", "float64", (), "J", "double precision"),
        Attribute("flags", "uint32", (), "1", "bit flags"),
    )
    attrs = CORE_ATTRIBUTES + extra
    w = CacheWriter(tmp_path, manifest(attributes=attrs))
    frames = {}
    for f, n in ((1001, 17), (1002, 0), (1003, 123)):  # count changes between frames, and zero
        frames[f] = sample(n, rng, attrs)
        w.write_frame(f, frames[f], meta={"time": (f - 1001) / 24})
    w.finalize("complete", {"removed_mass": 0.0})
    r = CacheReader(tmp_path)
    assert r.manifest.status == "complete"
    assert r.frames() == [1001, 1002, 1003]
    assert r.last_complete_frame() == 1003
    for f, arrays in frames.items():
        with r.frame(f) as fr:
            assert fr.meta["time"] == pytest.approx((f - 1001) / 24) and fr.meta["frame"] == f
            for a in attrs:
                got = fr[a.name]
                assert got.dtype == np.dtype(a.dtype)
                np.testing.assert_array_equal(got, arrays[a.name])


def test_lazy_subset(tmp_path):
    w = CacheWriter(tmp_path, manifest())
    w.write_frame(1001, sample(5, np.random.default_rng(0)))
    r = CacheReader(tmp_path)
    sub = r.read(1001, ["position", "id"])
    assert set(sub) == {"position", "id"} and sub["position"].shape == (5, 3)


def test_contract_violations_refused(tmp_path):
    w = CacheWriter(tmp_path, manifest())
    arrays = sample(4, np.random.default_rng(0))
    bad = dict(arrays, position=arrays["position"].astype(np.float64))
    with pytest.raises(CacheError, match="dtype|position"):
        w.write_frame(1001, bad)
    with pytest.raises(CacheError, match="differ"):
        w.write_frame(1001, {k: v for k, v in arrays.items() if k != "mass"})
    with pytest.raises(CacheError, match="outside"):
        w.write_frame(999, arrays)
    assert CacheReader(tmp_path).frames() == []


def test_object_array_refused(tmp_path):
    w = CacheWriter(tmp_path, manifest())
    w.write_frame(1001, sample(3, np.random.default_rng(0)))
    # hand-craft a frame whose `mass` is an object array (needs pickle to read)
    path = tmp_path / frame_filename(1002)
    arrays = sample(3, np.random.default_rng(1))
    arrays["mass"] = np.array([1, "x", None], dtype=object)
    np.savez(path, **arrays)
    r = CacheReader(tmp_path)
    with pytest.raises(CacheError, match="refused"):
        r.frame(1002)  # validated on opening (from the .npy header: nothing is unpickled)
    with r.frame(1002, validate=False) as fr:
        with pytest.raises(CacheError, match="refused"):
            fr["mass"]


WRITER_SCRIPT = textwrap.dedent("""
    import sys, numpy as np
    from pipeline.cache import CORE_ATTRIBUTES, CacheWriter, Manifest
    m = Manifest(shot_name="t", shot_hash="a" * 64, code_version="test", fps=24.0, frame_start=1001,
                 frame_end=1005, attributes=CORE_ATTRIBUTES, solver={}, objects=[])
    w = CacheWriter(sys.argv[1], m)
    n = 4_000_000
    arrays = {a.name: np.zeros((n, *a.shape), dtype=a.dtype) for a in CORE_ATTRIBUTES}
    w.write_frame(1001, {k: v[:10] for k, v in arrays.items()})
    print("ready", flush=True)
    w.write_frame(1002, arrays)   # large: killed while writing
    print("finished", flush=True)
""")


def test_killed_mid_write_leaves_no_partial_frame(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", WRITER_SCRIPT, str(tmp_path)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    deadline = time.time() + 30
    while time.time() < deadline and not any(p.name.endswith(".tmp") for p in tmp_path.iterdir()):
        time.sleep(0.005)
    assert any(p.name.endswith(".tmp") for p in tmp_path.iterdir()), "the writer never started frame 1002"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    r = CacheReader(tmp_path)
    assert r.frames() == [1001]
    assert r.last_complete_frame() == 1001
    assert r.read(1001)["id"].shape == (10,)
    # a new run of the same shot clears the debris
    CacheWriter(tmp_path, manifest())
    assert not any(p.name.endswith(".tmp") for p in tmp_path.iterdir())


def test_refuses_other_shot_hash(tmp_path):
    w = CacheWriter(tmp_path, manifest("a" * 64))
    w.write_frame(1001, sample(3, np.random.default_rng(0)))
    with pytest.raises(CacheError, match="another shot"):
        CacheWriter(tmp_path, manifest("b" * 64))
    assert CacheReader(tmp_path).frames() == [1001]  # nothing touched
    CacheWriter(tmp_path, manifest("b" * 64), overwrite=True)
    assert CacheReader(tmp_path).frames() == []


def test_resume_keeps_frames_and_gaps_stop_last_complete(tmp_path):
    w = CacheWriter(tmp_path, manifest())
    rng = np.random.default_rng(0)
    for f in (1001, 1002, 1004):
        w.write_frame(f, sample(3, rng))
    assert CacheReader(tmp_path).last_complete_frame() == 1002
    w2 = CacheWriter(tmp_path, manifest(), resume=True)
    assert CacheReader(tmp_path).frames() == [1001, 1002, 1004]
    w2.drop_frames_after(1002)
    assert CacheReader(tmp_path).frames() == [1001, 1002]
    with pytest.raises(CacheError, match="nothing to resume"):
        CacheWriter(tmp_path / "empty", manifest(), resume=True)


def test_truncated_frame_is_an_error_not_a_crash(tmp_path):
    w = CacheWriter(tmp_path, manifest())
    path = w.write_frame(1001, sample(3, np.random.default_rng(0)))
    path.write_bytes(path.read_bytes()[:50])
    with pytest.raises(CacheError):
        CacheReader(tmp_path).frame(1001)
