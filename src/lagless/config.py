"""Scenario parameters: declared once, listed by ``lagless params``, set by ``--set``.

A scenario's parameters are a frozen dataclass whose fields are declared with
:func:`param`. Each carries its unit, a one-line meaning and its valid range or choices;
:func:`check` validates them all, so a config cannot exist with a bad value.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Sequence
from typing import Any, NamedTuple, TypeVar

from lagless.errors import ConfigError

__all__ = [
    "ParamInfo",
    "apply_overrides",
    "as_dict",
    "check",
    "check_range",
    "describe",
    "group",
    "param",
]

_C = TypeVar("_C")


def param(
    default: Any,
    unit: str,
    help: str,
    *,
    low: float | None = None,
    high: float | None = None,
    choices: Sequence[str] | None = None,
) -> Any:
    """A dataclass field with its unit, meaning and valid range (inclusive) or choices."""
    meta = {"unit": unit, "help": help, "low": low, "high": high, "choices": tuple(choices or ())}
    return dataclasses.field(default=default, metadata=meta)


def check_range(name: str, value: float, low: float, high: float, *, low_open: bool = False) -> None:
    """Raise :class:`ConfigError` unless ``value`` is finite and in [low, high] (or (low, high])."""
    ok = math.isfinite(value) and (value > low if low_open else value >= low) and value <= high
    if not ok:
        bracket = "(" if low_open else "["
        raise ConfigError(f"{name} must be in {bracket}{low:g}, {high:g}], got {value!r}")


def group(kind: type, **defaults: Any) -> Any:
    """A dataclass field holding a nested parameter dataclass; its parameters are named
    ``field.param`` (for example ``operator.stiffness``). ``defaults`` override the nested
    class's own defaults for this use of it."""
    return dataclasses.field(default_factory=lambda: kind(**defaults), metadata={"group": True})


def _groups(config: object) -> list[tuple[str, object]]:
    return [(f.name, getattr(config, f.name)) for f in dataclasses.fields(config) if f.metadata.get("group")]  # type: ignore[arg-type]


class ParamInfo(NamedTuple):
    """What ``lagless params`` shows of one parameter."""

    name: str
    default: Any
    unit: str
    help: str
    valid: str  # the valid range or choices, in words


def _valid_text(meta: dict[str, Any], kind: type) -> str:
    if meta["choices"]:
        return "one of " + ", ".join(meta["choices"])
    if kind is bool:
        return "true or false"
    low, high = meta["low"], meta["high"]
    if low is not None and high is not None:
        return f"{low:g} .. {high:g}"
    if low is not None:
        return f">= {low:g}"
    if high is not None:
        return f"<= {high:g}"
    return "any"


def _fields(config_type: type) -> tuple[dataclasses.Field[Any], ...]:
    return tuple(f for f in dataclasses.fields(config_type) if "unit" in f.metadata)


def describe(config: object, prefix: str = "") -> list[ParamInfo]:
    """Every declared parameter of ``config`` (groups included), with its current value."""
    infos = [
        ParamInfo(
            prefix + f.name,
            getattr(config, f.name),
            f.metadata["unit"],
            f.metadata["help"],
            _valid_text(dict(f.metadata), type(f.default)),
        )
        for f in _fields(type(config))
    ]
    for name, sub in _groups(config):
        infos.extend(describe(sub, prefix + name + "."))
    return infos


def check(config: object) -> None:
    """Validate every declared field of ``config``; raise :class:`ConfigError` on the first bad one."""
    for f in _fields(type(config)):
        value = getattr(config, f.name)
        meta = f.metadata
        kind: type = type(f.default)
        if meta["choices"]:
            if value not in meta["choices"]:
                raise ConfigError(
                    f"{f.name}={value!r} is not valid; choose one of: {', '.join(meta['choices'])}"
                )
            continue
        if kind is bool:
            if not isinstance(value, bool):
                raise ConfigError(f"{f.name} must be true or false, got {value!r}")
            continue
        if kind in (int, float):
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise ConfigError(f"{f.name} must be a finite number, got {value!r}")
            if kind is int and not float(value).is_integer():
                raise ConfigError(f"{f.name} must be a whole number, got {value!r}")
            if meta["low"] is not None and value < meta["low"]:
                raise ConfigError(
                    f"{f.name}={value:g} {f.metadata['unit']} is below its minimum {meta['low']:g}"
                )
            if meta["high"] is not None and value > meta["high"]:
                raise ConfigError(
                    f"{f.name}={value:g} {f.metadata['unit']} is above its maximum {meta['high']:g}"
                )


def _parse(name: str, text: str, kind: type) -> Any:
    if kind is bool:
        lowered = text.strip().lower()
        if lowered in ("1", "true", "yes", "on"):
            return True
        if lowered in ("0", "false", "no", "off"):
            return False
        raise ConfigError(f"{name} must be true or false, got {text!r}")
    if kind in (int, float):
        try:
            number = float(text)
        except ValueError:
            raise ConfigError(f"{name} must be a number, got {text!r}") from None
        if kind is int:
            if not number.is_integer():
                raise ConfigError(f"{name} must be a whole number, got {text!r}")
            return int(number)
        return number
    return text


def apply_overrides(config: _C, assignments: Iterable[str]) -> _C:
    """A copy of ``config`` with each ``NAME=VALUE`` applied (and validated).

    A parameter of a group is named ``group.name``. Values are parsed by the type of the
    parameter's default (number, whole number, true/false, or text).
    """
    for item in assignments:
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            raise ConfigError(f"--set expects NAME=VALUE, got {item!r}")
        config = _set(config, name.strip(), text.strip(), "")
    return config


def _set(config: _C, name: str, text: str, prefix: str) -> _C:
    known = {f.name: f for f in _fields(type(config))}
    groups = dict(_groups(config))
    head, dot, rest = name.partition(".")
    if dot and head in groups:
        sub = _set(groups[head], rest, text, prefix + head + ".")
        return dataclasses.replace(config, **{head: sub})  # type: ignore[type-var]
    if name not in known:
        valid = [info.name for info in describe(config, prefix)]
        raise ConfigError(f"unknown parameter {prefix + name!r}; valid parameters: {', '.join(valid)}")
    value = _parse(prefix + name, text, type(known[name].default))
    try:
        return dataclasses.replace(config, **{name: value})  # type: ignore[type-var]
    except ConfigError as exc:
        if prefix and str(exc).startswith(name):
            raise ConfigError(prefix + str(exc)) from None  # name the parameter as --set does
        raise


def as_dict(config: object) -> dict[str, Any]:
    """The declared parameters and their values, groups as nested dicts."""
    values: dict[str, Any] = {f.name: getattr(config, f.name) for f in _fields(type(config))}
    for name, sub in _groups(config):
        values[name] = as_dict(sub)
    return values
