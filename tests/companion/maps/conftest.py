"""Shared fixtures for the map I/O tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.shared_data import SHARED_DATA

DATA = SHARED_DATA


@pytest.fixture(scope="session")
def data_dir() -> Path:
    assert DATA.is_dir(), f"reference data {DATA} is missing (shared/ must sit beside the checkout)"
    return DATA
