"""Typed, range-checked configuration fields.

A config dataclass declares each value once: its type in the annotation and its admissible range beside
its default, ``omega: tuple[float, ...] = spec((5.0, ...), gt=0, length=7)``.  ``check(config)`` walks a
(nested) config and checks every field against both, so that a value given on the command line
(``--set``), in a run's ``config.json`` or in code fails with one line naming its dotted key before anything
is compiled: wrong type (a string for a number, a number for a list, ``true`` for an integer), NaN or
infinity, wrong length, out of range.  Checks that relate several fields stay in the config's
``validate`` function.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import types
import typing
from typing import Any, Literal

import numpy as np

from crane_mjx.errors import ConfigError


@dataclasses.dataclass(frozen=True)
class Bounds:
    """Admissible values of a number, or of each number of a tuple."""

    ge: float | None = None  # >=
    gt: float | None = None  # >
    le: float | None = None  # <=
    lt: float | None = None  # <
    length: int | None = None  # number of values of a variable-length tuple (tuple[float, ...])
    ordered: bool = False  # a (lower, upper) pair: lower <= upper
    why: str = ""  # appended to the message: what the bound protects

    def allows(self, x: float) -> bool:
        return (
            (self.ge is None or x >= self.ge)
            and (self.gt is None or x > self.gt)
            and (self.le is None or x <= self.le)
            and (self.lt is None or x < self.lt)
        )

    def describe(self) -> str:
        parts = [
            f"{op} {b:g}"
            for op, b in ((">=", self.ge), (">", self.gt), ("<=", self.le), ("<", self.lt))
            if b is not None
        ]
        return " and ".join(parts)


def spec(
    default: Any,
    *,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    length: int | None = None,
    ordered: bool = False,
    why: str = "",
    help: str | None = None,
) -> Any:
    """A dataclass field with ``default`` whose value(s) must lie in the given bounds (see ``Bounds``);
    ``help`` says what the value means, for the command-line flag generated from the field
    (``crane_mjx.learn.flags``)."""
    metadata = {"bounds": Bounds(ge, gt, le, lt, length, ordered, why)}
    if help is not None:
        metadata["help"] = help
    return dataclasses.field(default=default, metadata=metadata)


def help_of(f: dataclasses.Field) -> str | None:
    """The ``help`` a field was declared with (``spec(..., help=...)``), None without one."""
    return f.metadata.get("help")


# numpy scalars count as numbers (a value from np.arange or np.linspace in a notebook); booleans never do
_NUMBERS = (int, float, np.integer, np.floating)
_BOOLS = (bool, np.bool_)


def _is_number(value: Any) -> bool:
    return isinstance(value, _NUMBERS) and not isinstance(value, _BOOLS)


@functools.cache
def _hints(cls) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _short(value: Any) -> str:
    """The value as the user wrote it (JSON: lists, true, null), shortened."""
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _describe(hint) -> str:
    """The type in a user's words (the values come from JSON: lists, numbers, strings, true/false, null)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Literal:
        return "one of " + ", ".join(str(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        inner = [a for a in args if a is not type(None)]
        return " or ".join(_describe(a) for a in inner) + (" or null" if len(inner) < len(args) else "")
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_describe(args[0]).removeprefix('a ').removeprefix('an ')}s"
        return f"a list of {len(args)} {_describe(args[0]).removeprefix('a ').removeprefix('an ')}s"
    return {bool: "true or false", int: "an integer", float: "a finite number", str: "a string"}.get(
        hint, getattr(hint, "__name__", str(hint))
    )


def _type_ok(value: Any, hint) -> bool:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is Literal:
        return any(value == a and type(value) is type(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        return any(_type_ok(value, a) for a in args)
    if hint is type(None):
        return value is None
    if origin is tuple:
        if not isinstance(value, tuple):
            return False
        elems = [args[0]] * len(value) if len(args) == 2 and args[1] is Ellipsis else list(args)
        return len(elems) == len(value) and all(_type_ok(v, h) for v, h in zip(value, elems, strict=True))
    if hint is bool:
        return isinstance(value, _BOOLS)
    if hint is int:
        return _is_number(value) and isinstance(value, (int, np.integer))
    if hint is float:
        return _is_number(value) and math.isfinite(value)
    if hint is str:
        return isinstance(value, str)
    raise TypeError(f"crane_mjx.fields: unsupported field type {hint!r}")  # a developer's error


def check_value(key: str, value: Any, hint, bounds: Bounds | None = None) -> None:
    """ConfigError naming ``key`` if ``value`` is not of type ``hint`` or breaks ``bounds``."""
    if not _type_ok(value, hint):
        raise ConfigError(f"{key} must be {_describe(hint)}, got {_short(value)}", key=key)
    if bounds is None or value is None:
        return
    numbers = [v for v in (value if isinstance(value, tuple) else (value,)) if _is_number(v)]
    why = f" ({bounds.why})" if bounds.why else ""
    if isinstance(value, tuple):
        if bounds.length is not None and len(value) != bounds.length:
            raise ConfigError(f"{key} needs {bounds.length} values{why}, got {len(value)}: {_short(value)}", key=key)
        if not value:
            raise ConfigError(f"{key} needs at least one value, got an empty list", key=key)
        if bounds.ordered and value[0] > value[1]:
            raise ConfigError(f"{key}: lower bound {value[0]} is above upper bound {value[1]}", key=key)
    for x in numbers:
        if not bounds.allows(x):
            each = "each value of " if isinstance(value, tuple) else ""
            raise ConfigError(f"{each}{key} must be {bounds.describe()}{why}, got {_short(value)}", key=key)


def check(config: Any, prefix: str = "") -> Any:
    """Check every field of the dataclass ``config`` (recursively) against its type and bounds; returns it."""
    hints = _hints(type(config))
    for f in dataclasses.fields(config):
        key, value, hint = prefix + f.name, getattr(config, f.name), hints[f.name]
        if dataclasses.is_dataclass(hint):
            if not isinstance(value, hint):
                first = dataclasses.fields(hint)[0].name
                raise ConfigError(
                    f"{key} is a group of settings ({hint.__name__}), got {_short(value)}: set one of "
                    f"its fields, e.g. {key}.{first}",
                    key=key,
                )
            check(value, key + ".")
            continue
        check_value(key, value, hint, f.metadata.get("bounds"))
    return config


def leaf_fields(cls, prefix: str = "") -> list[tuple[str, Any, dataclasses.Field]]:
    """(dotted key, type, field) of every non-group field of the dataclass ``cls``: what ``--set`` can change."""
    out = []
    for f in dataclasses.fields(cls):
        hint = _hints(cls)[f.name]
        if dataclasses.is_dataclass(hint):
            out += leaf_fields(hint, prefix + f.name + ".")
        else:
            out.append((prefix + f.name, hint, f))
    return out


def replace(cfg, **changes):
    """``dataclasses.replace`` that also takes dotted keys: replace(cfg, **{"antiswing.enabled": False})."""
    for key, value in changes.items():
        cfg = _replace_path(cfg, key.split("."), value, key)
    return cfg


def _replace_path(obj, path: list[str], value, key: str):
    if not dataclasses.is_dataclass(obj) or path[0] not in {f.name for f in dataclasses.fields(obj)}:
        where = type(obj).__name__ if dataclasses.is_dataclass(obj) else f"a {type(obj).__name__} value"
        raise ConfigError(f"unknown config field {key!r} (no {path[0]!r} in {where})", key=key)
    if len(path) == 1:
        return dataclasses.replace(obj, **{path[0]: tuplify(value)})
    return dataclasses.replace(obj, **{path[0]: _replace_path(getattr(obj, path[0]), path[1:], value, key)})


def parse_set(item: str) -> tuple[str, object]:
    """``KEY=VALUE`` of ``--set``: the value as JSON (numbers, lists, true/false, null), else as a string."""
    key, sep, raw = item.partition("=")
    if not sep or not key.strip():
        raise ConfigError(f"--set needs KEY=VALUE (a dotted config name, e.g. task.side=left), got {item!r}")
    try:
        return key.strip(), json.loads(raw)
    except (json.JSONDecodeError, RecursionError):
        return key.strip(), raw


def tuplify(value):
    """JSON lists (of lists) as the tuples the frozen configs hold; anything else unchanged."""
    return tuple(tuplify(v) for v in value) if isinstance(value, list) else value
