"""The headline ``lagless demo`` shows: ``direct``'s couplings side by side on one wall (the
command line imports it only for the demo)."""

from __future__ import annotations

from lagless.systems.direct.headline import run_demo

__all__ = ["run_demo"]
