"""Config dataclasses loaded from TOML-like dicts, validated on load.

Every config in the project is a dataclass with defaults. Bounds live beside the field::

    @dataclass
    class StairsConfig:
        riser_m: float = field(default=0.15, metadata=bounds(0.01, 0.5))
        num_steps: int = field(default=6, metadata=bounds(1, 50))

``from_dict(StairsConfig, {...}, where="temple_ascent.stairs")`` rejects unknown keys,
wrong types (an int field given 2.5 or "3") and out-of-range values with a
``UserInputError`` naming the dotted field path and the allowed range. Nested dataclass
fields are read from nested tables.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from typing import Any, TypeVar

from deepgait_warp.errors import UserInputError

T = TypeVar("T")


def bounds(low: float | None = None, high: float | None = None, *, choices: tuple | None = None) -> dict:
    """Field metadata: inclusive numeric bounds, or a tuple of allowed values."""
    return {"low": low, "high": high, "choices": choices}


def _describe_allowed(meta: dict) -> str:
    if meta.get("choices") is not None:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    low, high = meta.get("low"), meta.get("high")
    if low is not None and high is not None:
        return f"a value in [{low}, {high}]"
    if low is not None:
        return f"a value >= {low}"
    if high is not None:
        return f"a value <= {high}"
    return "any value"


def _check_value(value: Any, tp: Any, meta: dict, where: str) -> Any:
    origin = typing.get_origin(tp)
    if tp is bool:
        if not isinstance(value, bool):
            raise UserInputError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise UserInputError(f"{where}: expected an integer ({_describe_allowed(meta)}), got {value!r}")
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UserInputError(f"{where}: expected a number ({_describe_allowed(meta)}), got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise UserInputError(f"{where}: expected a finite number, got {value!r}")
    elif tp is str:
        if not isinstance(value, str):
            raise UserInputError(f"{where}: expected a string ({_describe_allowed(meta)}), got {value!r}")
    elif origin in (tuple, list):
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise UserInputError(f"{where}: expected a list, got {value!r}")
        if origin is tuple and args and args[-1] is not Ellipsis and len(args) != len(value):
            raise UserInputError(f"{where}: expected {len(args)} values, got {len(value)}")
        elem_types = args if (origin is tuple and args and args[-1] is not Ellipsis) else [args[0] if args else Any] * len(value)
        checked = [
            _check_value(v, t, {k: meta.get(k) for k in ("low", "high")}, f"{where}[{i}]")
            if t is not Any else v
            for i, (v, t) in enumerate(zip(value, elem_types))
        ]
        return tuple(checked) if origin is tuple else checked
    if meta.get("choices") is not None and value not in meta["choices"]:
        raise UserInputError(f"{where}: {value!r} is not allowed; expected {_describe_allowed(meta)}")
    low, high = meta.get("low"), meta.get("high")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if (low is not None and value < low) or (high is not None and value > high):
            raise UserInputError(f"{where}: {value!r} is out of range; expected {_describe_allowed(meta)}")
    return value


def from_dict(cls: type[T], data: dict | None, where: str = "config") -> T:
    """Build dataclass ``cls`` from ``data``, validating every field (see module doc)."""
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise UserInputError(f"{where}: expected a table of fields, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise UserInputError(
            f"{where}: unknown key {unknown[0]!r}; allowed keys: {', '.join(sorted(fields))}"
        )
    kwargs = {}
    for name, value in data.items():
        tp = hints[name]
        if dataclasses.is_dataclass(tp):
            kwargs[name] = from_dict(tp, value, f"{where}.{name}")
        else:
            kwargs[name] = _check_value(value, tp, dict(fields[name].metadata), f"{where}.{name}")
    obj = cls(**kwargs)
    # Defaults are validated too, so that a default typo cannot slip through.
    validate(obj, where)
    return obj


def validate(obj: Any, where: str = "config") -> None:
    """Check every field of a (possibly nested) config dataclass against its bounds."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            validate(value, f"{where}.{f.name}")
        else:
            _check_value(value, hints[f.name], dict(f.metadata), f"{where}.{f.name}")
    post = getattr(obj, "check", None)
    if callable(post):
        post(where)


def to_dict(obj: Any) -> dict:
    """The config as plain TOML-ready data (tuples become lists)."""

    def convert(v: Any) -> Any:
        if dataclasses.is_dataclass(v):
            return {f.name: convert(getattr(v, f.name)) for f in dataclasses.fields(v)}
        if isinstance(v, (list, tuple)):
            return [convert(x) for x in v]
        return v

    return convert(obj)


def dump_toml(data: dict) -> str:
    """A small TOML writer for config data: scalars, lists of scalars and nested tables."""

    def scalar(v: Any) -> str:
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list):
            return "[" + ", ".join(scalar(x) for x in v) + "]"
        raise TypeError(f"cannot write {type(v).__name__} to TOML")

    lines: list[str] = []

    def table(prefix: str, d: dict) -> None:
        plain = {k: v for k, v in d.items() if not isinstance(v, dict)}
        nested = {k: v for k, v in d.items() if isinstance(v, dict)}
        if prefix and (plain or not nested):
            lines.append(f"[{prefix}]")
        for k, v in plain.items():
            lines.append(f"{k} = {scalar(v)}")
        if plain:
            lines.append("")
        for k, v in nested.items():
            table(f"{prefix}.{k}" if prefix else k, v)

    table("", data)
    return "\n".join(lines).rstrip() + "\n"


def merge_tables(base: dict, override: dict) -> dict:
    """``base`` with ``override`` merged in, nested tables key by key (a new dict)."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_tables(out[key], value)
        else:
            out[key] = value
    return out
