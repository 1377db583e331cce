"""Done records: when a render, export or sheet task's outputs are already complete.

The simulation goes by the cache's own rules (a cache of this shot hash whose unbroken run of
valid frames reaches the last frame is complete; otherwise it is resumed from there, as
`tallow run --resume` does). The other tasks write, after they succeed, a record
`<run>/logs/batch/<task>.json` with the shot hash, each input file's size and modification time
(the cache frames; the PNGs for a sheet) and the outputs they wrote. A task is skipped when its
record has this shot hash, its inputs are unchanged (a frame simulated again has a new
modification time) and every output is still there.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..cache import frame_filename
from ..cache.writer import atomic_write_bytes

RECORDS = Path("logs") / "batch"


def record_path(root: Path, kind: str, frames: tuple[int, int]) -> Path:
    return root / RECORDS / f"{kind}.{frames[0]}-{frames[1]}.json"


def fingerprint(paths: list[Path]) -> dict[str, list[int]]:
    out = {}
    for p in paths:
        st = p.stat()
        out[str(p)] = [st.st_size, st.st_mtime_ns]
    return out


def cache_inputs(root: Path, frames: tuple[int, int]) -> list[Path]:
    return [root / "cache" / frame_filename(f) for f in range(frames[0], frames[1] + 1)]


def is_done(path: Path, shot_hash: str, inputs: list[Path]) -> bool:
    try:
        record = json.loads(path.read_text())
        return (
            record["shot_hash"] == shot_hash
            and record["inputs"] == fingerprint(inputs)
            and all(Path(p).is_file() for p in record["outputs"])
        )
    except (OSError, ValueError, KeyError, TypeError):
        return False  # no record, or an input gone: not done


def write_record(path: Path, shot_hash: str, inputs: list[Path], outputs: list[Path]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    record = {"shot_hash": shot_hash, "inputs": fingerprint(inputs), "outputs": [str(p) for p in outputs]}
    atomic_write_bytes(path, json.dumps(record, indent=1).encode())
