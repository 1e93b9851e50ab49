"""Column names in words for axes and legends: ``energy_generated_J`` is "energy generated [J]",
``packet_rate_forward_hz`` "packet rate forward [Hz]", ``prediction_rmse_m.x`` "prediction
RMS error, x [m]"; a parameter takes its unit from its declaration."""

from __future__ import annotations

from lagless.config import describe

__all__ = ["metric_words", "parameter_words"]

_UNITS = {
    "J": "J",
    "N": "N",
    "W": "W",
    "hz": "Hz",
    "bps": "bit/s",
    "m": "m",
    "s": "s",
    "deg": "°",
    "rad": "rad",
    "kg": "kg",
}
"""Name parts that are units, as the metric names spell them (SI), and as an axis shows them."""
_WORDS = {"rmse": "RMS error", "rms": "RMS", "max": "largest", "min": "least"}
_PARAMETER_WORDS = {"delay": "round-trip delay"}


def metric_words(name: str) -> str:
    """A metric's column name in words, its unit (the last unit part of the name) in brackets."""
    base, _, sub = name.partition(".")
    parts = base.split("_")
    unit = ""
    for k in range(len(parts) - 1, 0, -1):
        if parts[k] in _UNITS:
            unit = _UNITS[parts.pop(k)]
            break
    words = " ".join(_WORDS.get(p, p) for p in parts if p)
    if sub:
        words += ", " + " ".join(sub.replace(".", " ").split("_"))
    return f"{words} [{unit}]" if unit else words


def parameter_words(config: object, key: str) -> str:
    """A parameter's name in words, with its declared unit ([-] for none)."""
    unit = next((info.unit for info in describe(config) if info.name == key), "-")
    base = _PARAMETER_WORDS.get(key, " ".join(key.replace(".", " ").split("_")))
    return base if unit == "-" else f"{base} [{unit}]"
