"""Render folders as sets of frames: discovery, pairing and the checks made before any pixel is compared.

A frame file is `<shot>.<frame>.png` or `<shot>.<frame>.exr` (render/output.py `frame_path`). A
folder given to `tallow compare` or `tallow approve` is a render folder, a run folder (its
`render/` is used) or a tree of them (a `tallow batch` wedge, `DIR/<shot>/<key>=<value>/render/`):
every folder below it that holds frame files is one member, keyed by its path below the given
folder without a last `render` part. Nothing here writes anything.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import BadInput

FRAME_FILE = re.compile(r"^(?P<shot>.+)\.(?P<frame>\d+)\.(?P<ext>png|exr)$")
FORMATS = ("png", "exr")
RECORD = "approved.json"  # `tallow approve`'s record in a reference folder


class BadFrames(BadInput):
    """Bad input found while checking two sets of frames (exit status 2): every problem, each naming
    the file or frame and the reason."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        shown = problems[:20] + ([f"... and {len(problems) - 20} more"] if len(problems) > 20 else [])
        super().__init__("bad input for compare:\n  " + "\n  ".join(shown))


@dataclass
class FrameSet:
    """One member: the frame files of one folder, by frame number and format."""

    key: str  # the member's path below the folder given ("" for a single render folder)
    folder: Path
    shots: set[str] = field(default_factory=set)
    frames: dict[int, dict[str, Path]] = field(default_factory=dict)

    @property
    def shot(self) -> str:
        return sorted(self.shots)[0] if self.shots else ""

    @property
    def label(self) -> str:
        return self.key or self.shot

    def run_folder(self) -> Path | None:
        """The run folder of a `render/` folder (where cache/manifest.json is), else None."""
        return self.folder.parent if self.folder.name == "render" else None

    def shot_hash(self) -> str | None:
        """From the run's cache manifest, or for approved frames from their record."""
        recorded = _record(self.folder)
        if recorded is not None:
            return recorded.get("shot_hash")
        run = self.run_folder()
        manifest = run / "cache" / "manifest.json" if run else None
        if manifest is None or not manifest.is_file():
            return None
        try:
            return str(json.loads(manifest.read_text())["shot"]["hash"])
        except (OSError, ValueError, KeyError, TypeError):
            return None


def _member_key(root: Path, folder: Path) -> str:
    rel = folder.relative_to(root).parts
    if rel and rel[-1] == "render":
        rel = rel[:-1]
    return "/".join(rel)


def discover(root: Path, what: str) -> dict[str, FrameSet]:
    """Every member under `root` (see the module docstring); BadInput when there is none."""
    root = Path(root)
    if not root.is_dir():
        raise BadInput(
            f"{what} {root}: expected a folder of frames (a render or run folder), "
            f"{'got a file' if root.exists() else 'it does not exist'}"
        )
    sets: dict[str, FrameSet] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith(".") and d not in ("cache", "logs", "usd", "vdb"))
        folder = Path(dirpath)
        for name in sorted(filenames):
            m = FRAME_FILE.match(name)
            if not m or m["shot"].endswith(".wedge"):  # `tallow batch`'s wedge sheet, <shot>.wedge.<frame>.png
                continue
            key = _member_key(root, folder)
            fs = sets.setdefault(key, FrameSet(key, folder))
            fs.shots.add(m["shot"])
            fs.frames.setdefault(int(m["frame"]), {})[m["ext"]] = folder / name
    if not sets:
        raise BadInput(f"{what} {root}: no frames (<shot>.<frame>.png or .exr) in it or below it")
    return sets


def pair(new: dict[str, FrameSet], ref: dict[str, FrameSet]) -> tuple[list[tuple[FrameSet, FrameSet]], list[str]]:
    """Members matched by key (one member each side: matched whatever their keys); problems."""
    if len(new) == 1 and len(ref) == 1:
        return [(next(iter(new.values())), next(iter(ref.values())))], []
    problems = []
    for key in sorted(set(ref) - set(new)):
        problems.append(f"{ref[key].folder}: reference member {key!r} has no counterpart in the new run")
    for key in sorted(set(new) - set(ref)):
        problems.append(f"{new[key].folder}: new member {key!r} has no counterpart in the reference")
    return [(new[k], ref[k]) for k in sorted(set(new) & set(ref))], problems


# ---------------------------------------------------------------- headers (no pixels decoded)
@dataclass(frozen=True)
class Header:
    size: tuple[int, int]  # width, height
    channels: tuple[str, ...]


def read_header(path: Path) -> Header:
    """Size and channels of a frame file; ValueError with the reason when it cannot be read."""
    try:
        if path.suffix == ".png":
            from PIL import Image

            with Image.open(path) as im:
                if im.format != "PNG":
                    raise ValueError(f"not a PNG (reads as {im.format})")
                return Header(im.size, tuple(im.getbands()))
        import OpenEXR

        with OpenEXR.File(str(path), header_only=True) as f:
            h = f.header()
            lo, hi = h["dataWindow"]
            names = tuple(sorted(getattr(c, "name", str(c)) for c in h["channels"]))
            return Header((int(hi[0] - lo[0] + 1), int(hi[1] - lo[1] + 1)), names)
    except ValueError:
        raise
    except Exception as exc:  # PIL and OpenEXR raise their own kinds for a damaged file
        raise ValueError(f"unreadable ({type(exc).__name__}: {exc})") from None


