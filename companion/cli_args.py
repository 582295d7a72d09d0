"""Command-line flags derived from option dataclasses: one home for each default and its help text.

A field becomes a flag when its metadata has ``help``. Metadata keys:

- ``help`` (required): the help text; the default is appended from the field itself;
- ``flag``: the flag's name if not ``--<field-name>`` (``--no-repair`` for a bool that defaults to True);
- ``parse``: ``parse(text, flag) -> value`` for a value argparse cannot type (it raises InputError);
- ``choices``: the allowed values; ``metavar``: the placeholder in the usage line.

A bool field that defaults to False is a ``store_true`` switch, one that defaults to True a ``store_false``
switch (its ``flag`` says ``--no-...``). A field whose type is itself an option dataclass adds that
dataclass's flags (``PlanConfig.options`` → the :class:`~companion.roadmap.planners.PlannerOptions` flags).
:func:`from_args` builds the dataclass back from the parsed namespace, so its ``__post_init__`` validates.
"""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from functools import cache
from pathlib import Path
from typing import Any, TypeVar

__all__ = ["add_arguments", "from_args"]

T = TypeVar("T")


@cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _base_type(tp: Any) -> Any:
    """``X | None`` → X; anything else unchanged."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return tp


def _dest(f: dataclasses.Field) -> str:
    return f.name


def _flag(f: dataclasses.Field) -> str:
    return str(f.metadata.get("flag", "--" + f.name.replace("_", "-")))


def add_arguments(parser: argparse.ArgumentParser, cls: type) -> None:
    """Add a flag for every field of dataclass ``cls`` (and of its nested option dataclasses) with help."""
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        tp = _base_type(hints[f.name])
        if dataclasses.is_dataclass(tp):
            add_arguments(parser, tp)  # type: ignore[arg-type]
            continue
        if "help" not in f.metadata:
            continue
        helptext = str(f.metadata["help"])
        flag = _flag(f)
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        kwargs: dict[str, Any] = {"dest": _dest(f)}
        if "metavar" in f.metadata:
            kwargs["metavar"] = f.metadata["metavar"]
        elif tp is not bool and "choices" not in f.metadata:
            kwargs["metavar"] = flag.lstrip("-").replace("-", "_").upper()
        if tp is bool:
            if f.default is True:
                parser.add_argument(flag, action="store_false", help=helptext, dest=f.name)
            else:
                parser.add_argument(flag, action="store_true", help=helptext, dest=f.name)
            continue
        if "choices" in f.metadata:
            kwargs["choices"] = f.metadata["choices"]
        if "parse" not in f.metadata and tp in (int, float, str, Path):
            kwargs["type"] = tp
        if required:
            kwargs["required"] = True
        else:
            kwargs["default"] = f.default
            if f.default is not None:
                shown = f.default
                if isinstance(shown, Path):
                    shown = shown.name
                elif isinstance(shown, tuple):
                    shown = ",".join(str(v) for v in shown)
                helptext = f"{helptext} (default {shown})"
        parser.add_argument(flag, help=helptext, **kwargs)


def from_args(cls: type[T], args: argparse.Namespace, **overrides: Any) -> T:
    """The dataclass ``cls`` from a namespace parsed with :func:`add_arguments`; ``overrides`` win."""
    hints = _hints(cls)  # type: ignore[arg-type]  # a class is hashable
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name in overrides:
            kwargs[f.name] = overrides[f.name]
            continue
        tp = _base_type(hints[f.name])
        if dataclasses.is_dataclass(tp):
            kwargs[f.name] = from_args(tp, args)  # type: ignore[arg-type]
            continue
        if "help" not in f.metadata or not hasattr(args, f.name):
            continue
        value = getattr(args, f.name)
        parse = f.metadata.get("parse")
        if parse is not None and isinstance(value, str):  # given on the command line (defaults are typed)
            value = parse(value, _flag(f))
        kwargs[f.name] = value
    return cls(**kwargs)
