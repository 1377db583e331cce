"""Cache errors: a cache that is missing, foreign, malformed or unsafe to read.

Every one is bad input (exit status 2), except `WriteFailed`: a file the run could not write (a
full or read-only disk, no permission, a quota), a failure during the run (exit status 1) whose
one-line message names the file and the free space where it was going. A frame that cannot be
used raises a `FrameError`
naming the file, the frame and what was expected:

    MissingFrame       no file for a frame the caller needs
    DamagedFrame       a file that is there but unusable, one of:
      UnreadableFrame    not a readable .npz (truncated, not a zip, a member that fails its CRC)
      MisplacedFrame     its own metadata says it is another frame (a copied or renamed file)
      AttributeMismatch  attributes, dtypes or shapes differ from the manifest's table
      NonFiniteFrame     a NaN or infinite position
      FrameVersionMismatch  its metadata names a cache format this code does not read
"""

from __future__ import annotations

import errno as _errno
import os
import shutil
from pathlib import Path

# what a write fails with when the disk, not the data, is at fault
DISK_ERRNOS = frozenset({_errno.ENOSPC, _errno.EROFS, _errno.EACCES, _errno.EPERM, _errno.EDQUOT, _errno.EFBIG})


def free_space(path: str | Path) -> str:
    """`12.3 MB free of 200 MB on /mnt/x` for the file system holding `path` (its nearest existing
    folder), from `shutil.disk_usage`; `free space unknown (why)` when even that fails."""
    p = Path(os.path.abspath(path))
    p = p if p.is_dir() else p.parent
    while not p.exists() and p != p.parent:
        p = p.parent
    try:
        usage = shutil.disk_usage(p)
    except OSError as exc:
        return f"free space unknown ({exc.strerror or exc})"
    return f"{_size(usage.free)} free of {_size(usage.total)} on {p}"


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n} B"


class WriteFailed(OSError):
    """A file that could not be written: `path`, the OSError's `errno` and its reason, the free
    space there. An OSError still (callers that catch those keep working); exit status 1."""

    def __init__(self, path: str | Path, exc: BaseException):
        self.path = Path(path)
        reason = (exc.strerror if isinstance(exc, OSError) else None) or str(exc) or type(exc).__name__
        code = getattr(exc, "errno", None)
        name = f" [{_errno.errorcode[code]}]" if isinstance(code, int) and code in _errno.errorcode else ""
        super().__init__(f"{self.path}: could not write it: {reason}{name}; {free_space(self.path)}")
        self.errno = code
        self.filename = str(self.path)

    def __str__(self) -> str:
        return self.args[0]


class CacheError(Exception):
    pass


class CacheVersionError(CacheError):
    """A cache (its manifest) in a format this code does not read: `version` as found, the `problem`
    in words (both versions named), `shot` the shot name when the manifest gives it, `newer` when a
    newer tallow wrote it."""

    def __init__(self, version, problem: str, shot: str | None = None, newer: bool = False):
        self.version, self.problem, self.shot, self.newer = version, problem, shot, newer
        super().__init__(problem)


class FrameError(CacheError):
    """One frame of a cache cannot be used: `path`, `frame` and the `problem` in words."""

    def __init__(self, path: Path, frame: int, problem: str):
        self.path, self.frame, self.problem = Path(path), frame, problem
        super().__init__(f"{path}: frame {frame}: {problem}")


class MissingFrame(FrameError):
    pass


class DamagedFrame(FrameError):
    pass


class UnreadableFrame(DamagedFrame):
    pass


class MisplacedFrame(DamagedFrame):
    pass


class AttributeMismatch(DamagedFrame):
    pass


class NonFiniteFrame(DamagedFrame):
    pass


class FrameVersionMismatch(DamagedFrame):
    """Its metadata names a cache format version this code does not read."""
