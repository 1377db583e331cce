"""Render regression against approved frames: `tallow compare` and `tallow approve` (docs/compare.md).

- `frames`: render folders as members and frames, the checks made before comparing (bad input);
- `metrics`: FLIP and the plain measures (RMSE, PSNR, largest difference, share over a threshold);
- `core`: frame-by-frame comparison of two folders, in worker processes;
- `report`: the HTML page, JSON, JUnit XML and the marked contact sheet;
- `approve`: promoting frames to a reference, with a record.

Reads frame files only (never a cache, the solver or Taichi).
"""
