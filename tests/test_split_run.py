"""Split runs (lagless.split_run): the robot site in a forked process gives exactly the run
of one process, ends on the same tick, and fails with a readable error."""

from __future__ import annotations

import dataclasses
import multiprocessing

import numpy as np
import pytest

from lagless.clock import Scheduler
from lagless.config import apply_overrides
from lagless.link import SimulatedLink
from lagless.link.stats import ChannelStats
from lagless.split_run import SplitRunError, run_split, split_window
from lagless.systems.space.cad import robot_home
from lagless.systems.space.catching import SpaceCatching, _stopper, draw_launch
from lagless.systems.space.interceptor import InterceptingOperator
from lagless.systems.space.trial import OPERATOR_SITE, ROBOT_SITE, run_trial

pytestmark = pytest.mark.skipif(
    "fork" not in multiprocessing.get_all_start_methods(), reason="split runs need fork"
)


def _trial(split: bool, *overrides: str, seed: int = 0, length: float = 4.0, stop: bool = True):
    scenario = SpaceCatching()
    config = apply_overrides(scenario.default_config(), ["delay=1", f"link.split_sites={split}", *overrides])
    home = robot_home()
    draw, trial = np.random.default_rng(seed).spawn(2)
    launch = draw_launch(config, home, draw)

    def hand(display, mapping, r):
        return InterceptingOperator(config.arm, display, config.intercept, mapping, rng=r)

    rule = _stopper(config, home) if stop else None
    return run_trial(config.setup(), launch, hand, launch.time + length, trial, should_stop=rule)


def _same_stats(a: ChannelStats, b: ChannelStats) -> None:
    assert dataclasses.asdict(a) == dataclasses.asdict(b)


@pytest.mark.parametrize("overrides", [(), ("link.loss=0.2",)])
def test_a_split_trial_is_the_trial_of_one_process(overrides):
    """Every series, the world's verdicts, what the local side received and both directions'
    link counters are equal, not close: the sites see the same packets at the same ticks."""
    one, split = _trial(False, *overrides), _trial(True, *overrides)
    assert split.timing.ticks == one.timing.ticks
    np.testing.assert_array_equal(split.time, one.time)
    assert split.series.keys() == one.series.keys()
    for name in one.series:
        np.testing.assert_array_equal(split.series[name], one.series[name], err_msg=name)
    assert split.impacts == one.impacts and split.caught == one.caught
    assert split.arrivals == one.arrivals and split.switches == one.switches
    _same_stats(split.link.forward.stats, one.link.forward.stats)
    _same_stats(split.link.backward.stats, one.link.backward.stats)
    assert split.link.forward.stats.delivered_packets > 1000


def test_a_split_trial_ends_on_the_tick_its_stop_rule_says():
    """The stop rule (the catch, then ``after_catch``) is polled on the robot site; the
    operator's site stops on the same tick, short of the time limit."""
    one, split = _trial(False, length=20.0), _trial(True, length=20.0)
    assert one.caught and split.timing.ticks == one.timing.ticks < 20_000
    assert len(split.time) == len(one.time)


def test_a_split_trial_without_a_stop_rule_runs_its_last_part_window():
    """2.537 s: 25 whole windows and a last one of 37 ticks, on both sites."""
    one, split = _trial(False, length=2.037, stop=False), _trial(True, length=2.037, stop=False)
    assert split.timing.ticks == one.timing.ticks == 2537
    for name in one.series:
        np.testing.assert_array_equal(split.series[name], one.series[name], err_msg=name)
    _same_stats(split.link.backward.stats, one.link.backward.stats)


def test_split_window_needs_a_delay_bounded_below():
    rng = np.random.default_rng(0)
    assert split_window(SimulatedLink.symmetric(1.0, rng)) == 100  # 500 ticks one way
    assert split_window(SimulatedLink.symmetric(0.2, rng)) == 100  # 100 ticks: just enough
    assert split_window(SimulatedLink.symmetric(0.19, rng)) == 0
    assert split_window(SimulatedLink.symmetric(0.0, rng)) == 0
    assert split_window(SimulatedLink.symmetric(1.0, rng, jitter=0.01)) == 0  # jitter: no bound


def test_a_failing_robot_site_is_a_readable_error_not_a_hang():
    link = SimulatedLink.symmetric(1.0, np.random.default_rng(0))
    local, remote = Scheduler(), Scheduler()
    local.add("idle", "haptics", lambda tick, t: None)

    def breaks(tick: int, t: float) -> None:
        if tick == 250:
            raise RuntimeError("the world broke at tick 250")

    remote.add("world", "haptics", breaks)
    with pytest.raises(SplitRunError, match="the world broke at tick 250"):
        run_split(local, remote, link, 1000, 100, remote_result=lambda: None)


def test_split_run_refuses_a_window_longer_than_the_delay():
    link = SimulatedLink.symmetric(0.2, np.random.default_rng(0))
    with pytest.raises(ValueError, match="least one-way delay"):
        run_split(Scheduler(), Scheduler(), link, 10, 150, remote_result=lambda: None)


def test_combined_stats_take_each_counter_from_where_it_is_kept():
    sender, receiver = ChannelStats(), ChannelStats()
    sender.count_sent(10, 0.5)
    sender.lost_random = 2
    receiver.delivered_packets, receiver.latencies = 1, [0.5]
    both = ChannelStats.combined(sender, receiver)
    assert (both.sent_packets, both.lost_random, both.delivered_packets, both.latencies) == (1, 2, 1, [0.5])


def test_a_failing_operator_site_raises_its_own_error_not_a_hang():
    """The robot site, waiting for packets that never come, sees the pipe close and exits;
    run_split waits for it before the error goes on."""
    link = SimulatedLink.symmetric(1.0, np.random.default_rng(0))
    local, remote = Scheduler(), Scheduler()
    remote.add("idle", "haptics", lambda tick, t: None)

    def breaks(tick: int, t: float) -> None:
        if tick == 150:
            raise RuntimeError("the hand broke at tick 150")

    local.add("hand", "haptics", breaks)
    with pytest.raises(RuntimeError, match="the hand broke at tick 150"):
        run_split(local, remote, link, 100_000, 100, remote_result=lambda: None)


def test_the_sites_component_lists_name_every_component_of_a_trial():
    """The bench groups a trial's costs by OPERATOR_SITE and ROBOT_SITE: they must name every
    component, each in one of them."""
    scenario = SpaceCatching()
    config = apply_overrides(scenario.default_config(), ["delay=1", "trials=1", "duration=1"])
    costs = scenario.run(config, seed=0, profile=True).timing.component_cost_s
    assert set(costs) == set(OPERATOR_SITE) | set(ROBOT_SITE)
    assert not set(OPERATOR_SITE) & set(ROBOT_SITE)


def test_combined_stats_of_a_live_link_take_the_losses_from_the_receiver():
    sender, receiver = ChannelStats(), ChannelStats()
    sender.count_sent(10, 0.5)
    sender.lost_random, receiver.lost_random = 5, 2  # a live link draws its losses on arrival
    both = ChannelStats.combined(sender, receiver, impaired_by="receiver")
    assert (both.sent_packets, both.lost_random) == (1, 2)
    assert both.sent_packets_by_second is not sender.sent_packets_by_second  # its own lists
