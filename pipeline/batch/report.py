"""The end of a batch: one summary row per member and a contact sheet across each shot's wedge."""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

from ..cache import CacheError, CacheReader
from ..cache.writer import atomic_write_bytes
from .driver import MemberRun
from .plan import Member

THUMB_WIDTH = 320
SHEET_COLUMNS = 6
LABEL_BAND = 16  # px of dark band under each label, so it reads over any frame


@dataclass(frozen=True)
class Row:
    member: str
    status: str  # done | skipped | failed | bad input | cancelled | not run
    detail: str
    wall_s: float
    frames: str
    folder: str

    def to_json(self) -> dict:
        return self.__dict__.copy()


def summarise(members: list[Member], runs: dict[str, MemberRun]) -> list[Row]:
    rows = []
    for m in members:
        if m.problem is not None:
            rows.append(Row(m.name, "bad input", m.problem, 0.0, "-", str(m.root)))
            continue
        run = runs[m.name]
        spans = [(r["start"], r["end"]) for r in run.results.values()]
        spans += [(f.start, f.end) for f in run.failures if f.start is not None]
        starts, ends = [a for a, _ in spans], [b for _, b in spans]
        wall = round(max(ends) - min(starts), 1) if starts else 0.0
        start, end = m.frames
        total = end - start + 1
        if run.failures:
            bad = all(f.bad_input for f in run.failures)
            status = "bad input" if bad else "failed"
            first = run.failures[0]
            detail = first.message + (f" (log {first.log_path})" if first.log_path else "")
            if run.not_run:
                detail += f"; not run: {', '.join(run.not_run)}"
        elif run.cancelled:
            status, detail = "cancelled", ", ".join(run.not_run)
        elif not run.results:
            status, detail = "not run", "no stage enabled"
        elif all(r["status"] == "skipped" for r in run.results.values()):
            status, detail = "skipped", "complete already"
        else:
            status, detail = "done", ", ".join(f"{k} {v['status']}" for k, v in run.results.items())
        if run.simulates:
            done = _complete_frames(m)
        else:
            done = sum(r["frames"] for k, r in run.results.items() if k.startswith(("render ", "vdb ")))
            done = min(done, total) if done else (total if run.results and not run.failures else 0)
        rows.append(Row(m.name, status, detail, wall, f"{done}/{total}", str(m.root)))
    return rows


def _complete_frames(m: Member) -> int:
    """Frames of the member's cache that are complete, by the cache's rules (the unbroken run of
    valid frames from the first; what --resume and a re-run of the batch start after)."""
    try:
        reader = CacheReader(m.root / "cache")
        if reader.manifest.shot_hash != m.shot.hash:
            return 0
        last = reader.last_complete_frame()
    except CacheError:
        return 0
    return 0 if last is None else last - m.frames[0] + 1


def format_table(rows: list[Row]) -> str:
    head = ("member", "status", "wall s", "frames", "folder")
    body = [(r.member, r.status, f"{r.wall_s:.1f}", r.frames, r.folder) for r in rows]
    widths = [max(len(x[i]) for x in (head, *body)) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(line, widths)).rstrip() for line in (head, *body)]
    for r in rows:
        if r.status not in ("done", "skipped"):
            lines.append(f"  {r.member}: {r.status}: {r.detail.splitlines()[0] if r.detail else ''}")
    return "\n".join(lines)


def wedge_sheet(members: list[Member], frame: int | None, out: Path) -> Path | None:
    """Frame `frame` (default: the shot's last) of each member that rendered it, side by side,
    each labelled with its wedge values; None when fewer than two members have it."""
    from PIL import Image, ImageDraw

    from render.output import frame_path  # pipeline.batch sits above render (the layer contract)

    picked = []
    for m in members:
        if m.shot is None:
            continue
        f = frame if frame is not None else m.frames[1]
        png = frame_path(m.root / "render", m.shot.name, f, "png")
        if png.is_file():
            picked.append((f"{m.label}  frame {f}", png))
    if len(picked) < 2:
        return None
    thumbs = []
    for label, png in picked:
        with Image.open(png) as im:
            w, h = im.size
            thumbs.append((label, im.convert("RGB").resize((THUMB_WIDTH, max(1, round(h * THUMB_WIDTH / w))))))
    th = max(im.height for _, im in thumbs)
    cols = min(SHEET_COLUMNS, len(thumbs))
    rows = math.ceil(len(thumbs) / cols)
    sheet = Image.new("RGB", (cols * THUMB_WIDTH, rows * (th + LABEL_BAND)), (0, 0, 0))
    draw = ImageDraw.Draw(sheet)
    for i, (label, im) in enumerate(thumbs):
        x, y = (i % cols) * THUMB_WIDTH, (i // cols) * (th + LABEL_BAND)
        sheet.paste(im, (x, y + LABEL_BAND))
        draw.text((x + 4, y + 2), label, fill=(255, 255, 255))
    buf = io.BytesIO()
    sheet.save(buf, format="PNG")
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out, buf.getvalue())
    return out
