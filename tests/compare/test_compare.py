"""`tallow compare` and `tallow approve` on a small shot run through the real pipeline: a changed
parameter fails from the first frame it affects, an identical re-run passes with zero difference,
bad input exits 2 naming frame and reason and leaves the reference as it was."""

from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from PIL import Image

from pipeline.cache import CacheReader

from .conftest import FRAMES, tallow, tree_digest


def report(folder: Path) -> dict:
    return json.loads((folder / "report.json").read_text())


def statuses(doc: dict) -> dict[int, str]:
    (member,) = doc["members"]
    return {f["frame"]: f["status"] for f in member["frames"]}


def first_affected_frame(a: Path, b: Path) -> int:
    """The first frame whose particles differ between two caches (by id)."""
    ra, rb = CacheReader(a / "cache"), CacheReader(b / "cache")
    for frame in FRAMES:
        fa, fb = ra.read(frame), rb.read(frame)
        ia, ib = np.argsort(fa["id"]), np.argsort(fb["id"])
        if not np.array_equal(fa["id"][ia], fb["id"][ib]) or not np.array_equal(fa["position"][ia], fb["position"][ib]):
            return frame
    raise AssertionError("the caches do not differ")


def test_identical_rerun_passes_with_zero_difference(shot_file, runs, tmp_path):
    """SHOT --against: the shot simulated and rendered again (nothing there yet), then compared."""
    before = tree_digest(runs["reference"])
    rerun = tmp_path / "rerun"
    assert tallow("compare", shot_file, "--against", runs["reference"], "--out", rerun, "--report", tmp_path / "r") == 0
    assert sorted(p.name for p in (rerun / "render").glob("*.exr")) == [f"tiny_drop.{f}.exr" for f in FRAMES]
    doc = report(tmp_path / "r")
    assert doc["status"] == "pass" and doc["exit_status"] == 0
    assert set(statuses(doc)) == set(FRAMES) and set(statuses(doc).values()) == {"pass"}
    for frame in doc["members"][0]["frames"]:
        assert frame["flip"] == 0.0 and frame["images"] == {}
        assert set(frame["aovs"]) == {"png", "exr.RGB", "exr.A", "exr.Z", "exr.N", "exr.thickness"}
        for m in frame["aovs"].values():
            assert m["rmse"] == m["max"] == m["mean"] == m["over"] == 0.0 and m["psnr"] is None  # infinite
    assert tree_digest(runs["reference"]) == before


def test_against_renders_only_the_missing_frames(shot_file, runs, tmp_path):
    """SHOT --against with the cache there: the missing frames are rendered from it, nothing simulated."""
    run = tmp_path / "run"
    shutil.copytree(runs["base"], run)
    cache = tree_digest(run / "cache")
    kept = (run / "render" / "tiny_drop.1002.png").stat().st_mtime_ns
    for frame in (1004, 1005):
        for ext in ("png", "exr"):
            (run / "render" / f"tiny_drop.{frame}.{ext}").unlink()
    assert tallow("compare", shot_file, "--against", runs["reference"], "--out", run, "--report", tmp_path / "r") == 0
    assert (run / "render" / "tiny_drop.1005.exr").is_file() and tree_digest(run / "cache") == cache
    assert (run / "render" / "tiny_drop.1002.png").stat().st_mtime_ns == kept  # before the first missing one
    assert set(statuses(report(tmp_path / "r")).values()) == {"pass"}


def test_light_intensity_fails_from_the_first_frame(runs, tmp_path, capsys):
    """A render parameter affects every frame: every frame fails, from the first."""
    args = ("--report", tmp_path / "r", "--jobs", "2", "--json")
    assert tallow("compare", runs["light"], runs["reference"], *args) == 1
    assert json.loads(capsys.readouterr().out) == report(tmp_path / "r")  # --json: stdout is the report alone
    doc = report(tmp_path / "r")
    assert statuses(doc) == {f: "fail" for f in FRAMES}
    member = doc["members"][0]
    assert member["first_failing_frame"] == FRAMES[0]
    assert member["new_shot_hash"] == member["reference_shot_hash"]  # the light is not in the cache
    for frame in member["frames"]:
        assert frame["flip"] > 0.01 and frame["aovs"]["png"]["over"] > 0.01
        assert frame["aovs"]["exr.Z"]["max"] == 0.0  # the same particles: depth and normals unchanged
        assert frame["aovs"]["exr.N"]["max"] == 0.0
        assert set(frame["images"]) == {"reference", "new", "difference", "flip"}
    suites = ET.parse(tmp_path / "r" / "junit.xml").getroot()
    assert suites.get("tests") == str(len(FRAMES)) and suites.get("failures") == str(len(FRAMES))
    cases = suites.findall("testsuite/testcase")
    assert [c.get("name") for c in cases] == [f"frame {f}" for f in FRAMES]
    assert all(c.find("failure") is not None and "mean FLIP" in c.find("failure").get("message") for c in cases)


