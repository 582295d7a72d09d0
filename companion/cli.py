"""``python -m companion``: one entry point, subcommands registered by the modules that implement them.

Only the module of the subcommand that runs is imported (:data:`COMMAND_MODULES`; all of them for
``--help`` or a name that is none of them): a one-shot ``plan`` does not load the daemon's MAVLink and Zenoh
stack or the training code. Every subcommand's handler returns an exit code. Errors of the project's
hierarchy become one line on stderr: exit 2 for bad input (``InputError``), exit 3 for no path
(``NoPathError``), exit 1 otherwise.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys
from collections.abc import Sequence

from companion.errors import EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_NO_PATH, EXIT_OK, run_command

__all__ = [
    "COMMAND_MODULES",
    "build_parser",
    "main",
    "EXIT_OK",
    "EXIT_FAILURE",
    "EXIT_BAD_INPUT",
    "EXIT_NO_PATH",
]

# Each subcommand and the module whose ``add_commands`` registers it (tested against what they register).
COMMAND_MODULES = {
    "plan": "companion.cli_plan",
    "roadmap": "companion.cli_plan",
    "maps": "companion.cli_demo",
    "demo": "companion.cli_demo",
    "dataset": "companion.learning.cli",
    "train": "companion.learning.cli",
    "export": "companion.learning.cli",
    "range": "companion.learning.cli",
    "skeleton": "companion.learning.cli",
    "run": "companion.daemon.cli",
    "fly": "companion.daemon.cli",
    "upload": "companion.daemon.cli",
}


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser with the subcommands of ``command``'s module (every module's when ``command`` is None or
    none of :data:`COMMAND_MODULES`); handlers are stored as ``func`` on the parsed namespace."""
    parser = _Parser(prog="python -m companion", description="SkelNav companion: plan on skeleton roadmaps.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    chosen = COMMAND_MODULES.get(command or "")
    for name in dict.fromkeys(COMMAND_MODULES.values()):  # each module once, in the table's order
        if chosen is None or name == chosen:
            importlib.import_module(name).add_commands(sub)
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
    words = _join_negative_points(sys.argv[1:] if argv is None else list(argv))
    args = build_parser(words[0] if words else None).parse_args(words)
    return run_command(args.func, args)
