"""Shared fixtures for the map I/O tests."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path("/work/shared/data")


@pytest.fixture(scope="session")
def data_dir() -> Path:
    if not DATA.is_dir():
        pytest.skip("reference data /work/shared/data is not present")
    return DATA
