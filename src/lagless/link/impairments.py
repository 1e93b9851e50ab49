"""What a simulated channel does to the packets it carries, and how its delay is drawn.

A :class:`ChannelConfig` describes one direction of a link: base delay (constant or a
piecewise-linear profile over time), jitter from one of four distributions, i.i.d. and
burst (Gilbert-Elliott) loss, duplication, reordering, a serialisation-rate bottleneck
with a drop-tail queue, and outages. Every default is a perfect channel.

Random numbers are drawn from a :class:`numpy.random.Generator` in blocks (see
:func:`uniform_stream` and :func:`jitter_stream`) and consumed one by one in pure
Python, so the per-packet cost stays small and a seed fixes every draw.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from itertools import chain, count
from numbers import Real

import numpy as np

from lagless.errors import ConfigError

__all__ = [
    "BLOCK_SIZE",
    "JITTER_DISTRIBUTIONS",
    "ChannelConfig",
    "GilbertElliott",
    "delay_function",
    "jitter_stream",
    "uniform_stream",
]

BLOCK_SIZE = 4096
"""Random numbers drawn from the generator at a time."""

JITTER_DISTRIBUTIONS = ("normal", "uniform", "exponential", "pareto")
"""The valid values of :attr:`ChannelConfig.jitter_distribution`."""


def _probability(name: str, value: float) -> None:
    if not (isinstance(value, Real) and 0.0 <= value <= 1.0):
        raise ConfigError(f"{name} is a probability and must be in [0, 1], got {value!r}")


def _non_negative(name: str, value: float, *, allow_inf: bool = False) -> None:
    ok = isinstance(value, Real) and value >= 0.0
    ok = ok and (allow_inf or math.isfinite(value))
    if not ok:
        bound = "[0, inf]" if allow_inf else "[0, inf)"
        raise ConfigError(f"{name} must be a number of seconds in {bound}, got {value!r}")


@dataclass(frozen=True)
class GilbertElliott:
    """Two-state (good/bad) burst-loss Markov chain, stepped once per packet sent.

    p_good_to_bad: probability of moving from the good to the bad state, per packet
    p_bad_to_good: probability of moving from the bad to the good state, per packet
    loss_good: loss probability in the good state
    loss_bad: loss probability in the bad state

    With ``loss_bad = 1`` and ``loss_good = 0`` the mean burst length is
    ``1 / p_bad_to_good`` packets and the mean loss rate is
    ``p_good_to_bad / (p_good_to_bad + p_bad_to_good)``.
    """

    p_good_to_bad: float
    p_bad_to_good: float
    loss_good: float = 0.0
    loss_bad: float = 1.0

    def __post_init__(self) -> None:
        for name in ("p_good_to_bad", "p_bad_to_good", "loss_good", "loss_bad"):
            _probability(f"GilbertElliott.{name}", getattr(self, name))

    @property
    def stationary_bad(self) -> float:
        """The long-run fraction of packets sent in the bad state."""
        total = self.p_good_to_bad + self.p_bad_to_good
        return self.p_good_to_bad / total if total > 0 else 0.0

    @property
    def mean_loss(self) -> float:
        """The long-run loss probability of the chain alone."""
        bad = self.stationary_bad
        return (1.0 - bad) * self.loss_good + bad * self.loss_bad


@dataclass(frozen=True)
class ChannelConfig:
    """One direction of a link; all defaults give a perfect channel.

    delay: one-way base delay [s], >= 0
    delay_profile: optional time-varying base delay as piecewise-linear (t [s], delay [s])
        points sorted by t, held constant before the first and after the last point;
        overrides ``delay`` when non-empty. It is evaluated at each packet's send time.
    jitter: jitter scale [s], >= 0: the standard deviation for "normal", the half-width for
        "uniform", the mean for "exponential", the scale for "pareto" (a Lomax law, whose
        mean is ``jitter / (pareto_shape - 1)``)
    jitter_distribution: one of :data:`JITTER_DISTRIBUTIONS`; a negative total delay is
        clipped to 0
    pareto_shape: shape of the "pareto" jitter law (> 0; heavier tail when smaller)
    loss: i.i.d. loss probability, in [0, 1]
    burst: burst loss, applied in addition to ``loss``
    duplicate: probability that a packet is delivered twice (the copy gets its own jitter)
    reorder: probability that a packet is held back by an extra ``reorder_delay``
    reorder_delay: the hold-back of a reordered packet [s]
    fifo: never deliver out of send order (jitter then only bunches packets)
    bandwidth_bps: serialisation rate [bit/s]; packets queue behind each other
    queue_limit_s: drop-tail: a packet that would wait longer than this in the bandwidth
        queue is dropped [s]
    outages: [start, end) intervals [s] in which every packet sent is lost (end may be inf)
    """

    delay: float = 0.0
    delay_profile: tuple[tuple[float, float], ...] = ()
    jitter: float = 0.0
    jitter_distribution: str = "normal"
    pareto_shape: float = 3.0
    loss: float = 0.0
    burst: GilbertElliott | None = None
    duplicate: float = 0.0
    reorder: float = 0.0
    reorder_delay: float = 0.0
    fifo: bool = False
    bandwidth_bps: float = math.inf
    queue_limit_s: float = 1.0
    outages: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        _non_negative("delay", self.delay)
        _non_negative("jitter", self.jitter)
        _non_negative("reorder_delay", self.reorder_delay)
        _non_negative("queue_limit_s", self.queue_limit_s, allow_inf=True)
        for name in ("loss", "duplicate", "reorder"):
            _probability(name, getattr(self, name))
        if self.jitter_distribution not in JITTER_DISTRIBUTIONS:
            raise ConfigError(
                f"jitter_distribution must be one of {', '.join(JITTER_DISTRIBUTIONS)}, "
                f"got {self.jitter_distribution!r}"
            )
        shape = self.pareto_shape
        if not (isinstance(shape, Real) and math.isfinite(shape) and shape > 0):
            raise ConfigError(f"pareto_shape must be a finite number > 0, got {shape!r}")
        if self.burst is not None and not isinstance(self.burst, GilbertElliott):
            raise ConfigError(f"burst must be a GilbertElliott or None, got {self.burst!r}")
        if not isinstance(self.fifo, bool):
            raise ConfigError(f"fifo must be True or False, got {self.fifo!r}")
        bw = self.bandwidth_bps
        if not (isinstance(bw, Real) and bw > 0):
            raise ConfigError(f"bandwidth_bps must be in (0, inf] bit/s, got {bw!r}")
        object.__setattr__(self, "delay_profile", _profile(self.delay_profile))
        object.__setattr__(self, "outages", _outages(self.outages))


def _pairs(name: str, value: object, *, inf_end: bool = False) -> tuple[tuple[float, float], ...]:
    try:
        pairs = tuple((float(a), float(b)) for a, b in value)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a sequence of (float, float) pairs, got {value!r}") from None
    for a, b in pairs:
        if not (math.isfinite(a) and (math.isfinite(b) or (inf_end and b == math.inf))):
            raise ConfigError(f"{name} must hold finite numbers only, got {(a, b)!r}")
    return pairs


def _profile(value: object) -> tuple[tuple[float, float], ...]:
    points = _pairs("delay_profile", value)
    for i, (t, d) in enumerate(points):
        if d < 0:
            raise ConfigError(f"delay_profile delays must be in [0, inf) s, got {d!r} at t={t!r}")
        if i and t < points[i - 1][0]:
            raise ConfigError(
                f"delay_profile must be sorted by time (non-decreasing t), but t={t!r} "
                f"follows t={points[i - 1][0]!r}"
            )
    return points


def _outages(value: object) -> tuple[tuple[float, float], ...]:
    intervals = _pairs("outages", value, inf_end=True)
    for start, end in intervals:
        if end <= start:
            raise ConfigError(f"an outage [start, end) needs end > start [s], got ({start!r}, {end!r})")
    return intervals


def delay_function(profile: tuple[tuple[float, float], ...]) -> Callable[[float], float]:
    """The base delay [s] as a function of send time [s], for a non-empty sorted profile."""
    times = [p[0] for p in profile]
    delays = [p[1] for p in profile]
    last = len(times)

    def delay_at(t: float) -> float:
        i = bisect_right(times, t)
        if i == 0:
            return delays[0]
        if i == last:
            return delays[-1]
        t0 = times[i - 1]
        d0 = delays[i - 1]
        return d0 + (delays[i] - d0) * (t - t0) / (times[i] - t0)

    return delay_at


def uniform_stream(rng: np.random.Generator) -> Iterator[float]:
    """An endless stream of uniform [0, 1) floats, drawn from ``rng`` in blocks."""
    return chain.from_iterable(map(lambda _: rng.random(BLOCK_SIZE).tolist(), count()))


def jitter_stream(config: ChannelConfig, rng: np.random.Generator) -> Iterator[float]:
    """An endless stream of jitter draws [s] for ``config``, drawn from ``rng`` in blocks."""
    scale = config.jitter
    kind = config.jitter_distribution
    shape = config.pareto_shape

    def block(_: int) -> list[float]:
        if kind == "normal":
            values = rng.standard_normal(BLOCK_SIZE) * scale
        elif kind == "uniform":
            values = rng.uniform(-scale, scale, BLOCK_SIZE)
        elif kind == "exponential":
            values = rng.exponential(scale, BLOCK_SIZE)
        else:
            values = rng.pareto(shape, BLOCK_SIZE) * scale
        result: list[float] = values.tolist()
        return result

    return chain.from_iterable(map(block, count()))
