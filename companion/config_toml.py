"""TOML → frozen dataclasses: one loader for the companion's configuration files.

Each TOML table maps onto a dataclass; a field whose type is a dataclass is a sub-table. Every key is
checked: unknown keys, missing required keys, wrong types and values the dataclass's ``__post_init__``
refuses all raise :class:`~companion.errors.InputError` naming the file and the dotted key. The daemon's
``companion.toml`` and the training ``skelunet.toml`` are both read here. Types understood: ``bool``, ``int``,
``float`` (an int is accepted), ``str``, ``pathlib.Path`` (relative paths are taken from the file's folder),
``tuple[float, ...]``/``tuple[float, float]`` and the same with ``int`` or ``str``, ``X | None`` (a missing
key keeps the default; TOML has no null).
"""

from __future__ import annotations

import dataclasses
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from companion.errors import InputError

__all__ = ["load_toml_dataclass", "from_table"]

T = TypeVar("T")


def load_toml_dataclass(cls: type[T], path: str | Path) -> T:
    """Read ``path`` and build ``cls`` from it (module docstring)."""
    p = Path(path)
    try:
        with p.open("rb") as f:
            table = tomllib.load(f)
    except FileNotFoundError:
        raise InputError(f"config file not found: {p}") from None
    except OSError as exc:
        raise InputError(f"cannot read config {p}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"config {p} is not valid TOML: {exc}") from None
    return from_table(cls, table, where=str(p), base_dir=p.resolve().parent)


def from_table(cls: type[T], table: dict[str, Any], *, where: str, base_dir: Path, prefix: str = "") -> T:
    """Build dataclass ``cls`` from a parsed TOML table (module docstring)."""
    if not isinstance(table, dict):
        raise InputError(f"{where}: [{prefix.rstrip('.')}] must be a table, got {table!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(table) - set(fields))
    if unknown:
        known = ", ".join(sorted(fields))
        raise InputError(f"{where}: unknown key {prefix}{unknown[0]} (known here: {known})")
    missing = sorted(
        n for n, f in fields.items()
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING and n not in table
    )  # fmt: skip
    if missing:
        raise InputError(f"{where}: missing key {prefix}{missing[0]}")
    kwargs: dict[str, Any] = {}
    for name, value in table.items():
        kwargs[name] = _convert(hints[name], value, where=where, key=f"{prefix}{name}", base_dir=base_dir)
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        scope = f" [{prefix.rstrip('.')}]" if prefix else ""
        raise InputError(f"{where}{scope}: {exc}") from None


def _convert(tp: Any, value: Any, *, where: str, key: str, base_dir: Path) -> Any:
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return _convert(args[0], value, where=where, key=key, base_dir=base_dir)
        raise TypeError(f"unsupported config type {tp} for {key}")  # a programming error, not input
    if dataclasses.is_dataclass(tp):
        return from_table(tp, value, where=where, base_dir=base_dir, prefix=f"{key}.")  # type: ignore[arg-type]
    if origin is tuple:
        targs = typing.get_args(tp)
        if not isinstance(value, list):
            raise InputError(f"{where}: {key} must be a list, got {value!r}")
        if len(targs) == 2 and targs[1] is Ellipsis:
            elem = [targs[0]] * len(value)
        else:
            if len(value) != len(targs):
                raise InputError(f"{where}: {key} must have {len(targs)} entries, got {value!r}")
            elem = list(targs)
        return tuple(
            _convert(t, v, where=where, key=f"{key}[{i}]", base_dir=base_dir)
            for i, (t, v) in enumerate(zip(elem, value, strict=True))
        )
    if tp is bool:
        if not isinstance(value, bool):
            raise InputError(f"{where}: {key} must be true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{where}: {key} must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"{where}: {key} must be a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise InputError(f"{where}: {key} must be a string, got {value!r}")
        return value
    if tp is Path:
        if not isinstance(value, str) or not value:
            raise InputError(f"{where}: {key} must be a non-empty path string, got {value!r}")
        p = Path(value).expanduser()
        return p if p.is_absolute() else base_dir / p
    raise TypeError(f"unsupported config type {tp} for {key}")
