"""Browser tests (marker ``browser``): deselected by default, run by `.ci/run` with ``-m browser``.

They need Debian's chromium (``apt-get install chromium``; ``OATRACE_CHROMIUM`` names
another binary) and the Python ``playwright`` package (the ``browser`` extra), which drives
that chromium through ``executable_path`` and never downloads a browser of its own. Without
them the tests skip, saying which is missing; under CI=true a skip fails the run (the CI
installs both).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.browser._viewer import CHROMIUM_ARGS, chromium_path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "build" / "browser"
"""Screenshots and measured load times (not committed)."""


@pytest.fixture(scope="session")
def browser() -> Iterator[Any]:
    """Debian's chromium, headless, driven by playwright (one process for the session)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install -e '.[dev]')")
    exe = chromium_path()
    if exe is None:
        pytest.skip("no chromium found (apt-get install chromium, or set OATRACE_CHROMIUM)")
    OUT.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, headless=True, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()
