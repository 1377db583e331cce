"""The report of a comparison: `index.html` (a person's), `report.json` and `junit.xml` (CI's), and
per member a contact sheet of the new frames with the frames that warn or fail marked.

The page names only files in the report folder (relative paths), so the folder can be moved or
archived by CI as it is. A small script on the page logs a console error for any picture that does
not load (the suite's browser test looks for it).
"""

from __future__ import annotations

import html
import io
import json
import math
import time
from pathlib import Path
from xml.etree import ElementTree as ET

from pipeline.cache import atomic_write_bytes

from .core import Comparison, MemberResult
from .metrics import FAIL, PASS, WARN

COLOURS = {PASS: (60, 170, 90), WARN: (235, 160, 20), FAIL: (220, 40, 40)}
SHEET_COLUMNS = 10
KINDS = ("reference", "new", "difference", "flip")
CAPTIONS = {
    "reference": "reference",
    "new": "new",
    "difference": "difference (largest channel): black 0, white the frame's largest",
    "flip": "FLIP error (magma: black 0, yellow 1)",
}


def write_report(result: Comparison, report_dir: Path, command: str, version: str) -> dict[str, Path]:
    report_dir = Path(report_dir)
    report_dir.mkdir(parents=True, exist_ok=True)
    for m in result.members:
        m.sheet = _contact_sheet(m, report_dir)
    doc = to_json(result, command, version)
    paths = {
        "json": report_dir / "report.json",
        "junit": report_dir / "junit.xml",
        "html": report_dir / "index.html",
    }
    atomic_write_bytes(paths["json"], (json.dumps(doc, indent=2) + "\n").encode())
    atomic_write_bytes(paths["junit"], junit(result))
    atomic_write_bytes(paths["html"], page(result, command, version).encode())
    return paths


def to_json(result: Comparison, command: str, version: str) -> dict:
    return {
        "tool": f"tallow {version}",
        "command": command,
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "status": result.status,
        "exit_status": result.exit_status,
        "seconds": round(result.seconds, 3),
        "jobs": result.jobs,
        "thresholds": result.thresholds.to_json(),
        "summary": {s: sum(m.count(s) for m in result.members) for s in (PASS, WARN, FAIL)},
        "members": [
            {
                "member": m.label,
                "shot": m.shot,
                "new": str(m.new),
                "reference": str(m.reference),
                "new_shot_hash": m.new_hash,
                "reference_shot_hash": m.reference_hash,
                "status": m.status,
                "first_failing_frame": next((f.frame for f in m.frames if f.status == FAIL), None),
                "contact_sheet": m.sheet,
                "frames": [f.to_json() for f in m.frames],
            }
            for m in result.members
        ],
    }


def junit(result: Comparison) -> bytes:
    """One test suite per member, one test case per frame; a failing frame is a <failure>, a
    warning goes into the case's <system-out> (JUnit has no warning state)."""
    total = sum(len(m.frames) for m in result.members)
    fails = sum(m.count(FAIL) for m in result.members)
    root = ET.Element(
        "testsuites", name="tallow compare", tests=str(total), failures=str(fails), time=f"{result.seconds:.3f}"
    )
    for m in result.members:
        suite = ET.SubElement(
            root,
            "testsuite",
            name=f"compare {m.label}",
            tests=str(len(m.frames)),
            failures=str(m.count(FAIL)),
            errors="0",
            skipped="0",
        )
        for f in m.frames:
            case = ET.SubElement(suite, "testcase", classname=f"tallow.compare.{m.label}", name=f"frame {f.frame}")
            if f.status == FAIL:
                failure = ET.SubElement(case, "failure", message="; ".join(f.reasons), type="RenderRegression")
                failure.text = "\n".join(f.reasons)
            elif f.status == WARN:
                ET.SubElement(case, "system-out").text = "warning: " + "; ".join(f.reasons)
    ET.indent(root)
    return ET.tostring(root, encoding="utf-8", xml_declaration=True)


