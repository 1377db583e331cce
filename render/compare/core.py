"""Compare a new run's frames with a reference's, frame by frame and AOV by AOV.

    result = compare_folders(new, reference, report_dir, thresholds)   # -> Comparison

Every member and frame is checked first (frames.check_pair: missing frames, sizes, shots, unreadable
files); any problem raises BadFrames (exit status 2) before a pixel is compared or a file is written.
The reference is only read. Frames are compared in worker processes (`jobs`); a frame that warns
or fails writes its pictures (reference, new, difference, FLIP heat map) into the report folder.
"""

from __future__ import annotations

import filecmp
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import BadInput

from .frames import BadFrames, FrameSet, check_pair, discover, load_aovs, pair
from .metrics import FAIL, PASS, WARN, Plain, Thresholds, changed_box, flip, flip_status, plain, worst

THUMB_WIDTH = 160
ZERO = Plain(rmse=0.0, psnr=math.inf, max=0.0, mean=0.0, over=0.0)
# the difference picture's colour ramp (black, purple, orange, white) over 0 .. the frame's largest difference
RAMP = np.array([[0, 0, 0], [80, 20, 120], [230, 90, 30], [255, 255, 255]], dtype=np.float32)


@dataclass
class FrameResult:
    frame: int
    status: str
    flip: float
    aovs: dict[str, Plain]
    aov_status: dict[str, str]
    reasons: list[str]
    images: dict[str, str] = field(default_factory=dict)  # kind -> path relative to the report folder
    thumb: np.ndarray | None = None  # the new frame, THUMB_WIDTH wide (uint8 RGB), for the sheet

    def to_json(self) -> dict:
        return {
            "frame": self.frame,
            "status": self.status,
            "flip": self.flip,
            "reasons": self.reasons,
            "aovs": {k: {**v.to_json(), "status": self.aov_status[k]} for k, v in self.aovs.items()},
            "images": self.images,
        }


@dataclass
class MemberResult:
    key: str
    shot: str
    new: Path
    reference: Path
    new_hash: str | None
    reference_hash: str | None
    frames: list[FrameResult]
    sheet: str | None = None

    @property
    def label(self) -> str:
        return self.key or self.shot

    @property
    def status(self) -> str:
        return worst(*(f.status for f in self.frames))

    def count(self, status: str) -> int:
        return sum(f.status == status for f in self.frames)


@dataclass
class Comparison:
    members: list[MemberResult]
    thresholds: Thresholds
    seconds: float
    jobs: int

    @property
    def status(self) -> str:
        return worst(*(m.status for m in self.members))

    @property
    def exit_status(self) -> int:
        return 1 if self.status == FAIL else 0


# ---------------------------------------------------------------- one frame
def display(aov: str, image: np.ndarray) -> np.ndarray:
    """An AOV as a float image in [0, 1] for the plain measures' "display values"."""
    if aov == "png":
        return image.astype(np.float32) / 255.0
    if aov == "exr.RGB":
        from ..output import linear_to_srgb

        return linear_to_srgb(image).astype(np.float32)
    return image.astype(np.float32)


def _aov_scale(aov: str, reference: np.ndarray) -> float:
    """What an AOV's difference is divided by: 1 for colour and alpha, 2 for normals (-1..1), the
    reference's range for every other channel (depth, thickness, ...; 1 when it is constant)."""
    if aov in ("png", "exr.RGB", "exr.A"):
        return 1.0
    if aov == "exr.N":
        return 2.0
    finite = reference[np.isfinite(reference)]
    span = float(finite.max() - finite.min()) if finite.size else 0.0
    return span if span > 0 else 1.0


