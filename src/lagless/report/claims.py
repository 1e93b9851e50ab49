"""A paper's claim beside what a run measured of it (:class:`Claim`), and a metric's value as
text for a summary (:func:`metric_text`). Each system checks its own paper's claims."""

from __future__ import annotations

from typing import Any, NamedTuple

from lagless.results import jsonable

__all__ = [
    "Claim",
    "metric_text",
]


class Claim(NamedTuple):
    """One of a paper's claims and what a run measured of it.

    figure: the paper's figure it is about, e.g. ``"Fig. 3"``
    claim: the claim, in our words
    measured: what the run measured, in words and numbers
    holds: whether the measurement bears the claim out; None where it was not measured
    """

    figure: str
    claim: str
    measured: str
    holds: bool | None


def metric_text(value: Any) -> str:
    """A metric value as text, for a Markdown table cell or a claim's measurement."""
    value = jsonable(value)
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {metric_text(v)}" for k, v in value.items())
    if isinstance(value, str):
        return f"`{value}`" if value else "(none)"
    return str(value)
