"""``python -m companion``: the subcommand table matches what the modules register, and a one-shot ``plan``
imports only what planning needs."""

from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from companion.cli import COMMAND_MODULES, build_parser, main

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_MAP = ROOT / "companion" / "data" / "default_map.png"


def _commands(parser: argparse.ArgumentParser) -> set[str]:
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return set(sub.choices)


def test_the_table_names_every_subcommand_and_its_module() -> None:
    everything = _commands(build_parser())
    assert everything == set(COMMAND_MODULES)
    for module in set(COMMAND_MODULES.values()):  # each module registers exactly its rows of the table
        sub = argparse.ArgumentParser().add_subparsers()
        importlib.import_module(module).add_commands(sub)
        assert set(sub.choices) == {c for c, m in COMMAND_MODULES.items() if m == module}, module
    assert _commands(build_parser("plan")) == {"plan", "roadmap"}
    assert _commands(build_parser("no-such-command")) == everything


def test_an_unknown_command_lists_them_all(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["no-such-command"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice" in err and "plan" in err and "upload" in err


def test_a_one_shot_plan_loads_no_daemon_training_or_unused_scipy() -> None:
    code = (
        "import sys, json\n"
        "from companion.cli import main\n"
        f"rc = main(['plan', '--map', {str(DEFAULT_MAP)!r}, '--start', '13,53', '--goal', '77,120'])\n"
        "heavy = ['companion.daemon.cli', 'companion.learning.cli', 'pymavlink', 'zenoh', 'torch',\n"
        "         'scipy.spatial', 'scipy.ndimage', 'skimage.morphology', 'matplotlib', 'tqdm']\n"
        "print(json.dumps({'rc': rc, 'loaded': [m for m in heavy if m in sys.modules]}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result == {"rc": 0, "loaded": []}
