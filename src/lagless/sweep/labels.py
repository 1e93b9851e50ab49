"""Column names in words for axes and legends: ``energy_generated_J`` is "energy generated [J]",
``packet_rate_forward_hz`` "packet rate forward [Hz]", ``prediction_rmse_m.x`` "prediction
RMS error, x [m]", ``felt_stiffness_N_per_m`` "felt stiffness [N/m]", ``stable_model_share``
"stable model share [-]"; a count (``catches``) has no unit; a parameter takes its unit from
its declaration."""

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
    "ms": "ms",
    "deg": "°",
    "rad": "rad",
    "kg": "kg",
}
"""Name parts that are units, as the metric names spell them (SI), and as an axis shows them;
two of them joined by ``per`` (``N_per_m``) are a quotient, and ``m_s`` is m/s."""
_WORDS = {
    "rmse": "RMS error",
    "rms": "RMS",
    "max": "largest",
    "min": "least",
    "jnd": "JND",
    "std": "std. dev.",
}
_PARAMETER_WORDS = {"delay": "round-trip delay"}
_RATIOS = {"share", "fraction", "factor", "loss"}
"""Name parts that make a metric a ratio of like quantities, shown as [-] (``loss_rate``:
the share of packets lost)."""
_IN_WORDS = {"bytes": "B"}
"""Name parts that stay words and still give the unit (``depth_bytes_per_frame``: [B])."""
_FIELD_UNITS = {"stiffness_estimates": "N/m", "friction_estimates": "-"}
"""The unit of the values of a dict metric whose name has none (its ``*_samples`` are counts)."""


def _unit(parts: list[str]) -> str:
    """The unit the name ``parts`` end in, taken out of them ("" for none)."""
    for k in range(len(parts) - 1, 0, -1):
        if parts[k] not in _UNITS:
            continue
        if k >= 3 and parts[k - 1] == "per" and parts[k - 2] in _UNITS:
            unit = f"{_UNITS[parts[k - 2]]}/{_UNITS[parts[k]]}"
            del parts[k - 2 : k + 1]
            return unit
        if parts[k] == "s" and k >= 2 and parts[k - 1] == "m":
            del parts[k - 1 : k + 1]
            return "m/s"
        return _UNITS[parts.pop(k)]
    return ""


def metric_words(name: str) -> str:
    """A metric's column name in words, its unit (the last unit part of the name) in brackets."""
    base, _, sub = name.partition(".")
    parts = base.split("_")
    unit = _unit(parts)
    if not unit:
        unit = next((_IN_WORDS[p] for p in parts if p in _IN_WORDS), "")
    if not unit and base in _FIELD_UNITS and sub and not sub.endswith("samples"):
        unit = _FIELD_UNITS[base]
    if not unit and _RATIOS & set(parts):
        unit = "-"
    words = " ".join(_WORDS.get(p, p) for p in parts if p)
    if sub:
        words += ", " + " ".join(_WORDS.get(p, p) for p in sub.replace(".", " ").replace("_", " ").split())
    return f"{words} [{unit}]" if unit else words


def parameter_words(config: object, key: str) -> str:
    """A parameter's name in words, with its declared unit ([-] for none)."""
    unit = next((info.unit for info in describe(config) if info.name == key), "-")
    base = _PARAMETER_WORDS.get(key, " ".join(key.replace(".", " ").split("_")))
    return base if unit == "-" else f"{base} [{unit}]"
