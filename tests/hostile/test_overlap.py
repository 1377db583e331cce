"""Geometry that overlaps: two objects sharing space are refused at check time, naming both; an
object partly inside a collider keeps the particles clear of it and the run logs how many went."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from pipeline.cli import main

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "tests" / "shots" / "tiny_drop.toml"

SECOND = """
[[objects]]
name = "second"
material = "water"
shape = {shape}
spacing = 0.008
phase = "liquid"
"""


def _shot(tmp_path: Path, extra: str) -> Path:
    text = TINY.read_text().replace("[solver]", extra + "\n[solver]", 1)
    path = tmp_path / "overlap.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "shape, count",
    [
        ('{ type = "box", min = [-0.02, 0.04, -0.03], max = [0.03, 0.09, 0.03] }', "2"),  # partly inside
        ('{ type = "sphere", center = [-0.025, 0.045, 0.0], radius = 0.012 }', "all"),  # wholly inside
    ],
)
def test_overlapping_objects_are_refused_naming_both(tmp_path, capsys, shape, count):
    path = _shot(tmp_path, SECOND.format(shape=shape))
    before = set(tmp_path.rglob("*"))
    assert main(["check", str(path)]) == 2
    err = capsys.readouterr().err
    [line] = [x for x in err.splitlines() if x.startswith("bad  ")]
    assert line.startswith(f"bad  {path}: objects[1].shape: an object apart from objects[0] 'water' "), line
    assert "inside objects[0] 'water'" in line and "of objects[1] 'second'" in line, line
    if count == "all":
        n, total = line.split("(got ", 1)[1].split(" particles", 1)[0].split(" of the ")
        assert n == total, line
    assert set(tmp_path.rglob("*")) == before
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out)]) == 2 and not out.exists()  # run refuses the same


def test_objects_that_touch_are_accepted(tmp_path):
    touching = '{ type = "box", min = [0.0, 0.02, -0.03], max = [0.04, 0.07, 0.03] }'  # the first ends at x = 0
    assert main(["check", str(_shot(tmp_path, SECOND.format(shape=touching)))]) == 0


def test_an_object_partly_inside_a_collider_loses_those_particles_with_a_logged_count(tmp_path, caplog):
    collider = """
[[colliders]]
name = "post"
shape = { type = "box", min = [-0.03, 0.0, -0.01], max = [-0.02, 0.05, 0.01] }
"""
    path = _shot(tmp_path, collider)
    assert main(["check", str(path)]) == 0
    with caplog.at_level(logging.INFO, logger="tallow"):
        assert main(["run", str(path), "--out", str(tmp_path / "run"), "--frames", "1001:1001", "--arch", "cpu"]) == 0
    [message] = [r.getMessage() for r in caplog.records if "within half a spacing of colliders" in r.getMessage()]
    assert message.startswith("objects[0] 'water': ") and "colliders[0] 'post': removed" in message, message
    removed = int(message.split(": ", 1)[1].split(" of ", 1)[0])
    assert removed > 0
