"""Debian's chromium driven by Playwright for the tests that look at what a user sees (the report's
pages, the recordings' opening views): the binary, its flags, and one module-scoped ``browser``."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
]


def need(tool_missing: list[str]) -> None:
    """Skip with a clear message outside CI; in CI a missing tool is a failure (.ci/run installs them)."""
    if tool_missing:
        message = "the browser/PDF test needs " + ", ".join(tool_missing)
        if os.environ.get("CI"):
            pytest.fail(message + " (.ci/run installs them)")
        pytest.skip(message + ": apt-get install chromium poppler-utils; pip install playwright")


@pytest.fixture(scope="module")
def browser():
    """A headless chromium for the module's tests (a plugin of tests/conftest.py: every module has it)."""
    missing = [] if CHROMIUM.is_file() else [str(CHROMIUM)]
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        missing.append("the playwright Python package")
    need(missing)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()
