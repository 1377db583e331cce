"""A small real shot for the stage tests: the demo candle at a coarse spacing, three frames,
simulated once per session (`tallow run --stages simulate`), then exported by each test."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
FRAMES = (1001, 1003)


def small_candle_toml(surface_files: str = '["obj", "ply"]') -> str:
    text = (REPO / "shots" / "candle.toml").read_text()
    text = text.replace("frames = [1001, 1072]", f"frames = [{FRAMES[0]}, {FRAMES[1]}]")
    text = text.replace("spacing = 0.001\n", "spacing = 0.004\n")
    assert f"frames = [{FRAMES[0]}" in text and "spacing = 0.004" in text, "shots/candle.toml changed shape"
    return text + f"\n[export.usd]\nsurface_files = {surface_files}\n"


def tallow(*args) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("tallow")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "pipeline.cli"]
    return subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, timeout=900)
