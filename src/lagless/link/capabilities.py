"""What a side's haptic device can do (:class:`Capabilities`, announced in its Hello) and what a
side requires of its peer's (:class:`CapabilityRange`), in the spirit of the IEEE 1918.1.1
haptic capability exchange."""

from __future__ import annotations

import math
from dataclasses import dataclass

from lagless.errors import ConfigError
from lagless.messages import (
    Vec3,
)

__all__ = ["Capabilities", "CapabilityRange"]


def _positive_finite(value: object) -> bool:
    return (
        isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    )


@dataclass(frozen=True)
class Capabilities:
    """What a side's haptic device can do, announced in its Hello (in the spirit of the
    IEEE 1918.1.1 haptic capability exchange).

    dof: degrees of freedom, 1..255
    workspace: half-extents of the box-shaped workspace [m], each > 0
    max_force: peak force [N], > 0
    max_stiffness: the highest stable virtual stiffness [N/m], > 0
    """

    dof: int
    workspace: Vec3
    max_force: float
    max_stiffness: float

    def __post_init__(self) -> None:
        if isinstance(self.dof, bool) or not isinstance(self.dof, int) or not 1 <= self.dof <= 255:
            raise ConfigError(f"capabilities dof must be a whole number in 1..255, got {self.dof!r}")
        if len(self.workspace) != 3 or not all(map(_positive_finite, self.workspace)):
            raise ConfigError(
                f"capabilities workspace must be three half-extents > 0 m, got {self.workspace!r}"
            )
        object.__setattr__(self, "workspace", tuple(self.workspace))
        if not _positive_finite(self.max_force):
            raise ConfigError(f"capabilities max_force must be finite and > 0 N, got {self.max_force!r}")
        if not _positive_finite(self.max_stiffness):
            raise ConfigError(
                f"capabilities max_stiffness must be finite and > 0 N/m, got {self.max_stiffness!r}"
            )


def _bound(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or math.isnan(value) or value < 0:
        raise ConfigError(f"{name} must be a number >= 0, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class CapabilityRange:
    """The capabilities a side requires of its peer's device; every bound is inclusive.

    min_dof, max_dof: range of degrees of freedom
    min_workspace: the smallest half-extent accepted along x, y, z [m]
    min_force, max_force: range of the peer's max force [N]
    min_stiffness, max_stiffness: range of the peer's max stiffness [N/m]
    """

    min_dof: int = 1
    max_dof: int = 255
    min_workspace: Vec3 = (0.0, 0.0, 0.0)
    min_force: float = 0.0
    max_force: float = math.inf
    min_stiffness: float = 0.0
    max_stiffness: float = math.inf

    def __post_init__(self) -> None:
        for name in ("min_dof", "max_dof"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 255:
                raise ConfigError(f"{name} must be a whole number in 1..255, got {v!r}")
        if len(self.min_workspace) != 3:
            raise ConfigError(f"min_workspace must be three half-extents [m], got {self.min_workspace!r}")
        for axis, v in zip("xyz", self.min_workspace, strict=True):
            if not math.isfinite(_bound(f"min_workspace {axis}", v)):
                raise ConfigError(f"min_workspace {axis} must be finite, got {v!r}")
        for low, high in (
            ("min_dof", "max_dof"),
            ("min_force", "max_force"),
            ("min_stiffness", "max_stiffness"),
        ):
            lo, hi = _bound(low, getattr(self, low)), _bound(high, getattr(self, high))
            if lo > hi:
                raise ConfigError(f"{low} ({lo:g}) must not exceed {high} ({hi:g})")

    def violation(self, caps: Capabilities) -> str | None:
        """The first requirement ``caps`` misses, in words, or None."""
        if caps.dof < self.min_dof:
            return f"at least {self.min_dof} DoF, has {caps.dof}"
        if caps.dof > self.max_dof:
            return f"at most {self.max_dof} DoF, has {caps.dof}"
        for axis, need, has in zip("xyz", self.min_workspace, caps.workspace, strict=True):
            if has < need:
                return f"a workspace half-extent of at least {need:g} m along {axis}, has {has:g} m"
        checks = (
            ("max_force", caps.max_force, self.min_force, self.max_force, "N"),
            ("max_stiffness", caps.max_stiffness, self.min_stiffness, self.max_stiffness, "N/m"),
        )
        for name, has, low, high, unit in checks:
            if has < low:
                return f"{name} >= {low:g} {unit}, has {has:g} {unit}"
            if has > high:
                return f"{name} <= {high:g} {unit}, has {has:g} {unit}"
        return None
