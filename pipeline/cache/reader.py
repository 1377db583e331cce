"""Cache reads: lazy per-attribute, never unpickles, knows nothing of the solver."""

from __future__ import annotations

import json
import zipfile
from functools import cached_property
from pathlib import Path

import numpy as np

from .errors import CacheError
from .schema import FRAME_PATTERN, MANIFEST, META_KEY, Manifest, frame_filename


class Frame:
    """One frame file. Attributes are read on first access; object arrays are refused."""

    def __init__(self, path: Path, manifest: Manifest):
        self.path = path
        self.manifest = manifest
        try:
            self._npz = np.load(path, allow_pickle=False)
        except (OSError, ValueError, zipfile.BadZipFile) as exc:
            raise CacheError(f"{path}: not a readable frame ({exc})") from None
        self._cache: dict[str, np.ndarray] = {}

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

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self._cache:
            if name not in self:
                raise KeyError(f"{self.path.name}: no attribute {name!r} (has {self.names})")
            try:
                arr = self._npz[name]
            except ValueError as exc:  # object arrays need pickle: refused
                raise CacheError(f"{self.path}: attribute {name!r} refused: {exc}") from None
            try:
                self.manifest.attribute(name).check(arr, self.count)
            except KeyError:
                raise CacheError(f"{self.path}: attribute {name!r} is not in the manifest") from None
            except ValueError as exc:
                raise CacheError(f"{self.path}: {exc}") from None
            self._cache[name] = arr
        return self._cache[name]

    @cached_property
    def count(self) -> int:
        arr = self._npz["id"]
        if arr.dtype == object:
            raise CacheError(f"{self.path}: object arrays refused")
        return int(arr.shape[0])

    @cached_property
    def meta(self) -> dict:
        return json.loads(bytes(self._npz[META_KEY]).decode()) if META_KEY in self._npz.files else {}

    def arrays(self, names: list[str] | None = None) -> dict[str, np.ndarray]:
        return {n: self[n] for n in (names or self.names)}


class CacheReader:
    """A run's cache folder."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        path = self.folder / MANIFEST
        if not path.is_file():
            raise CacheError(f"{self.folder}: not a tallow cache (no {MANIFEST})")
        try:
            self.manifest = Manifest.from_json(json.loads(path.read_text()))
        except (ValueError, KeyError, TypeError) as exc:
            raise CacheError(f"{path}: malformed manifest ({exc})") from None

    def frames(self) -> list[int]:
        """Frames whose files are complete (temp files of an interrupted write are never listed)."""
        out = []
        for p in self.folder.iterdir():
            m = FRAME_PATTERN.match(p.name)
            if m:
                out.append(int(m.group(1)))
        return sorted(out)

    def last_complete_frame(self) -> int | None:
        """The last frame of the unbroken run of frames from the start; None if none."""
        have = set(self.frames())
        f = self.manifest.frame_start
        if f not in have:
            return None
        while f + 1 in have and f + 1 <= self.manifest.frame_end:
            f += 1
        return f

    def frame(self, frame: int) -> Frame:
        path = self.folder / frame_filename(frame)
        if not path.is_file():
            raise CacheError(f"{self.folder}: no frame {frame} (have {self.frames()[:3]}...)")
        return Frame(path, self.manifest)

    def read(self, frame: int, names: list[str] | None = None) -> dict[str, np.ndarray]:
        with self.frame(frame) as f:
            return f.arrays(names)
