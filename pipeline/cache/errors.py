"""Cache errors: a cache that is missing, foreign, malformed or unsafe to read.

Every one is bad input (exit status 2). A frame that cannot be used raises a `FrameError`
naming the file, the frame and what was expected:

    MissingFrame       no file for a frame the caller needs
    DamagedFrame       a file that is there but unusable, one of:
      UnreadableFrame    not a readable .npz (truncated, not a zip, a member that fails its CRC)
      MisplacedFrame     its own metadata says it is another frame (a copied or renamed file)
      AttributeMismatch  attributes, dtypes or shapes differ from the manifest's table
      NonFiniteFrame     a NaN or infinite position
"""

from __future__ import annotations

from pathlib import Path


class CacheError(Exception):
    pass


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
