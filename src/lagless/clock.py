"""Rates and the tick scheduler, in simulated or wall-clock time.

Everything in lagless runs on a base tick of 1 ms. A component runs every ``period``
ticks; a rate that is not an integer number of ticks is refused. The scheduler calls the
components of each tick in the order they were added, so a simulated run is
deterministic. The same loop can be paced by the wall clock for live runs: it waits for
each tick's absolute deadline (sleep, then spin for the last fraction of a millisecond)
and records how late each tick started.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from lagless.errors import ConfigError, RateError

__all__ = [
    "NAMED_RATES",
    "TICK",
    "Lateness",
    "Rate",
    "RunTiming",
    "Scheduler",
    "rate",
    "ticks_for",
]

TICK = 0.001
"""The base tick [s]."""

_TICKS_PER_SECOND = 1000


@dataclass(frozen=True)
class Rate:
    """A rate given as an integer number of base ticks per period.

    period: ticks between two runs (>= 1); the rate is ``1000 / period`` Hz.
    """

    period: int

    def __post_init__(self) -> None:
        if not isinstance(self.period, int) or isinstance(self.period, bool) or self.period < 1:
            raise RateError(f"a rate's period must be a positive whole number of ticks, got {self.period!r}")

    @property
    def hz(self) -> float:
        """The rate [Hz]."""
        return _TICKS_PER_SECOND / self.period

    @property
    def dt(self) -> float:
        """The period [s]."""
        return self.period * TICK

    @classmethod
    def from_hz(cls, hz: float) -> Rate:
        """The rate of ``hz`` [Hz]; refused unless 1000 / hz is a whole number of ticks."""
        if not np.isfinite(hz) or hz <= 0:
            raise RateError(f"a rate must be a positive number of Hz, got {hz!r}")
        ticks = _TICKS_PER_SECOND / hz
        whole = round(ticks)
        if whole >= 1 and abs(ticks - whole) <= 1e-9 * ticks:
            return cls(int(whole))
        below = max(1, int(np.floor(ticks)))
        above = below + 1
        raise RateError(
            f"{hz:g} Hz is {ticks:.3f} ticks of 1 ms, not a whole number; valid rates are "
            f"1000/n Hz, the nearest being {1000 / below:.6g} Hz ({below} ticks) and "
            f"{1000 / above:.6g} Hz ({above} ticks); named rates: {', '.join(sorted(NAMED_RATES))}"
        )

    def __str__(self) -> str:
        return f"{self.hz:.6g} Hz ({self.period} ticks)"


NAMED_RATES: dict[str, Rate] = {
    "haptics": Rate(1),  # 1 kHz haptic loop
    "robot_control": Rate(1),  # 1 kHz robot control
    "tof": Rate(20),  # 50 Hz time-of-flight camera
    # The three below are nominally 15, 30 and 60 Hz; those are not whole numbers of
    # 1 ms ticks, so the nearest whole periods are used (14.93, 30.30 and 58.82 Hz).
    "stereo": Rate(67),
    "fiducial": Rate(33),
    "display": Rate(17),
}


def rate(spec: str | float | Rate) -> Rate:
    """A :class:`Rate` from a name in :data:`NAMED_RATES`, a number of Hz, or a Rate."""
    if isinstance(spec, Rate):
        return spec
    if isinstance(spec, str):
        try:
            return NAMED_RATES[spec]
        except KeyError:
            raise RateError(
                f"unknown rate name {spec!r}; named rates: {', '.join(sorted(NAMED_RATES))}"
            ) from None
    return Rate.from_hz(float(spec))


def ticks_for(duration: float) -> int:
    """The number of whole ticks in ``duration`` [s] (rounded to the nearest tick)."""
    if not np.isfinite(duration) or duration < 0:
        raise ConfigError(f"a duration must be a finite number of seconds >= 0, got {duration!r}")
    return round(duration / TICK)


StepFn = Callable[[int, float], None]
"""A component's step: called with the tick index and the simulated time [s]."""


@dataclass
class _Component:
    name: str
    rate: Rate
    phase: int
    step: StepFn
    cost_ns: list[int] = field(default_factory=list)


class Lateness(NamedTuple):
    """How late the ticks of a wall-clock run started, against their absolute deadlines."""

    p50_s: float
    p99_s: float
    max_s: float
    missed: int  # ticks that started a whole tick or more after their deadline
    ticks: int


