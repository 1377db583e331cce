"""Cache reads: lazy per-attribute, never unpickles, knows nothing of the solver.

`CacheReader.frame(f)` validates the frame against the manifest before handing it out (see
`Frame.validate`); a frame that fails raises a `FrameError` subclass naming the file and the problem.
"""

from __future__ import annotations

import json
import math
import zipfile
import zlib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .errors import (
    AttributeMismatch,
    CacheError,
    CacheVersionError,
    FrameError,
    FrameVersionMismatch,
    MisplacedFrame,
    MissingFrame,
    NonFiniteFrame,
    UnreadableFrame,
)
from .schema import FRAME_PATTERN, MANIFEST, META_KEY, Manifest, frame_filename, version_problem

# what reading a damaged zip member can raise (truncation, a bad CRC, garbage in a header)
READ_ERRORS = (OSError, EOFError, ValueError, zipfile.BadZipFile, zlib.error)
# a frame's metadata time may differ from (frame - frame_start) / fps by this fraction of a frame
TIME_TOLERANCE_FRAMES = 1e-3


def _frame_number(path: Path) -> int:
    m = FRAME_PATTERN.match(path.name)
    if not m:
        raise CacheError(f"{path}: not a frame file name (expected particles.<frame>.npz)")
    return int(m.group(1))


