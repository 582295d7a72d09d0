"""The project's exception hierarchy; the CLI maps each class to one line on stderr and an exit code."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import Any

__all__ = [
    "EXIT_OK",
    "EXIT_FAILURE",
    "EXIT_BAD_INPUT",
    "EXIT_NO_PATH",
    "EXIT_INTERRUPTED",
    "run_command",
    "SkelNavError",
    "InputError",
    "MapFormatError",
    "PlanningError",
    "NoPathError",
    "ModelError",
]


class SkelNavError(Exception):
    """Base of every error SkelNav raises on purpose."""


class InputError(SkelNavError, ValueError):
    """Bad user input: a point outside the map, a bad option value (CLI exit 2)."""


class MapFormatError(InputError):
    """A map file that is missing, unreadable or malformed (CLI exit 2)."""


class ModelError(InputError):
    """A model file that is missing or corrupt, or a map the model cannot take (CLI exit 2)."""


class PlanningError(SkelNavError):
    """The planner could not do its job."""


class NoPathError(PlanningError):
    """No path exists for this query; ``reason`` says why (CLI exit 3)."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_BAD_INPUT = 2
EXIT_NO_PATH = 3
EXIT_INTERRUPTED = 130


def run_command(
    handler: Callable[[Any], int], args: Any, *, bad_input: tuple[type[BaseException], ...] = (InputError,)
) -> int:
    """``handler(args)``'s exit code, the project's errors turned into one line on stderr and their code:
    NoPathError 3, ``bad_input`` 2, any other SkelNavError 1, Ctrl-C 130; a closed output pipe
    (``... | head``) ends quietly."""
    try:
        return int(handler(args))
    except NoPathError as exc:
        print(f"no path: {exc.reason}", file=sys.stderr)
        return EXIT_NO_PATH
    except bad_input as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SkelNavError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)  # no second error when Python flushes stdout at exit
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_FAILURE
