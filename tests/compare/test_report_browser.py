"""The HTML report in a real browser: headless Chromium (Debian's `chromium`, which `make system`
installs) loads the report of a failing comparison; every picture it names loads and decodes, and
the page logs nothing on the console (the page itself logs an error for a picture that does not
load: checked by removing one). A screenshot is left in out/compare-browser/report.png."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from PIL import Image

from .conftest import FRAMES, tallow

ROOT = Path(__file__).resolve().parents[2]
SCREENSHOT = ROOT / "out" / "compare-browser" / "report.png"


def missing(message: str):
    if os.environ.get("CI") == "true":
        pytest.fail(message)  # CI installs it (make system): a missing browser is a broken set-up
    pytest.skip(message)


def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        missing("chromium is missing: apt-get install chromium (make system does)")
    return exe


def browse(page: Path, profile: Path, *extra: str) -> subprocess.CompletedProcess:
    """Chromium, headless, on a file: its console to stderr, 5 s of virtual time to load."""
    cmd = [
        chromium(),
        "--headless=new",
        "--no-sandbox",  # root in CI
        "--disable-gpu",
        "--hide-scrollbars",
        f"--user-data-dir={profile}",
        "--enable-logging=stderr",
        "--v=0",
        "--virtual-time-budget=5000",
        *extra,
        page.as_uri(),
    ]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def console(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if ":CONSOLE" in line]


@pytest.fixture(scope="module")
def failing_report(shot_file, runs, tmp_path_factory) -> Path:
    """The report of the viscosity change (the first frame passes, the others fail)."""
    folder = tmp_path_factory.mktemp("report")
    args = ("--report", folder, "--jobs", "1", "--shot", shot_file)
    assert tallow("compare", runs["viscosity"], runs["reference"], *args) == 1
    return folder


def pictures(report: Path) -> int:
    """What the page should show: each member's contact sheet, 4 pictures per frame that warns or fails."""
    doc = json.loads((report / "report.json").read_text())
    return sum(1 + 4 * sum(f["status"] != "pass" for f in m["frames"]) for m in doc["members"])


def test_report_loads_in_chromium_with_every_image(failing_report, tmp_path):
    page = failing_report / "index.html"
    sources = re.findall(r"<img [^>]*src='([^']+)'", page.read_text())
    assert len(sources) == pictures(failing_report) == 1 + 4 * (len(FRAMES) - 1)
    for src in sources:  # exists and decodes
        with Image.open(failing_report / src) as im:
            im.load()
    dom = browse(page, tmp_path / "profile", "--dump-dom")
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert f'data-images="{len(sources)} loaded {len(sources)}"' in dom.stdout  # the page's own count
    assert "tallow compare" in dom.stdout and "frame 1002" in dom.stdout
    assert console(dom.stderr) == [], console(dom.stderr)
    SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
    shot = browse(page, tmp_path / "profile", "--window-size=1280,1400", f"--screenshot={SCREENSHOT}")
    assert shot.returncode == 0 and console(shot.stderr) == []
    with Image.open(SCREENSHOT) as im:
        assert im.size == (1280, 1400)


def test_a_missing_image_shows_on_the_console(failing_report, tmp_path):
    """The check above can fail: one picture removed from a copy of the report is reported."""
    copy = tmp_path / "copy"
    shutil.copytree(failing_report, copy)
    gone = next(copy.glob("images/*/1002.flip.png"))
    gone.unlink()
    dom = browse(copy / "index.html", tmp_path / "profile", "--dump-dom")
    errors = console(dom.stderr)
    assert len(errors) == 1 and "image did not load" in errors[0] and gone.name in errors[0], dom.stderr[-2000:]
    n = pictures(copy)
    assert f'data-images="{n} loaded {n - 1}"' in dom.stdout