class Frame:
    """One frame file. Attributes are read on first access; object arrays are refused.

    Opening checks only that the file is a readable zip; `validate()` checks the rest (the
    reader's `frame()` calls it).
    """

    def __init__(self, path: Path, manifest: Manifest, frame: int | None = None):
        self.path = Path(path)
        self.manifest = manifest
        self.frame = _frame_number(self.path) if frame is None else frame
        try:
            self._npz = np.load(self.path, allow_pickle=False)
        except READ_ERRORS as exc:
            raise UnreadableFrame(self.path, self.frame, f"not a readable .npz file (truncated?): {exc}") from None
        if not isinstance(self._npz, np.lib.npyio.NpzFile):  # a bare .npy under a frame's name
            raise UnreadableFrame(self.path, self.frame, "not an .npz archive")
        self._cache: dict[str, np.ndarray] = {}
        self._headers: dict[str, tuple[tuple[int, ...], np.dtype]] = {}

    def __enter__(self) -> Frame:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self._npz.close()

    @property
    def names(self) -> list[str]:
        return [n for n in self._npz.files if n != META_KEY]

    def __contains__(self, name: str) -> bool:
        return name in self._npz.files and name != META_KEY

    # ------------------------------------------------------------ checks
    def _header(self, name: str) -> tuple[tuple[int, ...], np.dtype]:
        """(shape, dtype) from the member's .npy header, without reading its data (or unpickling)."""
        if name not in self._headers:
            try:
                with self._npz.zip.open(f"{name}.npy") as fp:
                    version = np.lib.format.read_magic(fp)
                    if version == (1, 0):
                        shape, _, dtype = np.lib.format.read_array_header_1_0(fp)
                    elif version == (2, 0):
                        shape, _, dtype = np.lib.format.read_array_header_2_0(fp)
                    else:
                        raise ValueError(f".npy format version {version} not supported")
            except KeyError:
                raise AttributeMismatch(self.path, self.frame, f"attribute {name!r} is missing") from None
            except READ_ERRORS as exc:
                raise UnreadableFrame(self.path, self.frame, f"attribute {name!r}: unreadable header ({exc})") from None
            self._headers[name] = (tuple(shape), dtype)
        return self._headers[name]

    def _check_attribute(self, name: str) -> None:
        """The member's dtype and shape against the manifest's table (object arrays refused)."""
        try:
            attr = self.manifest.attribute(name)
        except KeyError:
            raise AttributeMismatch(
                self.path, self.frame, f"attribute {name!r} is not in the manifest's table {self._declared()}"
            ) from None
        if name not in self:
            raise AttributeMismatch(
                self.path, self.frame, f"attribute {name!r} is missing (the manifest declares {self._declared()})"
            )
        shape, dtype = self._header(name)
        if dtype.hasobject:
            raise AttributeMismatch(
                self.path, self.frame, f"attribute {name!r} is an object array (needs pickle to read): refused"
            )
        if dtype != np.dtype(attr.dtype):
            raise AttributeMismatch(
                self.path, self.frame, f"attribute {name!r}: dtype {dtype}, the manifest says {attr.dtype}"
            )
        want = (self.count, *attr.shape)
        if shape != want:
            raise AttributeMismatch(self.path, self.frame, f"attribute {name!r}: shape {shape}, expected {want}")

    def _declared(self) -> list[str]:
        return [a.name for a in self.manifest.attributes]

    def validate(self) -> Frame:
        """Check the frame against the manifest; raises a `DamagedFrame` subclass naming the problem.

        The attributes are exactly the manifest's, each with its dtype and shape (read from the
        .npy headers, not the data); the metadata is JSON whose frame number, time and shot hash
        (those it records: older caches lack some) are this frame's; every position is finite.
        """
        have, declared = set(self.names), self._declared()
        missing = [n for n in declared if n not in have]
        extra = sorted(have - set(declared))
        if missing or extra:
            parts = [f"lacks attribute(s) {missing}"] if missing else []
            parts += [f"has attribute(s) {extra} the manifest does not declare"] if extra else []
            raise AttributeMismatch(self.path, self.frame, f"{'; '.join(parts)} (the manifest declares {declared})")
        for name in declared:
            self._check_attribute(name)
        self._check_meta()
        if "position" in have:
            position = self["position"]
            bad = ~np.isfinite(position).all(axis=tuple(range(1, position.ndim)))
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                pid = f" (id {int(self['id'][i])})" if "id" in have else ""
                raise NonFiniteFrame(
                    self.path,
                    self.frame,
                    f"{int(bad.sum())} non-finite position(s), the first particle {i}{pid} at "
                    f"{position[i].tolist()}; expected finite positions",
                )
        return self

    def _check_meta(self) -> None:
        if META_KEY not in self._npz.files:
            raise AttributeMismatch(self.path, self.frame, f"no {META_KEY} (the frame's metadata)")
        meta = self.meta
        m = self.manifest
        if "frame" in meta and meta["frame"] != self.frame:
            raise MisplacedFrame(
                self.path,
                self.frame,
                f"its metadata says frame {meta['frame']}: the file of another frame (copied or renamed?)",
            )
        if "schema_version" in meta and (problem := version_problem(meta["schema_version"])) is not None:
            raise FrameVersionMismatch(
                self.path, self.frame, f"its metadata says: {problem} (the manifest's is {m.schema_version})"
            )
        if "shot_hash" in meta and meta["shot_hash"] != m.shot_hash:
            raise MisplacedFrame(
                self.path,
                self.frame,
                f"its metadata says shot hash {str(meta['shot_hash'])[:12]}, the manifest's is "
                f"{m.shot_hash[:12]}: a frame of another run",
            )
        if "time" in meta:
            want = (self.frame - m.frame_start) / m.fps
            t = meta["time"]
            finite = isinstance(t, int | float) and math.isfinite(t)
            if not finite or abs(t - want) * m.fps > TIME_TOLERANCE_FRAMES:
                implied = f" (frame {m.frame_start + round(t * m.fps)}'s time)" if finite else ""
                raise MisplacedFrame(
                    self.path,
                    self.frame,
                    f"its metadata time is {t!r} s{implied}, expected {want:.6g} s "
                    f"(frame {self.frame} at {m.fps:g} fps from frame {m.frame_start})",
                )

    # ------------------------------------------------------------ reads
    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._cache:
            self._check_attribute(name)
            try:
                arr = self._npz[name]
            except READ_ERRORS as exc:
                raise UnreadableFrame(self.path, self.frame, f"attribute {name!r}: unreadable data ({exc})") from None
            self._cache[name] = arr
        return self._cache[name]

    @cached_property
    def count(self) -> int:
        if "id" not in self:
            raise AttributeMismatch(self.path, self.frame, "attribute 'id' is missing (it gives the particle count)")
        shape, dtype = self._header("id")
        if dtype.hasobject or len(shape) != 1:
            raise AttributeMismatch(
                self.path, self.frame, f"attribute 'id': {dtype} of shape {shape}, expected int64 of shape (count,)"
            )
        return int(shape[0])

    @cached_property
    def meta(self) -> dict:
        if META_KEY not in self._npz.files:
            return {}
        try:
            raw = self._npz[META_KEY]
            if raw.dtype != np.uint8:
                raise ValueError(f"dtype {raw.dtype}, expected uint8 (UTF-8 JSON)")
            meta = json.loads(raw.tobytes().decode())
        except (*READ_ERRORS, UnicodeDecodeError) as exc:
            raise UnreadableFrame(self.path, self.frame, f"{META_KEY} is not UTF-8 JSON ({exc})") from None
        if not isinstance(meta, dict):
            raise UnreadableFrame(self.path, self.frame, f"{META_KEY} is not a JSON object")
        return meta

    def arrays(self, names: list[str] | None = None) -> dict[str, np.ndarray]:
        return {n: self[n] for n in (names or self.names)}