def check_pair(new: FrameSet, ref: FrameSet) -> list[str]:
    """Every reason this member cannot be compared: missing frames or formats, frames of another
    shot, sizes or channels that differ, unreadable files (each names the file or frame)."""
    problems = []
    where = f" (member {new.key})" if new.key else ""
    for side, fs in (("new", new), ("reference", ref)):
        if len(fs.shots) > 1:
            problems.append(f"{fs.folder}: {side} frames of more than one shot: {', '.join(sorted(fs.shots))}")
    if new.shots != ref.shots and len(new.shots) == len(ref.shots) == 1:
        first = next(iter(new.frames[min(new.frames)].values()))
        problems.append(
            f"frame {min(new.frames)}{where}: {first} and the other new frames are of shot {new.shot!r}, "
            f"but the reference {ref.folder} holds shot {ref.shot!r}"
        )
    record = _record_shot(ref.folder)
    if record and record != new.shot and new.shot:
        problems.append(
            f"{ref.folder / RECORD}: approves frames of shot {record!r}, the new frames are of shot {new.shot!r}"
        )
    for frame in sorted(ref.frames.keys() - new.frames.keys()):
        names = ", ".join(p.name for p in ref.frames[frame].values())
        problems.append(f"frame {frame}{where}: missing from the new run {new.folder} (the reference has {names})")
    for frame in sorted(new.frames.keys() - ref.frames.keys()):
        names = ", ".join(p.name for p in new.frames[frame].values())
        problems.append(f"frame {frame}{where}: {names} in {new.folder} has no reference in {ref.folder}")
    for frame in sorted(new.frames.keys() & ref.frames.keys()):
        n, r = new.frames[frame], ref.frames[frame]
        for ext in sorted(r.keys() - n.keys()):
            problems.append(f"frame {frame}{where}: {r[ext]} has no .{ext} counterpart in {new.folder}")
        for ext in sorted(n.keys() - r.keys()):
            problems.append(f"frame {frame}{where}: {n[ext]} has no .{ext} counterpart in {ref.folder}")
        for ext in sorted(n.keys() & r.keys()):
            try:
                hn = read_header(n[ext])
            except ValueError as exc:
                problems.append(f"frame {frame}{where}: {n[ext]}: {exc}")
                continue
            try:
                hr = read_header(r[ext])
            except ValueError as exc:
                problems.append(f"frame {frame}{where}: {r[ext]}: {exc}")
                continue
            if hn.size != hr.size:
                problems.append(
                    f"frame {frame}{where}: {n[ext]} is {hn.size[0]}x{hn.size[1]}, "
                    f"the reference {r[ext]} is {hr.size[0]}x{hr.size[1]}"
                )
            elif hn.channels != hr.channels:
                problems.append(
                    f"frame {frame}{where}: {n[ext]} has channels {', '.join(hn.channels)}, "
                    f"the reference {r[ext]} has {', '.join(hr.channels)}"
                )
    return problems


def _record(folder: Path) -> dict | None:
    """The last approval in `folder`'s record, or None."""
    path = folder / RECORD
    if not path.is_file():
        return None
    try:
        last = json.loads(path.read_text())["approvals"][-1]
        return last if isinstance(last, dict) else None
    except (OSError, ValueError, KeyError, TypeError, IndexError):
        return None


def _record_shot(folder: Path) -> str | None:
    last = _record(folder)
    return str(last["shot"]) if last and isinstance(last.get("shot"), str) else None


# ---------------------------------------------------------------- pixels
def load_aovs(paths: dict[str, Path]) -> dict[str, np.ndarray]:
    """A frame's images by AOV name: `png` (uint8 RGB/RGBA), and for an EXR `exr.RGB` (linear),
    `exr.A`, `exr.Z`, `exr.N` (the N.X N.Y N.Z triple), and every other channel or layer by name."""
    out: dict[str, np.ndarray] = {}
    if "png" in paths:
        from PIL import Image

        with Image.open(paths["png"]) as im:
            out["png"] = np.asarray(im.convert("RGBA" if "A" in im.getbands() else "RGB"))
    if "exr" in paths:
        import OpenEXR

        with OpenEXR.File(str(paths["exr"]), separate_channels=True) as f:
            channels = {name: np.asarray(c.pixels, dtype=np.float32) for name, c in f.channels().items()}
        layers: dict[str, dict[str, np.ndarray]] = {}
        for name, pixels in channels.items():
            if name in ("R", "G", "B"):
                layers.setdefault("RGB", {})[name] = pixels
            else:
                layer, _, part = name.rpartition(".")
                layers.setdefault(layer or name, {})[part if layer else ""] = pixels
        for layer, parts in sorted(layers.items()):
            order = sorted(parts, key=lambda p: ("RGBXYZ".find(p) if len(p) == 1 and p in "RGBXYZ" else 9, p))
            stack = [parts[p] for p in order]
            out[f"exr.{layer}"] = stack[0] if len(stack) == 1 else np.stack(stack, axis=-1)
    return out
