"""Headless Chromium for tests that must look at a page: Debian's ``chromium`` package, or a skip with the reason."""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)


def chromium_path() -> str:
    """Path of the chromium binary; skips the calling test when Debian's ``chromium`` is not installed."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("headless browser not available: install Debian's chromium (apt-get install chromium)")
    return exe


def screenshot(url: str, out_png: Path, size: tuple[int, int] = (1000, 800), wait_ms: int = 3000) -> Path:
    """Render ``url`` (http:// or file://) in headless Chromium and save a PNG of the viewport to ``out_png``."""
    exe = chromium_path()
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            exe,
            *CHROMIUM_FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={size[0]},{size[1]}",
            f"--virtual-time-budget={wait_ms}",
            f"--screenshot={out_png}",
            url,
        ]
        subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    if not out_png.is_file():
        raise AssertionError(f"chromium wrote no screenshot of {url}")
    return out_png


def dump_dom(url: str, wait_ms: int = 3000) -> str:
    """The page's DOM after its scripts ran (headless Chromium ``--dump-dom``), as HTML text."""
    exe = chromium_path()
    with tempfile.TemporaryDirectory() as profile:
        flags = [f"--user-data-dir={profile}", f"--virtual-time-budget={wait_ms}", "--dump-dom"]
        cmd = [exe, *CHROMIUM_FLAGS, *flags, url]
        done = subprocess.run(cmd, check=True, capture_output=True, timeout=120, text=True)
    return done.stdout
