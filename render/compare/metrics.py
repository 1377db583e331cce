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


def changed_box(a: np.ndarray, b: np.ndarray, margin: int = 0) -> tuple[slice, slice] | None:
    """The rows and columns that hold every pixel where `a` and `b` differ, `margin` more each way
    (inside the image); None when they are equal."""
    differs = a != b
    if differs.ndim == 3:
        differs = differs.any(axis=2)
    rows = np.flatnonzero(differs.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(differs.any(axis=0))
    h, w = differs.shape
    return (
        slice(max(0, rows[0] - margin), min(h, rows[-1] + 1 + margin)),
        slice(max(0, cols[0] - margin), min(w, cols[-1] + 1 + margin)),
    )


def plain(a: np.ndarray, b: np.ndarray, pixel_threshold: float, scale: float = 1.0, convert=None) -> Plain:
    """The plain measures of `a` against `b`, both divided by `scale` (255 for 8-bit levels) after
    `convert` (e.g. the sRGB encoding). Computed on the box around the pixels that differ (the
    others add zero), divided by the whole image's pixel count."""
    box = changed_box(a, b)
    if box is None:
        return Plain(rmse=0.0, psnr=math.inf, max=0.0, mean=0.0, over=0.0)
    ca, cb = a[box], b[box]
    if convert is not None:
        ca, cb = convert(ca), convert(cb)
    full = (ca.astype(np.float32) - cb.astype(np.float32)) / np.float32(scale)
    d = np.abs(full)
    per_pixel = d.max(axis=2) if d.ndim == 3 else d
    pixels = a.shape[0] * a.shape[1]
    values = pixels * (a.shape[2] if a.ndim == 3 else 1)
    mse = float(np.sum(np.square(full, dtype=np.float64)) / values)
    return Plain(
        rmse=math.sqrt(mse),
        psnr=math.inf if mse == 0 else 10 * math.log10(1.0 / mse),
        max=float(per_pixel.max()),
        mean=float(per_pixel.sum(dtype=np.float64) / pixels),
        over=float(np.count_nonzero(per_pixel > pixel_threshold) / pixels),
    )


# FLIP's filters reach FLIP_REACH pixels at its default 67 pixels per degree (the colour pipeline's
# widest CSF Gaussian: 3 sqrt(0.04 / 2 pi^2) 67 = 9.1, rounded up to 10; the edge and point
# detectors': 3 x 0.5 x 0.082 x 67 = 8.2). A pixel farther than that from every pixel that differs
# has zero error, and a crop FLIP_MARGIN >= 2 x FLIP_REACH around the pixels that differ gives
# every other pixel the value it has in the whole image (tests/compare/test_thresholds.py checks).
FLIP_REACH = 10
FLIP_MARGIN = 32
# matplotlib's magma at 0, 1/16, ..., 1 (the colour map FLIP's own tools show its error map in)
MAGMA = np.array(
    [
        (0.0015, 0.0005, 0.0139), (0.0396, 0.0311, 0.1335), (0.1131, 0.0655, 0.2768), (0.2117, 0.062, 0.4186),
        (0.3167, 0.0717, 0.4854), (0.4147, 0.1104, 0.5047), (0.5128, 0.1482, 0.5076), (0.6136, 0.1818, 0.4985),
        (0.7164, 0.215, 0.4753), (0.8169, 0.2559, 0.4365), (0.9043, 0.3196, 0.3881), (0.9609, 0.4183, 0.3596),
        (0.9867, 0.5356, 0.3822), (0.9961, 0.6537, 0.4462), (0.9969, 0.7696, 0.5349), (0.9924, 0.8843, 0.6401),
        (0.9871, 0.9914, 0.7495),
    ],
    dtype=np.float32,
)  # fmt: skip


def magma(values: np.ndarray) -> np.ndarray:
    """Values in [0, 1] -> RGB in [0, 1] through MAGMA (linear between its stops)."""
    x = np.clip(values, 0, 1) * (len(MAGMA) - 1)
    k = np.minimum(x.astype(np.int32), len(MAGMA) - 2)
    w = (x - k)[..., None]
    return MAGMA[k] * (1 - w) + MAGMA[k + 1] * w


def flip_error(reference: np.ndarray, test: np.ndarray) -> np.ndarray:
    """FLIP's per-pixel error map (H, W) of two sRGB-encoded float RGB images in [0, 1], whole."""
    import flip_evaluator

    error, _, _ = flip_evaluator.evaluate(
        np.ascontiguousarray(reference, dtype=np.float32),
        np.ascontiguousarray(test, dtype=np.float32),
        "LDR",
        inputsRGB=True,
        applyMagma=False,
        computeMeanError=False,
    )
    return error.reshape(error.shape[:2])


def flip(reference: np.ndarray, test: np.ndarray, crop: bool = True) -> tuple[float, np.ndarray | None]:
    """Mean FLIP of two sRGB-encoded float RGB images in [0, 1], and the error map through magma
    (H, W, 3 in [0, 1]); identical images: (0.0, None) without running FLIP. FLIP runs on the
    pixels that differ and FLIP_MARGIN around them (`crop`), which gives the whole image's map."""
    h, w = reference.shape[:2]
    box = changed_box(reference, test, FLIP_MARGIN)
    if box is None:
        return 0.0, None
    if not crop:
        box = (slice(0, h), slice(0, w))
    error = flip_error(reference[box], test[box])
    heat = np.empty((h, w, 3), np.float32)
    heat[:] = MAGMA[0]
    heat[box] = magma(error)
    return float(error.sum(dtype=np.float64) / (h * w)), heat


def flip_status(value: float, t: Thresholds) -> str:
    if value > t.flip_fail:
        return FAIL
    return WARN if value > t.flip_warn else PASS
