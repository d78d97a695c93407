"""Shared test fixtures: where ../shared is, and hypothesis settings."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"

settings.register_profile(
    "tipplan", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("tipplan")


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The sibling ../shared folder; skips the test when it is absent."""
    if not (SHARED / "docs" / "model.md").is_file():
        pytest.skip(f"../shared is absent ({SHARED}); it holds the real meshes and references")
    return SHARED