def heat_map(new: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """The per-pixel largest channel difference as a heat map, scaled to the frame's largest
    difference (so one level shows), uint8 RGB (black where nothing differs)."""
    out = np.zeros(new.shape[:2] + (3,), np.uint8)
    box = changed_box(new, ref)
    if box is None:
        return out
    d = np.abs(new[box].astype(np.float32) - ref[box].astype(np.float32)).max(axis=2)
    x = d / float(d.max()) * (len(RAMP) - 1)
    k = np.minimum(x.astype(int), len(RAMP) - 2)
    w = (x - k)[..., None]
    out[box] = np.round(RAMP[k] * (1 - w) + RAMP[k + 1] * w).astype(np.uint8)
    return out


def _rgb8(image: np.ndarray) -> np.ndarray:
    return np.round(np.clip(image[..., :3], 0, 1) * 255).astype(np.uint8)


def _save(path: Path, pixels: np.ndarray) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(pixels).save(path, compress_level=1)


def compare_frame(
    frame: int,
    new_paths: dict[str, Path],
    ref_paths: dict[str, Path],
    thresholds: Thresholds,
    report_dir: Path | None,
    image_prefix: str,
) -> FrameResult:
    """One frame: every AOV's plain measures, FLIP of the beauty, the frame's status and reasons;
    pictures into `report_dir/image_prefix.*.png` when it warns or fails."""
    # files identical byte for byte: one decode (for the contact sheet), every measure zero
    same_files = all(filecmp.cmp(new_paths[ext], ref_paths[ext], shallow=False) for ext in ref_paths)
    new = load_aovs(new_paths)
    ref = new if same_files else load_aovs(ref_paths)
    measures, statuses, reasons = {}, {}, []
    for aov in sorted(ref):
        a, b = new[aov], ref[aov]
        if a is b or np.array_equal(a, b):
            m = ZERO
        else:
            convert = (lambda x, aov=aov: display(aov, x)) if aov in ("png", "exr.RGB") else None
            m = plain(a, b, thresholds.pixel_threshold, _aov_scale(aov, b), convert)
        measures[aov], statuses[aov] = m, m.status(thresholds)
        if statuses[aov] != PASS:
            reasons.append(
                f"{aov}: {100 * m.over:.3f} % of pixels differ by more than {thresholds.pixel_threshold:g} "
                f"(warn {100 * thresholds.over_warn:g} %, fail {100 * thresholds.over_fail:g} %), largest {m.max:.3f}"
                + (f" (fail above {thresholds.max_fail:g})" if thresholds.max_fail is not None else "")
            )
    beauty = "png" if "png" in ref else "exr.RGB"  # FLIP and the pictures: the PNG's beauty, else the EXR's
    beauty_new = display(beauty, new[beauty])[..., :3]
    beauty_ref = beauty_new if ref is new else display(beauty, ref[beauty])[..., :3]
    mean_flip, heat = flip(beauty_ref, beauty_new)
    fs = flip_status(mean_flip, thresholds)
    if fs != PASS:
        reasons.insert(
            0, f"mean FLIP {mean_flip:.5f} (warn above {thresholds.flip_warn:g}, fail above {thresholds.flip_fail:g})"
        )
    status = worst(fs, *statuses.values())
    result = FrameResult(frame, status, mean_flip, measures, statuses, reasons)
    new8 = _rgb8(beauty_new)
    h, w = new8.shape[:2]
    from PIL import Image

    result.thumb = np.asarray(
        Image.fromarray(new8).resize(
            (THUMB_WIDTH, max(1, round(h * THUMB_WIDTH / w))), Image.BILINEAR, reducing_gap=3.0
        )
    )
    if status != PASS and report_dir is not None:
        pictures = {"reference": _rgb8(beauty_ref), "new": new8, "difference": heat_map(beauty_new, beauty_ref)}
        pictures["flip"] = _rgb8(heat) if heat is not None else np.zeros_like(new8)
        for kind, pixels in pictures.items():
            rel = f"{image_prefix}.{kind}.png"
            _save(report_dir / rel, pixels)
            result.images[kind] = rel
    return result


def _frame_job(args) -> FrameResult:
    return compare_frame(*args)


# ---------------------------------------------------------------- folders
def _frames_in(fs: FrameSet, frames: tuple[int, int] | None) -> FrameSet:
    if frames is None:
        return fs
    kept = {f: p for f, p in fs.frames.items() if frames[0] <= f <= frames[1]}
    return FrameSet(fs.key, fs.folder, set(fs.shots), kept)


def prepare(new_root: Path, ref_root: Path, frames: tuple[int, int] | None = None) -> list[tuple[FrameSet, FrameSet]]:
    """Discover, pair and check both sides; BadFrames with every problem, or the checked pairs."""
    new_sets, ref_sets = discover(new_root, "NEW"), discover(ref_root, "REFERENCE")
    pairs, problems = pair(new_sets, ref_sets)
    pairs = [(_frames_in(n, frames), _frames_in(r, frames)) for n, r in pairs]
    for n, r in pairs:
        if not r.frames:
            problems.append(f"{r.folder}: no reference frames" + (f" in {frames[0]}:{frames[1]}" if frames else ""))
        problems.extend(check_pair(n, r))
    if problems:
        raise BadFrames(problems)
    return pairs


def _safe(label: str) -> str:
    return "".join(c if c.isalnum() or c in "._=,+-" else "_" for c in label) or "frames"


def compare_folders(
    new_root: Path,
    ref_root: Path,
    report_dir: Path | None,
    thresholds: Thresholds,
    *,
    frames: tuple[int, int] | None = None,
    jobs: int | None = None,
) -> Comparison:
    """Compare every member; the report's pictures go to `report_dir` (None: measures only)."""
    t0 = time.perf_counter()
    pairs = prepare(new_root, ref_root, frames)
    if report_dir is not None:
        _refuse_inside(report_dir, [r.folder for _, r in pairs])
    tasks, owners = [], []
    for n, r in pairs:
        for frame in sorted(r.frames):
            prefix = f"images/{_safe(n.label)}/{frame:04d}"
            tasks.append((frame, n.frames[frame], r.frames[frame], thresholds, report_dir, prefix))
            owners.append((n.key, n.label))
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(tasks)))
    if jobs == 1:
        results = [_frame_job(t) for t in tasks]
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        # spawn: a fresh interpreter per worker (the parent may hold GL contexts or Taichi threads)
        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            results = list(pool.map(_frame_job, tasks, chunksize=1))
    members = []
    for n, r in pairs:
        mine = [res for res, (key, _) in zip(results, owners) if key == n.key]
        members.append(MemberResult(n.key, n.shot, n.folder, r.folder, n.shot_hash(), r.shot_hash(), mine))
    return Comparison(members, thresholds, time.perf_counter() - t0, jobs)


def _refuse_inside(report_dir: Path, references: list[Path]) -> None:
    out = Path(report_dir).resolve()
    for ref in references:
        ref = ref.resolve()
        if out == ref or ref in out.parents:
            raise BadInput(f"--report {report_dir}: inside the reference folder {ref}; compare never writes there")


__all__ = ["Comparison", "FrameResult", "MemberResult", "compare_folders", "prepare", "BadFrames", "WARN"]
