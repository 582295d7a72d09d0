"""Fixtures for the vehicle_sim tests (helpers live in support.py)."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from tests.vehicle_sim.support import Gcs, SimProcess


@pytest.fixture
def start_sim() -> Iterator[Callable[..., SimProcess]]:
    """Factory: start_sim(*args) starts a simulator; every one is stopped at teardown."""
    started: list[SimProcess] = []

    def start(*args: str) -> SimProcess:
        sim = SimProcess(list(args))
        started.append(sim)
        return sim

    yield start
    for sim in started:
        sim.stop()


@pytest.fixture
def gcs_factory() -> Iterator[Callable[..., Gcs]]:
    made: list[Gcs] = []

    def make(url: str, **kw: object) -> Gcs:
        g = Gcs(url, **kw)  # type: ignore[arg-type]
        made.append(g)
        return g

    yield make
    for g in made:
        g.close()