# ---------------------------------------------------------------- contact sheet
def _contact_sheet(m: MemberResult, report_dir: Path) -> str | None:
    from PIL import Image, ImageDraw

    thumbs = [(f.frame, f.status, f.thumb) for f in m.frames if f.thumb is not None]
    if not thumbs:
        return None
    tw, th = thumbs[0][2].shape[1], thumbs[0][2].shape[0]
    band = 14
    cols = min(SHEET_COLUMNS, len(thumbs))
    rows = math.ceil(len(thumbs) / cols)
    sheet = Image.new("RGB", (cols * tw, rows * (th + band)), (20, 20, 24))
    draw = ImageDraw.Draw(sheet)
    for i, (frame, status, pixels) in enumerate(thumbs):
        x, y = (i % cols) * tw, (i // cols) * (th + band)
        sheet.paste(Image.fromarray(pixels[..., :3]), (x, y))
        colour = COLOURS[status]
        draw.rectangle([x, y + th, x + tw - 1, y + th + band - 1], fill=colour if status != PASS else (20, 20, 24))
        draw.text((x + 3, y + th + 1), f"{frame} {status.upper() if status != PASS else ''}", fill=(255, 255, 255))
        if status != PASS:
            for k in range(3):  # a frame that warns or fails: a border in its colour
                draw.rectangle([x + k, y + k, x + tw - 1 - k, y + th - 1 - k], outline=colour)
    rel = f"images/{_slug(m.label)}/contact_sheet.png"
    buf = io.BytesIO()
    sheet.save(buf, format="PNG")
    (report_dir / rel).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(report_dir / rel, buf.getvalue())
    return rel


def _slug(label: str) -> str:
    return "".join(c if c.isalnum() or c in "._=,+-" else "_" for c in label) or "frames"


# ---------------------------------------------------------------- the page
def _fmt(value: float | None, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, float) and math.isinf(value):
        return "∞"
    return f"{value:.{digits}f}"


CSS = """
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;background:#fafafa;color:#222}
h1{margin:0 0 .2em} .meta{color:#666;font-size:12px}
.badge{display:inline-block;padding:1px 8px;border-radius:9px;color:#fff;font-weight:600}
.badge.pass{background:#3caa5a}.badge.warn{background:#eba014}.badge.fail{background:#dc2828}
table{border-collapse:collapse;margin:.6em 0;font-size:12px}
td,th{border:1px solid #ddd;padding:2px 6px;text-align:right;white-space:nowrap} th{background:#eee}
td.l,th.l{text-align:left} td.warn{color:#a86b00} td.fail{color:#b00}
tr.fail td{background:#fde8e8} tr.warn td{background:#fdf3e0}
.frame{margin:1em 0;padding:.5em;border-left:4px solid #ccc;background:#fff}
.frame.fail{border-color:#dc2828}.frame.warn{border-color:#eba014}
.pics{display:grid;grid-template-columns:repeat(4,minmax(0,1fr));gap:8px;max-width:1400px} figure{margin:0} figcaption{font-size:11px;color:#555}
.pics img{width:100%;height:auto;image-rendering:pixelated;border:1px solid #ccc}
td small{color:#777}
img.sheet{max-width:100%;border:1px solid #ccc} .wide{overflow-x:auto}
"""

SCRIPT = """
window.addEventListener('load', function () {
  var broken = [];
  document.querySelectorAll('img').forEach(function (img) {
    if (!img.complete || img.naturalWidth === 0) { broken.push(img.getAttribute('src')); }
  });
  broken.forEach(function (src) { console.error('tallow compare report: image did not load: ' + src); });
  document.documentElement.setAttribute('data-images', document.images.length + ' loaded ' +
    (document.images.length - broken.length));
});
"""


def page(result: Comparison, command: str, version: str) -> str:
    e = html.escape
    t = result.thresholds
    counts = {s: sum(m.count(s) for m in result.members) for s in (PASS, WARN, FAIL)}
    out = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>tallow compare: {e(result.status)}</title><style>{CSS}</style><script>{SCRIPT}</script></head><body>",
        f"<h1>tallow compare <span class='badge {result.status}'>{result.status.upper()}</span></h1>",
        f"<p class='meta'>{e(command)}<br>tallow {e(version)}, {time.strftime('%Y-%m-%d %H:%M:%S')}, "
        f"{result.seconds:.1f} s on {result.jobs} process(es)</p>",
        f"<p>Frames: {counts[PASS]} pass, {counts[WARN]} warn, {counts[FAIL]} fail. Thresholds: mean FLIP warn &gt; "
        f"{t.flip_warn:g}, fail &gt; {t.flip_fail:g}; a pixel differs beyond {t.pixel_threshold:g} (display values "
        f"0..1); share of such pixels warn &gt; {100 * t.over_warn:g} %, fail &gt; {100 * t.over_fail:g} %"
        + (f"; largest difference fail &gt; {t.max_fail:g}" if t.max_fail is not None else "")
        + ".</p>",
    ]
    if len(result.members) > 1:
        out.append(
            "<table><tr><th class='l'>member</th><th>status</th><th>pass</th><th>warn</th><th>fail</th>"
            "<th>first failing frame</th></tr>"
        )
        for m in result.members:
            first = next((f.frame for f in m.frames if f.status == FAIL), "–")
            out.append(
                f"<tr class='{m.status}'><td class='l'><a href='#m-{e(_slug(m.label))}'>{e(m.label)}</a></td>"
                f"<td><span class='badge {m.status}'>{m.status}</span></td><td>{m.count(PASS)}</td>"
                f"<td>{m.count(WARN)}</td><td>{m.count(FAIL)}</td><td>{first}</td></tr>"
            )
        out.append("</table>")
    for m in result.members:
        out.append(_member_section(m))
    out.append("</body></html>\n")
    return "\n".join(out)


