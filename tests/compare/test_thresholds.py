"""[render.regression] in the shot, and the measures on arrays whose answer is known."""

from __future__ import annotations

import math

import numpy as np

from pipeline.cli import main
from pipeline.shot import load_shot
from render.compare.metrics import Thresholds, flip, pixel_difference, plain

from .conftest import TINY


def test_thresholds_are_checked_and_left_out_of_the_hash(tmp_path, capsys):
    text = TINY.read_text()
    plain_shot, strict, wrong = tmp_path / "a.toml", tmp_path / "b.toml", tmp_path / "c.toml"
    plain_shot.write_text(text)
    strict.write_text(text + "\n[render.regression]\nover_fail = 0.0\nflip_fail = 0.002\n")
    wrong.write_text(text + "\n[render.regression]\nflip_warn = 0.5\nflip_fail = 0.1\n")
    a, b = load_shot(plain_shot), load_shot(strict)
    assert a.hash == b.hash  # thresholds change no picture: a cache stays valid
    assert Thresholds.from_spec(b.spec.render.regression) == Thresholds(over_fail=0.0, flip_fail=0.002)
    assert Thresholds.from_spec(a.spec.render.regression) == Thresholds()
    assert main(["check", str(wrong)]) == 2
    assert "render.regression" in capsys.readouterr().err


def test_measures_on_known_arrays():
    ref = np.zeros((10, 10, 3), np.uint8)
    new = ref.copy()
    new[0, 0] = (51, 0, 0)  # one pixel, one channel, 0.2
    m = plain(new, ref, pixel_threshold=0.1, scale=255.0)
    assert math.isclose(m.max, 0.2, rel_tol=1e-6) and m.over == 0.01
    assert math.isclose(m.rmse, math.sqrt(0.04 / 300), rel_tol=1e-5)
    assert math.isclose(m.psnr, 10 * math.log10(300 / 0.04), rel_tol=1e-5)
    assert pixel_difference(new, ref)[0, 0] == 51 and pixel_difference(new, ref).sum() == 51
    same = plain(ref, ref, 0.1, 255.0)
    assert same.rmse == same.max == same.over == 0 and math.isinf(same.psnr)
    assert same.status(Thresholds(over_fail=0.0)) == "pass"
    assert m.status(Thresholds(over_fail=0.0)) == "fail" and m.status(Thresholds(over_fail=0.5)) == "warn"
    gray = np.full((64, 64, 3), 0.5, np.float32)
    assert flip(gray, gray) == (0.0, None)
    value, heat = flip(gray, np.clip(gray + 0.3, 0, 1))
    assert 0 < value <= 1 and heat.shape == (64, 64, 3)


def test_flip_on_the_crop_equals_flip_on_the_whole_frame():
    """FLIP runs on the pixels that differ and a margin around them: the same map as the whole frame's."""
    rng = np.random.default_rng(3)
    ref = np.clip(rng.normal(0.5, 0.2, (180, 260, 3)), 0, 1).astype(np.float32)
    new = ref.copy()
    new[70:90, 100:130] = np.clip(new[70:90, 100:130] + 0.25, 0, 1)  # a patch away from the edges
    new[0:5, 250:260] = 0.0  # and one in a corner
    cropped, heat_crop = flip(ref, new)
    whole, heat_whole = flip(ref, new, crop=False)
    assert cropped > 0 and math.isclose(cropped, whole, rel_tol=1e-6)
    assert np.array_equal(heat_crop, heat_whole)
