"""Differences between a frame and its reference: FLIP (perceptual) and the plain measures.

Every measure works on display values in [0, 1] (see `pipeline.shot.render.RegressionSpec`):
- `flip`: the mean of NVIDIA's FLIP error map (the `flip-evaluator` package, LDR mode, 67 pixels
  per degree) between the two beauties; 0 for identical images;
- `rmse`, `psnr` (dB, peak 1; infinite for identical images), `max` (the largest difference of any
  channel), `over` (the share of pixels whose largest channel difference exceeds the pixel
  threshold), `mean` (of the per-pixel largest channel difference).
tests/render/imagecompare.py (the suite's own render regression) uses `pixel_difference` and
`plain` from here.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

PASS, WARN, FAIL = "pass", "warn", "fail"
_ORDER = {PASS: 0, WARN: 1, FAIL: 2}


def worst(*statuses: str) -> str:
    return max(statuses, key=_ORDER.__getitem__, default=PASS)


@dataclass(frozen=True)
class Thresholds:
    """The shot's [render.regression] or the command line's (the same names)."""

    flip_warn: float = 0.001
    flip_fail: float = 0.01
    pixel_threshold: float = 0.02
    over_warn: float = 0.0
    over_fail: float = 0.001
    max_fail: float | None = None

    @classmethod
    def from_spec(cls, spec) -> Thresholds:
        return cls(**{k: getattr(spec, k) for k in cls.__dataclass_fields__})

    def to_json(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Plain:
    """The plain measures of one AOV (display values, see the module docstring)."""

    rmse: float
    psnr: float  # dB; math.inf for identical images
    max: float
    mean: float
    over: float  # share of pixels beyond the pixel threshold

    def status(self, t: Thresholds) -> str:
        if self.max == 0:
            return PASS
        if self.over > t.over_fail or (t.max_fail is not None and self.max > t.max_fail):
            return FAIL
        return WARN if self.over > t.over_warn else PASS

    def to_json(self) -> dict:
        d = asdict(self)
        d["psnr"] = None if math.isinf(self.psnr) else round(self.psnr, 3)  # JSON has no infinity
        return d


def pixel_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b|, the largest over channels: (H, W) float32 for (H, W) or (H, W, C) arrays.
    8-bit inputs give levels (0..255); float inputs their own units."""
    if a.dtype == np.uint8:
        d = np.abs(a.astype(np.int16) - b.astype(np.int16)).astype(np.float32)
    else:
        d = np.abs(a.astype(np.float32) - b.astype(np.float32))
    return d.max(axis=2) if d.ndim == 3 else d


def plain(a: np.ndarray, b: np.ndarray, pixel_threshold: float, scale: float = 1.0) -> Plain:
    """The plain measures of `a` against `b`, both divided by `scale` (255 for 8-bit levels)."""
    full = (a.astype(np.float32) - b.astype(np.float32)) / np.float32(scale)
    d = np.abs(full)
    per_pixel = d.max(axis=2) if d.ndim == 3 else d
    mse = float(np.mean(np.square(full, dtype=np.float64)))
    return Plain(
        rmse=math.sqrt(mse),
        psnr=math.inf if mse == 0 else 10 * math.log10(1.0 / mse),
        max=float(per_pixel.max()),
        mean=float(per_pixel.mean()),
        over=float((per_pixel > pixel_threshold).mean()),
    )


def flip(reference: np.ndarray, test: np.ndarray) -> tuple[float, np.ndarray | None]:
    """Mean FLIP of two sRGB-encoded float RGB images in [0, 1], and the error map with the magma
    colour map (H, W, 3 in [0, 1]); identical images: (0.0, None) without running FLIP."""
    if np.array_equal(reference, test):
        return 0.0, None
    import flip_evaluator

    heat, mean, _ = flip_evaluator.evaluate(
        np.ascontiguousarray(reference, dtype=np.float32),
        np.ascontiguousarray(test, dtype=np.float32),
        "LDR",
        inputsRGB=True,
        applyMagma=True,
        computeMeanError=True,
    )
    return float(mean), heat


def flip_status(value: float, t: Thresholds) -> str:
    if value > t.flip_fail:
        return FAIL
    return WARN if value > t.flip_warn else PASS
