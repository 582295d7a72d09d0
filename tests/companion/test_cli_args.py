"""companion.cli_args: flags, defaults and help from dataclass field metadata, and back to the dataclass."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from companion.cli_args import add_arguments, from_args
from companion.cli_plan import PlanConfig, parse_point
from companion.errors import InputError


@dataclass(frozen=True, kw_only=True)
class Inner:
    k: int = field(default=6, metadata={"help": "neighbours"})
    repair: bool = field(default=True, metadata={"help": "no repair", "flag": "--no-repair"})


@dataclass(frozen=True, kw_only=True)
class Outer:
    map_path: Path = field(metadata={"help": "the map", "flag": "--map"})
    start: tuple[float, float] | None = field(
        default=None, metadata={"help": "a point", "parse": parse_point}
    )
    verbose: bool = field(default=False, metadata={"help": "talk"})
    ratio: float | None = field(default=None, metadata={"help": "a ratio"})
    hidden: int = 3  # no help: not a flag
    inner: Inner = Inner()

    def __post_init__(self) -> None:
        if self.inner.k < 1:
            raise InputError(f"k must be >= 1, got {self.inner.k}")


def _parse(*argv: str) -> Outer:
    p = argparse.ArgumentParser()
    add_arguments(p, Outer)
    return from_args(Outer, p.parse_args(list(argv)))


def test_defaults_types_and_nested_options() -> None:
    cfg = _parse("--map", "m.png")
    assert cfg == Outer(map_path=Path("m.png"))
    cfg = _parse(
        "--map", "m.png", "--start", "1.5,2", "--verbose", "--ratio", "0.25", "--k", "3", "--no-repair"
    )
    assert cfg.start == (1.5, 2.0) and cfg.verbose and cfg.ratio == 0.25
    assert cfg.inner == Inner(k=3, repair=False) and cfg.hidden == 3


def test_help_shows_defaults_and_required_flags_are_required(capsys) -> None:
    p = argparse.ArgumentParser()
    add_arguments(p, Outer)
    text = p.format_help()
    assert "--map MAP" in text and "neighbours (default 6)" in text and "--hidden" not in text
    with pytest.raises(SystemExit):
        p.parse_args([])
    assert "--map" in capsys.readouterr().err


def test_values_are_validated_by_the_dataclass() -> None:
    with pytest.raises(InputError, match="--start must be X,Y"):
        _parse("--map", "m.png", "--start", "1;2")
    with pytest.raises(InputError, match="k must be >= 1, got 0"):
        _parse("--map", "m.png", "--k", "0")


def test_plan_flags_come_from_plan_config() -> None:
    p = argparse.ArgumentParser()
    add_arguments(p, PlanConfig)
    cfg = from_args(
        PlanConfig, p.parse_args(["--map", "x.png", "--start", "1,2", "--goal-m", "3,4", "--k", "4"])
    )
    assert cfg.map_path == Path("x.png") and cfg.start_px == (1.0, 2.0) and cfg.goal_m == (3.0, 4.0)
    assert cfg.options.k == 4 and cfg.options.repair and cfg.method == "skelunet"
