"""Learning subcommands (dataset, train, skeleton eval); filled in by the SkelUnet work."""

from __future__ import annotations

import argparse


def add_commands(sub: argparse._SubParsersAction) -> None:
    return None