def test_command_line_thresholds_override_the_shots(shot_file, runs, tmp_path):
    """The same change within looser thresholds given on the command line: warnings, exit 0."""
    args = ["--report", tmp_path / "r", "--jobs", "1", "--shot", shot_file]
    assert tallow("compare", runs["light"], runs["reference"], *args, "--flip-fail", "0.5", "--over-fail", "0.5") == 0
    doc = report(tmp_path / "r")
    assert set(statuses(doc).values()) == {"warn"} and doc["thresholds"]["over_fail"] == 0.5
    assert tallow("compare", runs["light"], runs["reference"], *args, "--flip-warn", "0.9") == 2  # warn > fail


def test_viscosity_fails_exactly_from_the_first_frame_it_changes(shot_file, runs, tmp_path, capsys):
    """A simulation parameter: frames before the first whose particles moved differently are
    identical (zero difference, pass); that frame and every later one fail (under the shot's own
    [render.regression], which fails any pixel beyond the pixel threshold)."""
    first = first_affected_frame(runs["base"], runs["viscosity"])
    assert FRAMES[0] < first <= FRAMES[-1]
    args = ("--report", tmp_path / "r", "--jobs", "1", "--shot", shot_file)
    assert tallow("compare", runs["viscosity"], runs["reference"], *args) == 1
    doc = report(tmp_path / "r")
    assert statuses(doc) == {f: ("pass" if f < first else "fail") for f in FRAMES}
    for frame in doc["members"][0]["frames"]:
        if frame["frame"] < first:
            assert frame["flip"] == 0.0 and all(m["max"] == 0.0 for m in frame["aovs"].values())
    assert doc["members"][0]["first_failing_frame"] == first
    assert doc["members"][0]["new_shot_hash"] != doc["members"][0]["reference_shot_hash"]
    assert f"fail frame {first}:" in capsys.readouterr().out


def test_report_names_only_images_that_exist(runs, tmp_path):
    assert tallow("compare", runs["light"], runs["reference"], "--report", tmp_path / "r", "--jobs", "1") == 1
    html = (tmp_path / "r" / "index.html").read_text()
    import re

    sources = re.findall(r"<img [^>]*src='([^']+)'", html)
    assert len(sources) == 1 + 4 * len(FRAMES)  # the contact sheet, 4 pictures per failing frame
    for src in sources:
        with Image.open(tmp_path / "r" / src) as im:
            im.load()
    sheet = np.asarray(Image.open(tmp_path / "r" / report(tmp_path / "r")["members"][0]["contact_sheet"]))
    assert (sheet[..., 0] > 200).any()  # failing frames are marked red


# ---------------------------------------------------------------- bad input
def copy_frames(src: Path, dst: Path) -> Path:
    shutil.copytree(src / "render", dst, ignore=shutil.ignore_patterns("*contact_sheet*"))
    return dst


def bad(runs, new: Path, tmp_path, capsys) -> str:
    before = tree_digest(runs["reference"])
    status = tallow("compare", new, runs["reference"], "--report", tmp_path / "report", "--jobs", "1")
    err = capsys.readouterr().err
    assert status == 2, err
    assert tree_digest(runs["reference"]) == before  # compare never touches the reference
    assert not (tmp_path / "report").exists()  # nothing written on bad input
    assert "Traceback" not in err
    return err


def test_missing_frame_exits_2_naming_it(runs, tmp_path, capsys):
    new = copy_frames(runs["base"], tmp_path / "new")
    (new / "tiny_drop.1003.png").unlink()
    err = bad(runs, new, tmp_path, capsys)
    assert "frame 1003" in err and "tiny_drop.1003.png has no .png counterpart" in err


def test_sizes_that_differ_exit_2_naming_the_frame(runs, tmp_path, capsys):
    new = copy_frames(runs["base"], tmp_path / "new")
    with Image.open(new / "tiny_drop.1004.png") as im:
        im.resize((96, 54)).save(new / "tiny_drop.1004.png")
    err = bad(runs, new, tmp_path, capsys)
    assert "frame 1004" in err and "is 96x54, the reference" in err and "is 192x108" in err


def test_frames_of_another_shot_exit_2(runs, tmp_path, capsys):
    new = tmp_path / "new"
    new.mkdir()
    for p in (runs["base"] / "render").glob("tiny_drop.1*"):
        shutil.copy(p, new / p.name.replace("tiny_drop", "candle"))
    err = bad(runs, new, tmp_path, capsys)
    assert "frame 1001: " in err and "candle.1001." in err and "are of shot 'candle'" in err
    assert "holds shot 'tiny_drop'" in err and "approves frames of shot 'tiny_drop'" in err