class RunTiming(NamedTuple):
    """What a scheduler run took."""

    ticks: int
    sim_time_s: float
    wall_time_s: float
    lateness: Lateness | None  # None for a simulated (unpaced) run
    component_cost_s: dict[str, np.ndarray]  # per-call cost [s] of each component, if profiled

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else float("inf")


class Scheduler:
    """Runs components at their rates, tick by tick.

    Components added earlier run earlier within a tick. A component with period P and
    phase k runs on the ticks where ``tick % P == k``.
    """

    def __init__(self) -> None:
        self._components: list[_Component] = []
        self._tick = 0

    @property
    def tick(self) -> int:
        """The index of the next tick to run."""
        return self._tick

    @property
    def time(self) -> float:
        """The simulated time of the next tick [s]."""
        return self._tick * TICK

    def add(self, name: str, every: str | float | Rate, step: StepFn, *, phase: int = 0) -> None:
        """Run ``step(tick, t)`` at the rate ``every`` (a name, Hz, or :class:`Rate`)."""
        r = rate(every)
        if any(c.name == name for c in self._components):
            raise ConfigError(f"a component named {name!r} is already scheduled")
        if not 0 <= phase < r.period:
            raise ConfigError(f"phase must be in [0, {r.period}) ticks for {r}, got {phase}")
        self._components.append(_Component(name, r, phase, step))

    @property
    def names(self) -> list[str]:
        """The component names, in run order."""
        return [c.name for c in self._components]

    def run(
        self,
        n_ticks: int,
        *,
        wall_clock: bool = False,
        spin_s: float = 0.0002,
        profile: bool = False,
        on_progress: Callable[[int], None] | None = None,
        progress_every: int = 100,
        should_stop: Callable[[], bool] | None = None,
    ) -> RunTiming:
        """Run ``n_ticks`` ticks.

        wall_clock: pace each tick to its absolute deadline and record lateness.
        spin_s: in wall-clock mode, busy-wait for this last part of the wait [s].
        profile: record the cost of every component call.
        on_progress: called with the number of ticks done, every ``progress_every`` ticks.
        should_stop: polled every ``progress_every`` ticks; a true answer ends the run early.
        """
        if n_ticks < 0:
            raise ConfigError(f"n_ticks must be >= 0, got {n_ticks}")
        comps = self._components
        for c in comps:
            c.cost_ns = []
        lateness: list[float] = []
        start_tick = self._tick
        wall0 = time.perf_counter()
        perf_ns = time.perf_counter_ns
        plan = [(c.rate.period, c.phase, c.step, c.cost_ns) for c in comps]
        for done in range(1, n_ticks + 1):
            k = self._tick
            t = k * TICK
            if wall_clock:
                deadline = wall0 + (k - start_tick) * TICK
                lateness.append(_wait_until(deadline, spin_s))
            for period, phase, step, cost in plan:
                if k % period == phase:
                    if profile:
                        t0 = perf_ns()
                        step(k, t)
                        cost.append(perf_ns() - t0)
                    else:
                        step(k, t)
            self._tick = k + 1
            if done % progress_every == 0:
                if on_progress is not None:
                    on_progress(done)
                if should_stop is not None and should_stop():
                    break
        wall = time.perf_counter() - wall0
        ran = self._tick - start_tick
        costs = {c.name: np.asarray(c.cost_ns, dtype=float) * 1e-9 for c in comps} if profile else {}
        return RunTiming(ran, ran * TICK, wall, _lateness(lateness) if wall_clock else None, costs)


def _wait_until(deadline: float, spin_s: float) -> float:
    """Sleep, then spin, until ``deadline`` (perf_counter seconds); return the lateness [s]."""
    now = time.perf_counter()
    if deadline - now > spin_s:
        time.sleep(deadline - now - spin_s)
    while (now := time.perf_counter()) < deadline:
        pass
    return now - deadline


def _lateness(samples: list[float]) -> Lateness:
    if not samples:
        return Lateness(0.0, 0.0, 0.0, 0, 0)
    a = np.asarray(samples)
    return Lateness(
        float(np.percentile(a, 50)),
        float(np.percentile(a, 99)),
        float(a.max()),
        int(np.count_nonzero(a >= TICK)),
        len(samples),
    )
