"""Shared fixtures: the authors' benchmark files live in ../shared (skipped when absent)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

# GLOCAL_SHARED overrides the location (e.g. for a git worktree that is not beside ../shared)
SHARED_BENCHMARKS = Path(os.environ.get("GLOCAL_SHARED", Path(__file__).resolve().parents[1].parent / "shared")) / "benchmarks"


@pytest.fixture
def shared_benchmarks() -> Path:
    if not SHARED_BENCHMARKS.is_dir():
        pytest.skip("../shared/benchmarks is not present beside the checkout")
    return SHARED_BENCHMARKS
