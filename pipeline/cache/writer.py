"""Atomic cache writes: the manifest first, each frame as temp file + rename, the manifest finalised last."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .errors import CacheError, WriteFailed
from .schema import FRAME_PATTERN, MANIFEST, META_KEY, SCHEMA_VERSION, Manifest, frame_filename


@contextmanager
def atomic_file(path: Path):
    """A binary file that appears at `path` whole (temp file, fsync, rename) or not at all.

    An OSError on the way (a full or read-only disk, no permission, a quota) leaves no temp file
    and the old file, if any, as it was, and is raised as `WriteFailed` naming `path` and the free
    space there."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise WriteFailed(path, exc) from None
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, WriteFailed):
            raise WriteFailed(path, exc) from None
        raise


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write `data` to `path` so that readers see the old file or the whole new one, never a part."""
    with atomic_file(path) as f:
        f.write(data)


class CacheWriter:
    """Writes one run's cache folder.

    A folder that already holds a run of a different shot hash is refused unless `overwrite`;
    `resume` keeps the frames of the same shot and continues after them.
    """

    def __init__(self, folder: str | Path, manifest: Manifest, *, overwrite: bool = False, resume: bool = False):
        self.folder = Path(folder)
        self.manifest = manifest
        existing = self.folder / MANIFEST
        if existing.exists():
            try:
                old = json.loads(existing.read_text())
                old_hash = old["shot"]["hash"]
            except (ValueError, KeyError) as exc:
                if not overwrite:
                    raise CacheError(f"{existing}: unreadable manifest ({exc}); pass overwrite to replace it") from None
                old_hash = None
            if old_hash != manifest.shot_hash and not overwrite:
                raise CacheError(
                    f"{self.folder}: holds a run of another shot version (hash {str(old_hash)[:12]}, this shot "
                    f"{manifest.shot_hash[:12]}); use --overwrite to replace it or choose another --out"
                )
            if not resume:
                self._clear()
        elif resume:
            raise CacheError(f"{self.folder}: nothing to resume (no {MANIFEST})")
        self.folder.mkdir(parents=True, exist_ok=True)
        self._write_manifest(manifest)

    def _clear(self) -> None:
        for p in self.folder.iterdir():
            if FRAME_PATTERN.match(p.name) or p.name == MANIFEST or p.name.endswith(".tmp"):
                p.unlink()

    def _write_manifest(self, manifest: Manifest) -> None:
        self.manifest = manifest
        atomic_write_bytes(self.folder / MANIFEST, json.dumps(manifest.to_json(), indent=2).encode())

    def write_frame(self, frame: int, arrays: dict[str, np.ndarray], meta: dict | None = None) -> Path:
        """Check every attribute against the contract, then write the frame atomically.

        The frame's metadata records its frame number and the shot hash beside `meta`, so that the
        reader can tell a frame file from another frame's or another run's."""
        if not self.manifest.frame_start <= frame <= self.manifest.frame_end:
            raise CacheError(
                f"frame {frame} outside the run's range {self.manifest.frame_start}..{self.manifest.frame_end}"
            )
        count = len(arrays["id"])
        names = {a.name for a in self.manifest.attributes}
        if set(arrays) != names:
            raise CacheError(f"frame {frame}: attributes {sorted(arrays)} differ from the manifest's {sorted(names)}")
        for attr in self.manifest.attributes:
            try:
                attr.check(np.asarray(arrays[attr.name]), count)
            except ValueError as exc:
                raise CacheError(f"frame {frame}: {exc}") from None
        meta = dict(meta or {})
        recorded = (("frame", frame), ("shot_hash", self.manifest.shot_hash), ("schema_version", SCHEMA_VERSION))
        for key, value in recorded:
            if meta.setdefault(key, value) != value:  # the reader checks both against the file's name and manifest
                raise CacheError(f"frame {frame}: meta {key!r} is {meta[key]!r}, expected {value!r}")
        payload = dict(arrays)
        payload[META_KEY] = np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8)
        path = self.folder / frame_filename(frame)
        with atomic_file(path) as f:
            np.savez(f, **payload)
        return path

    def drop_frames_after(self, frame: int) -> None:
        """Remove frames after `frame` (a resume restarts there)."""
        for p in self.folder.iterdir():
            m = FRAME_PATTERN.match(p.name)
            if m and int(m.group(1)) > frame:
                p.unlink()

    def finalize(self, status: str, stats: dict | None = None) -> None:
        from dataclasses import replace

        self._write_manifest(replace(self.manifest, status=status, stats=stats or {}))


def remove_cache(folder: str | Path) -> None:
    shutil.rmtree(folder, ignore_errors=True)
