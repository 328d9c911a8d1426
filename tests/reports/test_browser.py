"""The paper example's report in headless Chromium: it renders, and logs nothing.

Chromium runs with every name lookup mapped to NOTFOUND, so a reference to anything
outside the file would show up as a console error ("Failed to load resource").
Skipped only when no Chromium binary exists (``.ci/run`` installs Debian's).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.e2e

_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
          "--disable-background-networking", "--disable-component-update", "--disable-sync",
          "--hide-scrollbars", "--host-resolver-rules=MAP * ~NOTFOUND", "--enable-logging=stderr", "--v=0"]


def chromium_run(binary: str, page: Path, profile: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([binary, *_FLAGS, f"--user-data-dir={profile}", *extra, page.resolve().as_uri()],
                          capture_output=True, text=True, timeout=180)


def console_lines(stderr: str) -> list[str]:
    """Messages the page wrote to the console (errors, uncaught exceptions, failed loads)."""
    return [line for line in stderr.splitlines() if ":CONSOLE" in line or "Uncaught" in line]


def screenshot_stats(png: Path) -> tuple[float, float]:
    """(grey-level standard deviation, fraction of pixels that are not white)."""
    from matplotlib.image import imread

    img = imread(png)[..., :3]
    grey = img @ np.array([0.299, 0.587, 0.114])
    return float(grey.std()), float(np.mean(grey < 0.95))


def test_console_detection_catches_a_broken_page(chromium, tmp_path):
    """The check below can fail: a page with a script error and a remote image is caught."""
    page = tmp_path / "broken.html"
    page.write_text('<!DOCTYPE html><html><body><img src="https://example.invalid/x.png">'
                    "<script>undefinedFunction();</script></body></html>", encoding="utf-8")
    res = chromium_run(chromium, page, tmp_path / "profile", "--dump-dom")
    lines = console_lines(res.stderr)
    assert any("Uncaught ReferenceError" in line for line in lines), res.stderr[-2000:]


def test_paper_report_renders_without_console_errors(chromium, paper_report, tmp_path):
    path, code, _seconds = paper_report
    assert code == 0
    shot = tmp_path / "paper_report.png"
    res = chromium_run(chromium, path, tmp_path / "profile1", f"--screenshot={shot}", "--window-size=1280,2000")
    assert shot.is_file(), res.stderr[-2000:]
    std, ink = screenshot_stats(shot)
    assert std > 0.05 and ink > 0.03, (std, ink)  # not a blank page
    assert console_lines(res.stderr) == []
    dom = chromium_run(chromium, path, tmp_path / "profile2", "--dump-dom")
    assert console_lines(dom.stderr) == []
    assert 'data-report-ready="1"' in dom.stdout  # the inline script ran to its end
    assert len(re.findall(r"<svg\b", dom.stdout)) == 4