def _member_section(m: MemberResult) -> str:
    e = html.escape
    aovs = sorted({a for f in m.frames for a in f.aovs})
    hashes = ""
    if m.new_hash or m.reference_hash:
        same = "the same shot version" if m.new_hash == m.reference_hash else "shot versions differ"
        hashes = f" Shot hash new {e(str(m.new_hash)[:12])}, reference {e(str(m.reference_hash)[:12])} ({same})."
    out = [
        f"<h2 id='m-{e(_slug(m.label))}'>{e(m.label)} <span class='badge {m.status}'>{m.status}</span></h2>",
        f"<p class='meta'>new {e(str(m.new))}<br>reference {e(str(m.reference))}.{hashes}</p>",
    ]
    if m.sheet:
        out.append(f"<p><img class='sheet' src='{e(m.sheet)}' alt='contact sheet of {e(m.label)}'></p>")
    head = "".join(f"<th>{e(a)}<br><small>RMSE · PSNR dB · max · over %</small></th>" for a in aovs)
    out.append(f"<div class='wide'><table><tr><th>frame</th><th>status</th><th>FLIP</th>{head}</tr>")
    for f in m.frames:
        cells = ""
        for a in aovs:
            p = f.aovs.get(a)
            st = f.aov_status.get(a, PASS)
            cells += (
                f"<td class='{st}'>{_fmt(p.rmse)} · {_fmt(p.psnr, 1)} · {_fmt(p.max, 3)} · {_fmt(100 * p.over, 3)}</td>"
                if p
                else "<td></td>"
            )
        link = f"<a href='#f-{e(_slug(m.label))}-{f.frame}'>{f.frame}</a>" if f.images else str(f.frame)
        out.append(f"<tr class='{f.status}'><td>{link}</td><td>{f.status}</td><td>{_fmt(f.flip, 5)}</td>{cells}</tr>")
    out.append("</table></div>")
    for f in m.frames:
        if not f.images:
            continue
        out.append(f"<div class='frame {f.status}' id='f-{e(_slug(m.label))}-{f.frame}'>")
        out.append(f"<h3>frame {f.frame} <span class='badge {f.status}'>{f.status}</span></h3><ul>")
        out.extend(f"<li>{e(r)}</li>" for r in f.reasons)
        out.append("</ul><div class='pics'>")
        for kind in KINDS:
            if kind in f.images:
                out.append(
                    f"<figure><a href='{e(f.images[kind])}'><img src='{e(f.images[kind])}' alt='{kind} {f.frame}'></a>"
                    f"<figcaption>{e(CAPTIONS[kind])}</figcaption></figure>"
                )
        out.append("</div></div>")
    return "\n".join(out)


def summary_lines(result: Comparison) -> list[str]:
    """What the command prints: one line per member, one per frame that warns or fails."""
    lines = []
    for m in result.members:
        lines.append(
            f"{m.status:<4}  {m.label}: {m.count(PASS)} pass, {m.count(WARN)} warn, {m.count(FAIL)} fail "
            f"of {len(m.frames)} frames"
        )
        for f in m.frames:
            if f.status != PASS:
                lines.append(f"  {f.status:<4} frame {f.frame}: " + "; ".join(f.reasons))
    return lines


__all__ = ["write_report", "to_json", "junit", "page", "summary_lines"]
