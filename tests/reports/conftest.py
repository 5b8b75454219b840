"""Fixtures of the report tests: headless Chromium, installed from Debian's packages when missing."""

from __future__ import annotations

import pytest

from tests.reports.chromium import ensure_chromium


@pytest.fixture(scope="session")
def chromium() -> str:
    """The path of headless Chromium; `apt-get install chromium` first when it is missing and we are
    root; the test is skipped, with the reason, when neither works."""
    path, reason = ensure_chromium()
    if path is None:
        pytest.skip(f"headless Chromium unavailable: {reason}")
    return path
