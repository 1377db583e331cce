"""The cache contract (numpy and the standard library only)."""

from .errors import (
    AttributeMismatch,
    CacheError,
    CacheVersionError,
    DamagedFrame,
    FrameError,
    FrameVersionMismatch,
    MisplacedFrame,
    MissingFrame,
    NonFiniteFrame,
    UnreadableFrame,
    WriteFailed,
    free_space,
)
from .reader import CacheReader, CacheScan, Frame
from .schema import (
    CORE_ATTRIBUTES,
    KNOWN_ATTRIBUTES,
    MANIFEST,
    OLDEST_READABLE,
    PHASES,
    SCHEMA_VERSION,
    Attribute,
    Manifest,
    frame_filename,
)
from .writer import CacheWriter, atomic_write_bytes

__all__ = [
    "Attribute",
    "AttributeMismatch",
    "CORE_ATTRIBUTES",
    "CacheError",
    "CacheVersionError",
    "CacheReader",
    "CacheScan",
    "CacheWriter",
    "DamagedFrame",
    "Frame",
    "FrameError",
    "FrameVersionMismatch",
    "KNOWN_ATTRIBUTES",
    "MANIFEST",
    "Manifest",
    "MisplacedFrame",
    "MissingFrame",
    "NonFiniteFrame",
    "OLDEST_READABLE",
    "PHASES",
    "SCHEMA_VERSION",
    "UnreadableFrame",
    "WriteFailed",
    "atomic_write_bytes",
    "frame_filename",
    "free_space",
]