def test_a_damaged_frame_exits_2_naming_it(runs, tmp_path, capsys):
    new = copy_frames(runs["base"], tmp_path / "new")
    data = (new / "tiny_drop.1002.exr").read_bytes()
    (new / "tiny_drop.1002.exr").write_bytes(data[:40])
    err = bad(runs, new, tmp_path, capsys)
    assert "frame 1002" in err and "tiny_drop.1002.exr: unreadable" in err


def test_channels_that_differ_exit_2(runs, tmp_path, capsys):
    import OpenEXR

    new = copy_frames(runs["base"], tmp_path / "new")
    path = new / "tiny_drop.1005.exr"
    with OpenEXR.File(str(path), separate_channels=True) as f:
        channels = {k: c.pixels for k, c in f.channels().items() if k != "thickness"}
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, channels) as f:
        f.write(str(path))
    err = bad(runs, new, tmp_path, capsys)
    assert "frame 1005" in err and "has channels" in err and "thickness" in err


def test_a_report_inside_the_reference_is_refused(runs, tmp_path, capsys):
    before = tree_digest(runs["reference"])
    args = ("compare", runs["base"], runs["reference"], "--report", runs["reference"] / "report", "--jobs", "1")
    assert tallow(*args) == 2
    assert "compare never writes there" in capsys.readouterr().err
    assert tree_digest(runs["reference"]) == before
    assert tallow("compare", tmp_path / "nothing", runs["reference"]) == 2
    assert "does not exist" in capsys.readouterr().err


# ---------------------------------------------------------------- approve
def test_approve_never_overwrites_silently(runs, tmp_path, capsys):
    ref = tmp_path / "ref"
    shutil.copytree(runs["reference"], ref)
    before = tree_digest(ref)
    assert tallow("approve", runs["light"], "--into", ref) == 2
    err = capsys.readouterr().err
    assert "frame 1001" in err and "approved frame with other content" in err and "--replace" in err
    assert tree_digest(ref) == before
    assert tallow("approve", runs["light"], "--into", ref, "--replace") == 0
    record = json.loads((ref / "approved.json").read_text())["approvals"]
    assert len(record) == 2  # the first approval stays in the record
    first, second = record
    assert first["shot"] == second["shot"] == "tiny_drop"
    assert len(first["shot_hash"]) == 64 and first["tallow_version"] and first["date"] and "approve" in first["command"]
    assert sorted(second["replaced"]) == sorted(before_name for before_name in before if before_name != "approved.json")
    assert second["replaced"]["tiny_drop.1001.png"] == before["tiny_drop.1001.png"]
    assert tallow("compare", runs["light"], ref, "--report", tmp_path / "r", "--jobs", "1") == 0


# ---------------------------------------------------------------- a wedge
def test_a_wedge_compares_member_by_member(shot_file, tmp_path, capsys):
    """`tallow batch --wedge`: approved as a whole, compared member by member into one report after
    one member's frames change."""
    batch = tmp_path / "batch"
    wedge = "render.key_light.intensity=1.1,1.4"
    args = ("batch", shot_file, "--wedge", wedge, "--workers", "1", "--stages", "simulate,render", "--out", batch)
    assert tallow(*args) == 0
    ref = tmp_path / "approved"
    assert tallow("approve", batch, "--into", ref) == 0
    members = ["tiny_drop/render.key_light.intensity=1.1", "tiny_drop/render.key_light.intensity=1.4"]
    assert sorted(p.parent.relative_to(ref).as_posix() for p in ref.rglob("tiny_drop.1001.png")) == members
    changed = batch / members[1]
    assert tallow("render", shot_file, "--out", changed, "--set", "render.key_light.intensity=1.6") == 0
    assert tallow("compare", batch, ref, "--report", tmp_path / "r", "--jobs", "1") == 1
    doc = report(tmp_path / "r")
    assert [m["member"] for m in doc["members"]] == members
    assert [m["status"] for m in doc["members"]] == ["pass", "fail"]
    assert doc["members"][1]["first_failing_frame"] == FRAMES[0]
    suites = ET.parse(tmp_path / "r" / "junit.xml").getroot().findall("testsuite")
    assert [s.get("failures") for s in suites] == ["0", str(len(FRAMES))]
    shutil.rmtree(batch / members[0] / "render")
    capsys.readouterr()
    assert tallow("compare", batch, ref, "--report", tmp_path / "r2", "--jobs", "1") == 2
    assert f"reference member {members[0]!r} has no counterpart in the new run" in capsys.readouterr().err
