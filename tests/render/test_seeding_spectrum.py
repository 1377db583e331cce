"""The freshly seeded default candle, rendered at 1280x720 from its own camera, shows no particle
columns: the column-mean intensity profile of the middle of its side has no spectral peak at the
particle spacing's frequency above 3x the neighbouring background. The same candle seeded on the
lattice shows the peak (the metric sees fluting where it exists). Through the normal shot -> simulate
(frame 1001 only) -> render path. On failure the frame goes to out/render-test-failures/."""

import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from pipeline.cli import main
from pipeline.shot import load_shot

ROOT = Path(__file__).resolve().parents[2]
CANDLE = ROOT / "shots" / "candle.toml"
RESOLUTION = (1280, 720)
LIMIT = 3.0  # peak over background, issue #18
ROWS = (0.35, 0.75)  # the band of image rows taken (the candle's side in its own camera)
KEEP = 0.5  # the middle half of the side's width, where it faces the camera


def spacing_peak(png: Path, spacing_px: float) -> float:
    """Largest power within ±10 % of the spacing's frequency over the background there: the geometric
    mean of the mean power in 0.6-0.8 and 1.2-1.4 times that frequency (the spectrum falls steeply)."""
    img = np.asarray(Image.open(png).convert("L"), float)
    h = img.shape[0]
    band = img[int(ROWS[0] * h) : int(ROWS[1] * h)]
    cols = np.flatnonzero(np.abs(band - img[2, 2]).mean(axis=0) > 8.0)  # not the background
    lo, hi = cols[0], cols[-1]
    margin = (1.0 - KEEP) / 2 * (hi - lo)
    profile = band[:, int(lo + margin) : int(hi - margin)].mean(axis=0)
    t = np.arange(len(profile))
    profile = profile - np.polyval(np.polyfit(t, profile, 3), t)  # the cylinder's shading
    power = np.abs(np.fft.rfft(profile * np.hanning(len(profile)))) ** 2
    f, f0 = np.fft.rfftfreq(len(profile)), 1.0 / spacing_px

    def within(a, b):
        return power[(f >= a * f0) & (f < b * f0)]

    return float(within(0.9, 1.1).max() / math.sqrt(within(0.6, 0.8).mean() * within(1.2, 1.4).mean()))


def _spacing_px(shot) -> float:
    """The spacing in pixels at the front of the candle's side, seen from the render camera."""
    cam = shot.spec.render.camera
    obj = shot.spec.objects[0]
    front = np.array([0.0, cam.look_at[1], obj.shape.center[2] + obj.shape.radius])
    distance = float(np.linalg.norm(np.asarray(cam.position) - front))
    focal = RESOLUTION[1] / 2 / math.tan(math.radians(cam.fov_deg) / 2)
    return obj.spacing * focal / distance


@pytest.mark.parametrize("seeding, fluted", [("relaxed", False), ("lattice", True)])
def test_the_seeded_candle_side_shows_no_particle_columns(tmp_path, seeding, fluted):
    sets = [
        "--set",
        f"render.resolution=[{RESOLUTION[0]}, {RESOLUTION[1]}]",
        "--set",
        f'objects.0.seeding.method="{seeding}"',
    ]
    shot = load_shot(CANDLE)
    assert shot.spec.objects[0].seeding.method == "relaxed"  # the shipped candle is the relaxed case
    out = tmp_path / seeding
    argv = ["run", str(CANDLE), "--out", str(out), "--frames", "1001:1001", "--stages", "simulate,render", *sets]
    assert main(argv) == 0
    png = out / "render" / "candle.1001.png"
    peak = spacing_peak(png, _spacing_px(shot))
    if (peak > LIMIT) != fluted:
        failures = ROOT / "out" / "render-test-failures" / f"seeding_spectrum_{seeding}"
        failures.mkdir(parents=True, exist_ok=True)
        shutil.copy(png, failures / png.name)
    assert (peak > LIMIT) == fluted, f"{seeding}: spacing peak {peak:.2f} x background (limit {LIMIT})"
