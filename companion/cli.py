"""``python -m companion``: one entry point, subcommands registered by the modules that implement them.

Every subcommand's handler returns an exit code. Errors of the project's hierarchy become one line on
stderr: exit 2 for bad input (``InputError``), exit 3 for no path (``NoPathError``), exit 1 otherwise.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable, Sequence

from companion import cli_demo, cli_plan
from companion.daemon import cli as daemon_cli
from companion.errors import EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_NO_PATH, EXIT_OK, run_command
from companion.learning import cli as learning_cli

__all__ = ["main", "EXIT_OK", "EXIT_FAILURE", "EXIT_BAD_INPUT", "EXIT_NO_PATH"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _command_modules() -> list[Callable[[argparse._SubParsersAction], None]]:
    """Each module adds its subcommands; handlers are stored as ``func`` on the parsed namespace."""
    return [cli_plan.add_commands, cli_demo.add_commands, learning_cli.add_commands, daemon_cli.add_commands]


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m companion", description="SkelNav companion: plan on skeleton roadmaps.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in _command_modules():
        add(sub)
    return parser


_POINT = re.compile(r"^-[0-9.]+(e[-+]?[0-9]+)?,-?[0-9.]+(e[-+]?[0-9]+)?$", re.IGNORECASE)


def _join_negative_points(argv: Sequence[str]) -> list[str]:
    """``--start-m -1.5,2`` → ``--start-m=-1.5,2``: argparse would take the negative point for an option."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1].startswith("--") and "=" not in out[-1] and _POINT.match(arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(_join_negative_points(sys.argv[1:] if argv is None else list(argv)))
    return run_command(args.func, args)
