"""A run's config as both sides of a live session compare it: its canonical JSON and digest,
flattened to dotted names, and the names that differ between two configs.

A Hello (:mod:`lagless.link.handshake_messages`) carries the digest and the JSON; the
handshake refuses a peer whose config differs, naming the parameters; ``lagless merge``
compares the two sides' recorded configs the same way.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from typing import Any

from lagless.config import as_dict
from lagless.errors import ConfigError

__all__ = ["config_digest", "config_json", "differing_parameters", "flat_parameters"]


def config_json(config: object) -> str:
    """The canonical JSON of ``config`` (a scenario config dataclass, through
    :func:`lagless.config.as_dict`, or a mapping): sorted keys, no spaces, ASCII."""
    if isinstance(config, Mapping):
        values: Any = dict(config)
    elif dataclasses.is_dataclass(config) and not isinstance(config, type):
        values = as_dict(config)
    else:
        raise ConfigError(f"config must be a config dataclass or a mapping, got {type(config).__name__}")
    try:
        return json.dumps(values, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"config cannot be written as canonical JSON: {exc}") from None


def config_digest(config: object) -> bytes:
    """SHA-256 of :func:`config_json` of ``config`` (32 bytes)."""
    return hashlib.sha256(config_json(config).encode("ascii")).digest()


def flat_parameters(values: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A nested config dict as ``{"group.name": value}``, the names ``--set`` takes."""
    flat: dict[str, Any] = {}
    for key, value in values.items():
        name = prefix + str(key)
        if isinstance(value, Mapping):
            flat.update(flat_parameters(value, name + "."))
        else:
            flat[name] = value
    return flat


def differing_parameters(a: Mapping[str, Any], b: Mapping[str, Any]) -> list[str]:
    """The dotted names of the parameters that differ (in value or type) or that only one of
    the config dicts ``a`` and ``b`` has, sorted."""
    fa, fb = flat_parameters(a), flat_parameters(b)
    return sorted(
        k
        for k in fa.keys() | fb.keys()
        if k not in fa or k not in fb or type(fa[k]) is not type(fb[k]) or fa[k] != fb[k]
    )