@dataclass
class CacheScan:
    """Every frame of a cache checked: what `tallow info` and `--resume` go by."""

    on_disk: list[int]
    valid: list[int] = field(default_factory=list)
    damaged: dict[int, str] = field(default_factory=dict)  # frame -> the problem
    missing: list[int] = field(default_factory=list)  # gaps between the first frame and the last on disk
    last_valid: int | None = None  # the last frame of the unbroken run of valid frames from the start


class CacheReader:
    """A run's cache folder."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        path = self.folder / MANIFEST
        if not path.is_file():
            raise CacheError(f"{self.folder}: not a tallow cache (no {MANIFEST})")
        try:
            self.manifest = Manifest.from_json(json.loads(path.read_text()))
        except CacheVersionError as exc:
            if exc.newer:
                fix = "read it with the tallow that wrote it (or a newer one)"
            else:
                shot = f"{exc.shot}.toml" if isinstance(exc.shot, str) else "SHOT.toml"
                fix = f"make it again with this tallow: tallow run {shot} --out {self.folder.parent} --overwrite"
            raise CacheVersionError(exc.version, f"{path}: {exc.problem}; {fix}", exc.shot, exc.newer) from None
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise CacheError(f"{path}: malformed manifest ({exc})") from None

    def frames(self) -> list[int]:
        """Frames that have a file (temp files of an interrupted write are never listed); not validated."""
        out = []
        for p in self.folder.iterdir():
            m = FRAME_PATTERN.match(p.name)
            if m:
                out.append(int(m.group(1)))
        return sorted(out)

    def path(self, frame: int) -> Path:
        return self.folder / frame_filename(frame)

    def frame(self, frame: int, *, validate: bool = True) -> Frame:
        """The frame, validated against the manifest (`Frame.validate`) unless `validate` is False."""
        path = self.path(frame)
        if not path.is_file():
            m = self.manifest
            raise MissingFrame(
                path, frame, f"not in the cache (the run covers {m.frame_start}-{m.frame_end}, status {m.status})"
            )
        f = Frame(path, self.manifest, frame)
        if validate:
            try:
                f.validate()
            except BaseException:
                f.close()
                raise
        return f

    def check(self, frame: int) -> FrameError | None:
        """The frame's problem (missing or damaged), or None when it is valid."""
        try:
            self.frame(frame).close()
        except FrameError as exc:
            return exc
        return None

    def scan(self) -> CacheScan:
        """Validate every frame on disk."""
        on_disk = self.frames()
        scan = CacheScan(on_disk)
        for f in on_disk:
            problem = self.check(f)
            if problem is None:
                scan.valid.append(f)
            else:
                scan.damaged[f] = problem.problem
        start = self.manifest.frame_start
        if on_disk:
            present = set(on_disk)
            scan.missing = [f for f in range(start, on_disk[-1] + 1) if f not in present]
        scan.last_valid = self._unbroken(set(scan.valid))
        return scan

    def _unbroken(self, valid: set[int]) -> int | None:
        f = self.manifest.frame_start
        if f not in valid:
            return None
        while f + 1 in valid and f + 1 <= self.manifest.frame_end:
            f += 1
        return f

    def last_complete_frame(self) -> int | None:
        """The last frame of the unbroken run of valid frames from the start; None if none.

        A missing or damaged frame ends the run: a resume restarts after the last good frame
        before it. Stops checking at the first bad frame.
        """
        f = self.manifest.frame_start
        if self.check(f) is not None:
            return None
        while f + 1 <= self.manifest.frame_end and self.check(f + 1) is None:
            f += 1
        return f

    def require(self, frames: list[int]) -> list[int]:
        """`frames`, each validated, for a stage that needs them all (render, export).

        The first missing or damaged frame raises its `FrameError`, the others named in its message,
        so that the stage fails before it writes anything."""
        problems = [(f, p) for f in frames if (p := self.check(f)) is not None]
        if not problems:
            return list(frames)
        first = problems[0][1]
        text = first.problem
        if len(problems) > 1:
            others = ", ".join(
                f"{f} ({'missing' if isinstance(p, MissingFrame) else 'damaged'})" for f, p in problems[1:6]
            )
            text += f"; also unusable: {others}{' ...' if len(problems) > 6 else ''}"
        text += (
            "; simulate it again (tallow run --resume rewrites from the last valid frame) or choose --frames without it"
        )
        raise type(first)(first.path, first.frame, text)

    def read(self, frame: int, names: list[str] | None = None) -> dict[str, np.ndarray]:
        with self.frame(frame) as f:
            return f.arrays(names)
