"""Shared fixtures.

Real data lives in ``../shared/data`` beside the repository (never copied into it). Tests that
need it take the ``shared_data`` fixture and are skipped, with the reason, when it is absent.
The location can be overridden with the ``GRIDMINER_SHARED_DATA`` environment variable.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("GRIDMINER_SHARED_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Path of the shared real-data folder; skips the test when it is missing."""
    if not (SHARED_DATA / "PROVENANCE.md").exists():
        pytest.skip(f"real data not found at {SHARED_DATA} (set GRIDMINER_SHARED_DATA)")
    return SHARED_DATA
