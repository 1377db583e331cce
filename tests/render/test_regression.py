"""Render regression: the four synthetic caches against the reference PNGs in refs/."""

import warnings

import cases
import numpy as np
import pytest
from imagecompare import compare, load_reference, write_failure
from regen import render_case


@pytest.mark.parametrize("name", list(cases.CASES))
def test_matches_reference(gl, case_arrays, name):
    image = render_case(gl, name, case_arrays[name])
    reference = load_reference(name)
    if reference is None:
        folder = write_failure(name, image, None)
        pytest.fail(f"no reference for {name}; look at {folder}/image.png and run python -m tests.render.regen")
    result = compare(image, reference)
    if result.failed:
        folder = write_failure(name, image, reference)
        pytest.fail(f"{name}: {result}; image, reference and diff in {folder}")
    if result.warning:
        warnings.warn(f"{name}: within budget but not identical: {result}", stacklevel=2)


def test_bands_catch_a_shift_and_tolerate_noise():
    rng = np.random.default_rng(0)
    ref = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    noisy = np.clip(ref.astype(int) + rng.integers(-1, 2, ref.shape), 0, 255).astype(np.uint8)
    assert not compare(noisy, ref).failed and not compare(noisy, ref).warning
    few = ref.copy()
    few[:2, :10] = 255 - few[:2, :10]  # 20 pixels: inside the outlier budget, but warned
    assert not compare(few, ref).failed and compare(few, ref).warning
    assert compare(np.roll(ref, 1, axis=1), ref).failed
    assert compare(ref, ref).flip == 0.0 and compare(np.roll(ref, 1, axis=1), ref).flip > 0.1


def test_a_failure_leaves_the_flip_heat_map(tmp_path, monkeypatch):
    import imagecompare

    monkeypatch.setattr(imagecompare, "FAILURES", tmp_path)
    ref = np.zeros((40, 60, 3), np.uint8)
    image = ref.copy()
    image[10:20, 10:30] = 200
    folder = write_failure("square", image, ref)
    assert sorted(p.name for p in folder.iterdir()) == ["diff.png", "flip.png", "image.png", "reference.png"]
