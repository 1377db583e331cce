"""Image regression: compare a render with its reference under tolerance bands.

Differences are per pixel, the largest over RGB, in 8-bit levels:
- warning band: pixels differing by more than WARN_LEVELS (reported, not failed);
- error band: pixels differing by more than ERROR_LEVELS are outliers; the test fails when they
  exceed OUTLIER_BUDGET of the image, or the mean difference exceeds MEAN_LEVELS.
The difference and the FLIP figure come from `tallow compare`'s own code (render/compare/metrics.py).
A failure writes image.png, reference.png, diff.png (x4 amplified) and flip.png (FLIP's heat map)
into FAILURES/<case>/. References change only through `python -m tests.render.regen`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from render.compare.metrics import flip, pixel_difference

REFS = Path(__file__).parent / "refs"
FAILURES = Path(__file__).resolve().parents[2] / "out" / "render-test-failures"
WARN_LEVELS = 3
ERROR_LEVELS = 24
OUTLIER_BUDGET = 0.003  # fraction of pixels
MEAN_LEVELS = 2.0


@dataclass
class Comparison:
    mean: float
    warned: float  # fraction of pixels in the warning band or beyond
    outliers: float  # fraction beyond the error band
    flip: float = 0.0  # mean FLIP (reported, not a band)

    @property
    def failed(self) -> bool:
        return self.outliers > OUTLIER_BUDGET or self.mean > MEAN_LEVELS

    @property
    def warning(self) -> bool:
        return self.warned > 0

    def __str__(self) -> str:
        return (
            f"mean {self.mean:.2f} levels (limit {MEAN_LEVELS}), {100 * self.outliers:.3f}% pixels beyond "
            f"{ERROR_LEVELS} levels (budget {100 * OUTLIER_BUDGET:.1f}%), {100 * self.warned:.2f}% beyond "
            f"{WARN_LEVELS}, mean FLIP {self.flip:.5f}"
        )


def compare(image: np.ndarray, reference: np.ndarray) -> Comparison:
    if image.shape != reference.shape:
        return Comparison(255.0, 1.0, 1.0)
    diff = pixel_difference(image, reference)  # levels, the largest over RGB
    mean_flip, _ = flip(reference / np.float32(255), image / np.float32(255))
    return Comparison(
        float(diff.mean()), float((diff > WARN_LEVELS).mean()), float((diff > ERROR_LEVELS).mean()), mean_flip
    )


def write_failure(case: str, image: np.ndarray, reference: np.ndarray | None) -> Path:
    folder = FAILURES / case
    folder.mkdir(parents=True, exist_ok=True)
    Image.fromarray(image).save(folder / "image.png")
    if reference is not None:
        Image.fromarray(reference).save(folder / "reference.png")
        if reference.shape == image.shape:
            diff = np.abs(image.astype(int) - reference.astype(int)) * 4
            Image.fromarray(np.clip(diff, 0, 255).astype(np.uint8)).save(folder / "diff.png")
            _, heat = flip(reference / np.float32(255), image / np.float32(255))
            if heat is not None:
                Image.fromarray(np.round(heat * 255).astype(np.uint8)).save(folder / "flip.png")
    return folder


def load_reference(case: str) -> np.ndarray | None:
    path = REFS / f"{case}.png"
    return np.asarray(Image.open(path).convert("RGB")) if path.exists() else None
