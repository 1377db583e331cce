"""The cache contract (numpy and the standard library only)."""

from .errors import CacheError
from .reader import CacheReader, Frame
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
    "CORE_ATTRIBUTES",
    "CacheError",
    "CacheReader",
    "CacheWriter",
    "Frame",
    "KNOWN_ATTRIBUTES",
    "MANIFEST",
    "Manifest",
    "PHASES",
    "SCHEMA_VERSION",
    "atomic_write_bytes",
    "frame_filename",
]
