"""`tallow approve RUN --into DIR`: promote a run's frames to the reference, with a record.

Frames are copied member by member (a wedge's members keep their paths below DIR, as `tallow
compare` pairs them). A reference frame that exists with other content is never replaced unless
`replace` is given; identical files are left as they are. Every approval is appended to
`DIR/approved.json` (shot, shot hash, tallow version, date, the command, each file's SHA-256 and
what it replaced): earlier approvals stay in it. Everything is checked before anything is written.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from pipeline.cache import atomic_write_bytes
from pipeline.errors import BadInput

from .frames import FRAME_FILE, RECORD, discover, read_header


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def approve(run: Path, into: Path, *, replace: bool, command: str, version: str) -> dict:
    """Copy every frame of `run` into `into`; the approval's record (also appended to the file)."""
    run, into = Path(run), Path(into)
    sets = discover(run, "RUN")
    into_r = into.resolve()
    for fs in sets.values():
        if fs.folder.resolve() == into_r or into_r in fs.folder.resolve().parents:
            raise BadInput(f"--into {into}: inside the run's frames {fs.folder}")
    if into.exists() and not into.is_dir():
        raise BadInput(f"--into {into}: expected a folder, got a file")
    record_path = into / RECORD
    history = {"approvals": []}
    if record_path.exists():
        try:
            history = json.loads(record_path.read_text())
            assert isinstance(history.get("approvals"), list)
        except (OSError, ValueError, AssertionError, AttributeError) as exc:
            raise BadInput(f"{record_path}: unreadable approval record ({exc}); move it away to start afresh") from None
    problems, plan = [], []  # plan: (source, target, existed)
    members = {}
    for key, fs in sorted(sets.items()):
        if len(fs.shots) > 1:
            problems.append(f"{fs.folder}: frames of more than one shot: {', '.join(sorted(fs.shots))}")
        target_dir = into / key if key else into
        if target_dir.is_dir():
            theirs = {m["shot"] for p in target_dir.iterdir() if (m := FRAME_FILE.match(p.name))}
            other = theirs - fs.shots
            if other and not replace:
                problems.append(
                    f"{target_dir}: holds frames of shot {', '.join(sorted(other))}, these are of {fs.shot!r}; "
                    "pass --replace to add them beside"
                )
        files = {}
        for frame, paths in sorted(fs.frames.items()):
            for src in paths.values():
                try:
                    read_header(src)
                except ValueError as exc:
                    problems.append(f"frame {frame}: {src}: {exc}")
                    continue
                dst = target_dir / src.name
                digest = _sha256(src)
                files[src.name] = digest
                if dst.exists():
                    if _sha256(dst) == digest:
                        continue
                    if not replace:
                        problems.append(
                            f"frame {frame}: {dst} is an approved frame with other content; "
                            "pass --replace to replace it (the record keeps what it replaced)"
                        )
                        continue
                    plan.append((src, dst, _sha256(dst)))
                else:
                    plan.append((src, dst, None))
        members[key or "."] = {
            "shot": fs.shot,
            "shot_hash": fs.shot_hash(),
            "source": str(fs.folder.resolve()),
            "frames": sorted(fs.frames),
            "files": files,
        }
    if problems:
        from .frames import BadFrames

        raise BadFrames(problems)
    for src, dst, _ in plan:
        dst.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(dst, src.read_bytes())
    shots = sorted({m["shot"] for m in members.values()})
    entry = {
        "shot": shots[0] if len(shots) == 1 else shots,
        "shot_hash": next(iter(members.values()))["shot_hash"] if len(members) == 1 else None,
        "tallow_version": version,
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "command": command,
        "run": str(run.resolve()),
        "members": members,
        "written": [str(dst.relative_to(into)) for _, dst, _ in plan],
        "replaced": {str(dst.relative_to(into)): old for _, dst, old in plan if old is not None},
    }
    history["approvals"].append(entry)
    into.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(record_path, (json.dumps(history, indent=2) + "\n").encode())
    # a wedge member's folder gets the record of its own shot too (compare checks the shot it names)
    for key, m in members.items():
        if key != ".":
            sub = into / key / RECORD
            own = {"approvals": []}
            if sub.is_file():
                try:
                    own = json.loads(sub.read_text())
                except (OSError, ValueError):
                    pass
            own.setdefault("approvals", []).append(
                {**entry, "shot": m["shot"], "shot_hash": m["shot_hash"], "members": {".": m}}
            )
            atomic_write_bytes(sub, (json.dumps(own, indent=2) + "\n").encode())
    return entry
