"""The cache contract: manifest fields and the particle attribute table.

One folder per run:
    manifest.json               written first (status "running"), finalised last ("complete")
    particles.<frame:04d>.npz   one per frame, written atomically (temp file + rename)

Each frame file holds one array per attribute (leading axis = particle) plus `__meta__`, a uint8
array of UTF-8 JSON: the frame number, shot hash and cache format version (recorded by the writer;
caches written before it lack them), time = (frame - frame_start) / fps in s, and what the solver
adds (substeps, counters, restart state). Nothing is ever pickled. The reader checks every frame
against all of this.

Versions: the manifest's and each frame's `schema_version` is the cache format's, SCHEMA_VERSION
when written. A reader reads OLDEST_READABLE..SCHEMA_VERSION (an older format it can still read as
it is) and refuses a newer one naming both versions, or an older one with the command that makes
the cache again. Raise SCHEMA_VERSION when a change would mislead an older reader (an attribute's
meaning or unit, the layout); raise OLDEST_READABLE when this reader can no longer read an old one.
"""

from __future__ import annotations

import re
from dataclasses import asdict, dataclass

import numpy as np

from .errors import CacheVersionError

SCHEMA_VERSION = 1  # the cache format this code writes
OLDEST_READABLE = 1  # the oldest format it reads
MANIFEST = "manifest.json"
FRAME_PATTERN = re.compile(r"^particles\.(\d{4,})\.npz$")
META_KEY = "__meta__"


def frame_filename(frame: int) -> str:
    return f"particles.{frame:04d}.npz"


# phase codes stored in the `phase` attribute (documented in the manifest)
PHASES = {"solid": 0, "liquid": 1, "boundary": 2}


@dataclass(frozen=True)
class Attribute:
    name: str
    dtype: str  # numpy dtype string
    shape: tuple[int, ...]  # per-particle shape; () for scalars
    unit: str
    description: str

    def to_json(self) -> dict:
        d = asdict(self)
        d["shape"] = list(self.shape)
        return d

    @staticmethod
    def from_json(d: dict) -> Attribute:
        return Attribute(d["name"], d["dtype"], tuple(d["shape"]), d["unit"], d["description"])

    def check(self, array: np.ndarray, count: int) -> None:
        if array.dtype != np.dtype(self.dtype):
            raise ValueError(f"attribute {self.name!r}: dtype {array.dtype}, contract says {self.dtype}")
        if array.shape != (count, *self.shape):
            raise ValueError(f"attribute {self.name!r}: shape {array.shape}, contract says {(count, *self.shape)}")


# The attributes every stage may rely on. Terms add their own (declared in the manifest).
CORE_ATTRIBUTES: tuple[Attribute, ...] = (
    Attribute("id", "int64", (), "1", "stable particle id; split particles get new ids"),
    Attribute("position", "float32", (3,), "m", "position, Y up"),
    Attribute("velocity", "float32", (3,), "m/s", "velocity"),
    Attribute("mass", "float32", (), "kg", "particle mass"),
    Attribute("radius", "float32", (), "m", "particle radius (half the sampling spacing at its split level)"),
    Attribute("h", "float32", (), "m", "kernel support radius"),
    Attribute("density", "float32", (), "kg/m^3", "SPH density"),
    Attribute("temperature", "float32", (), "K", "temperature in kelvin"),
    Attribute("phase", "uint8", (), "1", "0 solid, 1 liquid, 2 boundary (collider/wall)"),
    Attribute("split_level", "uint8", (), "1", "times split (seed eq. 26-27)"),
    Attribute("object", "int16", (), "1", "index of the shot object or collider the particle came from"),
)

KNOWN_ATTRIBUTES = {a.name: a for a in CORE_ATTRIBUTES}


@dataclass(frozen=True)
class Manifest:
    shot_name: str
    shot_hash: str
    code_version: str
    fps: float
    frame_start: int
    frame_end: int
    attributes: tuple[Attribute, ...]
    solver: dict
    objects: list  # [{"name", "kind": object|collider, "material"}]
    units: dict = None  # filled by default_units()
    up_axis: str = "Y"
    schema_version: int = SCHEMA_VERSION
    status: str = "running"  # running | complete | failed
    stats: dict = None  # counters the run accumulates (removed mass, escaped particles, ...)
    # the flow-control curves as the run used them (resampled, projected nodes): [{"name", "kind":
    # "path" | "contour", "closed", "points": [[x, y, z], ...] (m), "ranges": {name: m}}]
    controls: list = None

    def to_json(self) -> dict:
        return {
            "schema_version": self.schema_version,
            "shot": {"name": self.shot_name, "hash": self.shot_hash},
            "code_version": self.code_version,
            "fps": self.fps,
            "frame_range": [self.frame_start, self.frame_end],
            "units": self.units or default_units(),
            "up_axis": self.up_axis,
            "phases": PHASES,
            "attributes": [a.to_json() for a in self.attributes],
            "objects": self.objects,
            "solver": self.solver,
            "status": self.status,
            "stats": self.stats or {},
            "controls": self.controls or [],
        }

    @staticmethod
    def from_json(d: dict) -> Manifest:
        """The manifest; `CacheVersionError` for a format this code does not read (see the module)."""
        version = d.get("schema_version") if isinstance(d, dict) else None
        problem = version_problem(version)
        if problem is not None:
            newer = isinstance(version, int) and not isinstance(version, bool) and version > SCHEMA_VERSION
            shot = d.get("shot") if isinstance(d, dict) else None
            raise CacheVersionError(version, problem, shot.get("name") if isinstance(shot, dict) else None, newer)
        return Manifest(
            schema_version=version,
            shot_name=d["shot"]["name"],
            shot_hash=d["shot"]["hash"],
            code_version=d["code_version"],
            fps=float(d["fps"]),
            frame_start=int(d["frame_range"][0]),
            frame_end=int(d["frame_range"][1]),
            attributes=tuple(Attribute.from_json(a) for a in d["attributes"]),
            solver=d["solver"],
            objects=d["objects"],
            units=d["units"],
            up_axis=d["up_axis"],
            status=d["status"],
            stats=d.get("stats", {}),
            controls=d.get("controls", []),
        )

    def attribute(self, name: str) -> Attribute:
        for a in self.attributes:
            if a.name == name:
                return a
        raise KeyError(name)


def version_problem(version) -> str | None:
    """What is wrong with a cache format version for this reader, or None when it reads it."""
    readable = (
        f"version {SCHEMA_VERSION}"
        if OLDEST_READABLE == SCHEMA_VERSION
        else f"versions {OLDEST_READABLE} to {SCHEMA_VERSION}"
    )
    if isinstance(version, bool) or not isinstance(version, int):
        return f"no cache format version (schema_version {version!r}); this tallow reads {readable}"
    if version > SCHEMA_VERSION:
        return f"cache format version {version} is newer than this tallow reads ({readable}): a newer tallow wrote it"
    if version < OLDEST_READABLE:
        return f"cache format version {version} is older than this tallow reads ({readable})"
    return None


def default_units() -> dict:
    return {"length": "m", "mass": "kg", "time": "s", "temperature": "K", "meters_per_unit": 1.0}
