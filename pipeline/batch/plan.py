"""Shots x wedges -> members, each a validated shot with its own run folder, and its tasks.

A member whose shot does not validate (a wedge value the schema refuses, say) is kept with its
problem: it is reported as bad input and the others run. Nothing here writes anything.
"""

from __future__ import annotations

import itertools
import json
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..cache import CacheError, CacheReader
from ..errors import BadInput
from ..preflight import preflight
from ..shot import LoadedShot, ShotError, load_shot
from ..shot.overrides import Override, OverrideError, parse_override, split_values
from ..stages import STAGES, stage_enabled

CHUNKED = ("render", "vdb")  # stages that write one file per frame: split into frame chunks
_UNSAFE = re.compile(r"[^A-Za-z0-9._,=+-]")


@dataclass(frozen=True)
class Wedge:
    """`--wedge KEY=V1,V2,...`: one override per value."""

    key: str
    values: tuple[Override, ...]


def parse_wedge(text: str) -> Wedge:
    key, sep, values = text.partition("=")
    if not sep or not values.strip():
        raise OverrideError(f"{text!r}: expected KEY=V1,V2,... (e.g. terms.ghost.friction=0.2,0.5)")
    items = split_values(values)
    if any(not v for v in items):
        raise OverrideError(f"{key.strip()}: an empty value in {values!r}; expected V1,V2,...")
    return Wedge(key.strip(), tuple(parse_override(f"{key.strip()}={v}") for v in items))


def folder_label(values: tuple[Override, ...]) -> str:
    """A wedge member's folder name from its values: `terms.ghost.friction=0.3+objects.0.spacing=0.004`."""
    parts = []
    for ov in values:
        value = ov.value if isinstance(ov.value, str) else ov.text.partition("=")[2].replace(" ", "")
        parts.append(_UNSAFE.sub("_", ".".join(str(k) for k in ov.key) + "=" + str(value)))
    return "+".join(parts)


@dataclass(frozen=True)
class TaskSpec:
    """One task: a stage over a frame range of one member (what a worker needs; picklable)."""

    batch_id: str
    member: str  # display name, <shot>/<wedge label>
    shot_path: str
    overrides: tuple[Override, ...]
    shot_hash: str
    root: str  # the member's run folder
    kind: str  # simulate | render | usd | vdb | sheet
    frames: tuple[int, int]
    arch: str = "auto"
    overwrite: bool = False

    @property
    def name(self) -> str:
        if self.kind in CHUNKED:
            return f"{self.kind} {self.frames[0]}-{self.frames[1]}"
        return self.kind


@dataclass
class Member:
    """One shot x wedge combination."""

    shot_path: Path
    wedge: tuple[Override, ...]  # this member's wedge values (its label)
    overrides: tuple[Override, ...]  # --set, then the wedge values
    root: Path
    shot: LoadedShot | None = None
    problem: str | None = None  # bad input found while planning
    stages: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        return folder_label(self.wedge) if self.wedge else "-"

    @property
    def name(self) -> str:
        shot = self.shot.name if self.shot is not None else _raw_name(self.shot_path)
        return f"{shot}/{self.label}" if self.wedge else shot

    @property
    def frames(self) -> tuple[int, int] | None:
        return tuple(self.shot.spec.shot.frames) if self.shot is not None else None


def plan_members(
    shots: list[Path], sets: list[Override], wedges: list[Wedge], out: Path, stages: list[str], overwrite: bool
) -> list[Member]:
    """Every shot x every combination of wedge values, validated, with its run folder
    `<out>/<shot>/<label>` (`<out>/<shot>` without wedges) and the stages it runs."""
    combos = list(itertools.product(*(w.values for w in wedges))) if wedges else [()]
    members, folders = [], {}
    for path in shots:
        for combo in combos:
            member = Member(Path(path), tuple(combo), (*sets, *combo), Path())
            try:
                member.shot = load_shot(path, member.overrides)
            except ShotError as exc:
                member.problem = str(exc)
            shot_name = member.shot.name if member.shot is not None else _raw_name(Path(path))
            member.root = out / shot_name / member.label if combo else out / shot_name
            if member.problem is None:
                _check(member, stages, overwrite)
            key = member.root.resolve()
            if member.problem is None and key in folders:
                member.problem = f"{member.root}: the same run folder as {folders[key]} (a shot or wedge value twice?)"
            folders.setdefault(key, member.name)
            members.append(member)
    return members


def _raw_name(path: Path) -> str:
    """[shot].name of a shot that did not validate, as far as it can be read; else the file's stem."""
    try:
        name = tomllib.loads(path.read_text())["shot"]["name"]
    except (OSError, ValueError, KeyError, TypeError):
        return path.stem
    return name if isinstance(name, str) and name else path.stem


def _check(member: Member, stages: list[str], overwrite: bool) -> None:
    """What `tallow run` refuses before it writes, refused for this member alone."""
    shot = member.shot
    member.stages = [s for s in STAGES if s in stages and stage_enabled(shot, s)]
    try:
        if (member.root.exists() or member.root.is_symlink()) and not member.root.is_dir():
            raise BadInput(f"{member.root}: expected a folder, got a file")
        cache = member.root / "cache"
        if "simulate" in member.stages:
            preflight(shot)
            old = _cache_hash(cache)
            if old is not None and old != shot.hash and not overwrite:
                raise CacheError(
                    f"{cache}: holds a run of another shot version (hash {old[:12]}, this one {shot.hash[:12]}); "
                    "pass --overwrite to replace it or choose another --out"
                )
        elif member.stages:
            # a cache of this shot to read (CacheError when there is none); as for `tallow render`, the
            # name must match, not the hash: a render-only batch may change the look with --set
            reader = CacheReader(cache)
            if reader.manifest.shot_name != shot.name:
                raise CacheError(f"{cache}: a cache of shot {reader.manifest.shot_name!r}, not {shot.name!r}")
    except (ShotError, BadInput, CacheError) as exc:
        member.problem = str(exc)


def _cache_hash(cache: Path) -> str | None:
    try:
        return json.loads((cache / "manifest.json").read_text())["shot"]["hash"]
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError):
        return "unreadable"


def member_tasks(member: Member, batch_id: str, chunk: int, arch: str | None, overwrite: bool) -> list[TaskSpec]:
    """The member's tasks in the order they may start: simulate, the frame chunks, usd, the sheet."""
    shot = member.shot
    start, end = member.frames
    base = dict(
        batch_id=batch_id,
        member=member.name,
        shot_path=str(member.shot_path),
        overrides=member.overrides,
        shot_hash=shot.hash,
        root=str(member.root),
        arch=arch or shot.spec.shot.arch,
        overwrite=overwrite,
    )
    tasks = []
    for stage in member.stages:
        if stage in CHUNKED:
            for a in range(start, end + 1, chunk):
                tasks.append(TaskSpec(kind=stage, frames=(a, min(a + chunk - 1, end)), **base))
        else:
            tasks.append(TaskSpec(kind=stage, frames=(start, end), **base))
    if "render" in member.stages and shot.spec.render.output.preview == "contact_sheet" and shot.spec.render.output.png:
        tasks.append(TaskSpec(kind="sheet", frames=(start, end), **base))
    return tasks
