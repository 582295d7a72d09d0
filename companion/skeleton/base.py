"""The skeletonizer protocol and the registry of implementations."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

from companion.errors import InputError

__all__ = [
    "Skeletonizer",
    "register_skeletonizer",
    "get_skeletonizer",
    "skeletonizer_names",
    "check_free_mask",
]


@runtime_checkable
class Skeletonizer(Protocol):
    """Turns free space into its skeleton.

    ``skeletonize(free)`` takes a bool array (H, W), True = free, and returns a bool array (H, W),
    True = skeleton cell. Every skeleton cell is a free cell.
    """

    name: str

    def skeletonize(self, free: np.ndarray) -> np.ndarray: ...


_REGISTRY: dict[str, Callable[[], Skeletonizer]] = {}


def register_skeletonizer(name: str, factory: Callable[[], Skeletonizer]) -> None:
    """Make ``get_skeletonizer(name)`` build one with ``factory()``."""
    _REGISTRY[name] = factory


def get_skeletonizer(name: str) -> Skeletonizer:
    """A skeletonizer by registry name, e.g. ``"zhang-suen"``, ``"medial-axis"``, ``"skelunet"``."""
    factory = _REGISTRY.get(name)
    if factory is None:
        raise InputError(f"unknown skeletonizer {name!r}; known: {', '.join(sorted(_REGISTRY))}")
    return factory()


def skeletonizer_names() -> list[str]:
    return sorted(_REGISTRY)


def check_free_mask(free: np.ndarray) -> np.ndarray:
    """Validate a free-space mask: 2-D, non-empty, bool or 0/1; returns it as bool."""
    arr = np.asarray(free)
    if arr.ndim != 2 or arr.size == 0:
        raise InputError(f"a free-space mask must be a non-empty 2-D array, got shape {arr.shape}")
    if arr.dtype != np.bool_:
        if not np.isin(arr, (0, 1)).all():
            raise InputError("a free-space mask must be binary (bool or 0/1)")
        arr = arr.astype(bool)
    return arr
