"""The optional libraries of the device adapters, imported only when a device is opened."""

from __future__ import annotations

import importlib
from types import ModuleType

from lagless.errors import ConfigError

__all__ = ["import_optional"]


def import_optional(module: str, extra: str) -> ModuleType:
    """``module``, or a one-line refusal naming the extra that installs it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ConfigError(f"this device needs {module}: pip install 'lagless[{extra}]'") from None
