import numpy as np
import pytest

from lagless.clock import NAMED_RATES, TICK, Rate, RateError, Scheduler, rate, ticks_for
from lagless.errors import ConfigError


def test_rates_are_whole_ticks():
    assert Rate.from_hz(1000).period == 1
    assert Rate.from_hz(50).period == 20
    assert Rate.from_hz(1000 / 3).period == 3
    assert Rate(20).hz == 50.0
    assert Rate(20).dt == pytest.approx(0.02)


@pytest.mark.parametrize("hz", [15.0, 300.0, 2000.0, 0.0, -5.0, float("nan")])
def test_other_rates_are_refused_with_the_valid_ones_named(hz):
    with pytest.raises(RateError) as info:
        Rate.from_hz(hz)
    if np.isfinite(hz) and 0 < hz < 1000:
        assert "Hz" in str(info.value) and "ticks" in str(info.value)
        assert "haptics" in str(info.value)


def test_named_rates():
    assert rate("haptics") == Rate(1)
    assert rate("tof").hz == 50
    for r in NAMED_RATES.values():
        assert isinstance(r.period, int) and r.period >= 1
    with pytest.raises(RateError, match="named rates"):
        rate("camera")


@pytest.mark.parametrize("period", [0, -1, 1.5, True])
def test_bad_period(period):
    with pytest.raises(RateError):
        Rate(period)


def test_components_run_at_their_rates_in_order():
    calls: list[tuple[str, int]] = []
    s = Scheduler()
    s.add("fast", "haptics", lambda k, t: calls.append(("fast", k)))
    s.add("slow", Rate(10), lambda k, t: calls.append(("slow", k)), phase=3)
    timing = s.run(100)
    assert timing.ticks == 100 and timing.sim_time_s == pytest.approx(100 * TICK)
    assert [k for n, k in calls if n == "fast"] == list(range(100))
    assert [k for n, k in calls if n == "slow"] == list(range(3, 100, 10))
    # within a tick, the component added first runs first
    assert calls.index(("fast", 3)) < calls.index(("slow", 3))
    assert s.tick == 100 and s.time == pytest.approx(0.1)


def test_scheduler_passes_time_and_is_deterministic():
    def trace() -> list[float]:
        out: list[float] = []
        s = Scheduler()
        s.add("a", 250, lambda k, t: out.append(t))
        s.run(50)
        s.run(50)  # a second call continues where the first stopped
        return out

    first = trace()
    assert first == trace()
    assert first == [k * TICK for k in range(0, 100, 4)]


def test_scheduler_refuses_bad_components():
    s = Scheduler()
    s.add("a", 1000, lambda k, t: None)
    with pytest.raises(ConfigError, match="already"):
        s.add("a", 1000, lambda k, t: None)
    with pytest.raises(ConfigError, match="phase"):
        s.add("b", Rate(5), lambda k, t: None, phase=5)
    with pytest.raises(RateError):
        s.add("c", 15, lambda k, t: None)


def test_profile_and_progress_and_stop():
    s = Scheduler()
    s.add("a", 1000, lambda k, t: None)
    seen: list[int] = []
    timing = s.run(250, profile=True, on_progress=seen.append, progress_every=100)
    assert seen == [100, 200]
    assert timing.component_cost_s["a"].shape == (250,)
    stopped = s.run(1000, should_stop=lambda: True, progress_every=10)
    assert stopped.ticks == 10


def test_wall_clock_pacing_records_lateness():
    s = Scheduler()
    s.add("a", 1000, lambda k, t: None)
    timing = s.run(100, wall_clock=True)
    assert timing.lateness is not None
    assert timing.lateness.ticks == 100
    # 100 ticks of 1 ms cannot finish much sooner than 99 ms
    assert timing.wall_time_s >= 0.099
    assert 0 <= timing.lateness.p50_s <= timing.lateness.p99_s <= timing.lateness.max_s
    assert timing.real_time_factor < 1.1


def test_ticks_for():
    assert ticks_for(1.0) == 1000
    assert ticks_for(0.0015) == 2
    with pytest.raises(ConfigError):
        ticks_for(-1.0)
