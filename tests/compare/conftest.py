"""A small real shot for `tallow compare`: tests/shots/tiny_drop.toml with its render switched on
(192x108, PNG and EXR with AOVs), run through the real pipeline (simulate, render)."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import pytest

from pipeline.cli import main

TINY = Path(__file__).resolve().parents[1] / "shots" / "tiny_drop.toml"
FRAMES = list(range(1001, 1007))
RENDER = """[render]
resolution = [192, 108]
camera = { preset = "three_quarter" }
output = { exr = true }

[render.regression]
over_fail = 0.0  # the test shot's own threshold: any pixel beyond pixel_threshold fails a frame
"""
LIGHT = "render.key_light.intensity=1.4"  # the shot's default is 1.1
VISCOSITY = "objects.0.material_overrides.viscosity_table=[[0.0, 50.0], [100.0, 50.0]]"  # water: 1e-3 Pa s


def tallow(*argv) -> int:
    """The real command, in process (its exit status)."""
    return main([str(a) for a in argv])


def tree_digest(folder: Path) -> dict[str, str]:
    """Every file below `folder`, by relative path, with its SHA-256 (to show a folder is untouched)."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="session")
def shot_file(tmp_path_factory) -> Path:
    text = TINY.read_text()
    assert "[render]\nenabled = false\n" in text
    path = tmp_path_factory.mktemp("shot") / "tiny_drop.toml"
    path.write_text(text.replace("[render]\nenabled = false\n", RENDER))
    return path


@pytest.fixture(scope="session")
def runs(shot_file, tmp_path_factory) -> dict[str, Path]:
    """Run folders: `base` (the shot), `light` (base's cache rendered with a brighter key light),
    `viscosity` (the melt 50 000 times as viscous: simulated again); `reference`: base's frames
    approved with `tallow approve`."""
    root = tmp_path_factory.mktemp("runs")
    out = {name: root / name for name in ("base", "light", "viscosity")}
    assert tallow("run", shot_file, "--out", out["base"], "--stages", "simulate,render") == 0
    shutil.copytree(out["base"] / "cache", out["light"] / "cache")
    assert tallow("render", shot_file, "--out", out["light"], "--set", LIGHT) == 0
    assert tallow("run", shot_file, "--out", out["viscosity"], "--stages", "simulate,render", "--set", VISCOSITY) == 0
    out["reference"] = root / "approved"
    assert tallow("approve", out["base"], "--into", out["reference"]) == 0
    return out
