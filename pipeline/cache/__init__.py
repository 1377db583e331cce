"""The cache contract (numpy and the standard library only)."""

from .errors import (
    AttributeMismatch,
    CacheError,
    DamagedFrame,
    FrameError,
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
    "CacheReader",
    "CacheScan",
    "CacheWriter",
    "DamagedFrame",
    "Frame",
    "FrameError",
    "KNOWN_ATTRIBUTES",
    "MANIFEST",
    "Manifest",
    "MisplacedFrame",
    "MissingFrame",
    "NonFiniteFrame",
    "PHASES",
    "SCHEMA_VERSION",
    "UnreadableFrame",
    "WriteFailed",
    "atomic_write_bytes",
    "frame_filename",
    "free_space",
]
