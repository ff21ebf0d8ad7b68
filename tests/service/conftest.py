"""The page's tests' browser: one headless Chromium per test module (tests/browser.py)."""

from __future__ import annotations

import pytest

from browser import chromium


@pytest.fixture(scope="module")
def browser():
    yield from chromium()
