"""Shared fixtures. Real data comes from one setting: REART_REAL_DATA (path to ../shared/real).

Where it is unset the real-data tests skip with a reason; with REART_REQUIRE_REAL_DATA=1 (CI)
a missing folder is an error instead, so those tests can never silently skip there.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest


def _real_root() -> Path | None:
    value = os.environ.get("REART_REAL_DATA", "")
    return Path(value).resolve() if value else None   # relative to where pytest runs


@pytest.fixture(scope="session")
def real_data() -> Path:
    """Root of the real test data (``../shared/real``)."""
    root = _real_root()
    required = os.environ.get("REART_REQUIRE_REAL_DATA") == "1"
    if root is None or not (root / "README.md").is_file():
        reason = ("REART_REAL_DATA is not set" if root is None
                  else f"REART_REAL_DATA={root} holds no real data (no README.md)")
        if required:
            pytest.fail(f"{reason}, but REART_REQUIRE_REAL_DATA=1", pytrace=False)
        pytest.skip(reason)
    return root
