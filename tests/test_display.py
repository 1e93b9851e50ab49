"""The operator's display: sources per feedback condition, and frames at the display rate."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.clock import TICK, rate
from lagless.errors import ConfigError, RateError
from lagless.systems.space.display import DISPLAY_MODES, Display, DisplayMode, PodView, display_mode
from lagless.systems.space.pod import PodParams
from lagless.systems.space.pod_state import PodStateEstimate

PERIOD = rate("display").period  # 17 ticks


def _pod(x: float) -> PodView:
    return PodView(np.array((x, x + 0.5)), np.array((-x, 2 * x)), 0.1 * x)


def _feed(display: Display, t: float, pod_local: PodView | None = None) -> None:
    """Every source distinct: delayed pod at x=1, predicted at x=2, local at x=3; the robot
    delayed at (10, 10), predicted at (20, 20)."""
    display.feed(
        t,
        pod_delayed=_pod(1.0),
        pod_predicted=_pod(2.0),
        robot_delayed=(10.0, 10.0, 0.3),  # a 3-vector is cut to x, y
        robot_predicted=np.array((20.0, 20.0)),
        pod_local=pod_local,
    )


@pytest.mark.parametrize(
    ("mode", "pod_x", "robot_x", "sources"),
    [
        ("none", 1.0, 10.0, ("delayed", "delayed")),
        ("robot_only", 1.0, 20.0, ("delayed", "predicted")),
        ("full", 2.0, 20.0, ("predicted", "predicted")),
    ],
)
def test_each_mode_shows_its_sources(mode, pod_x, robot_x, sources):
    display = Display(mode)
    _feed(display, 0.0)
    scene = display.shown(0.0)
    expected = _pod(pod_x)
    np.testing.assert_array_equal(scene.pod_position, expected.position)
    np.testing.assert_array_equal(scene.pod_velocity, expected.velocity)
    assert scene.pod_yaw == expected.yaw
    np.testing.assert_array_equal(scene.robot_position, (robot_x, robot_x))
    assert (scene.pod_source, scene.robot_source) == sources
    assert scene.pod_known and scene.robot_known and scene.time == 0.0


def test_full_mode_shows_the_local_model_while_it_is_active():
    for mode, pod_x in (("full", 3.0), ("robot_only", 1.0), ("none", 1.0)):
        display = Display(mode)
        _feed(display, 0.0, pod_local=_pod(3.0))
        scene = display.shown(0.0)
        assert scene.pod_position[0] == pod_x
        assert scene.pod_source == ("local" if mode == "full" else "delayed")


def test_unknown_sources_show_nothing_and_a_blank_screen_before_the_first_frame():
    display = Display(DisplayMode.FULL)
    blank = display.shown(5.0)
    assert blank.time == -math.inf and not blank.pod_known and not blank.robot_known
    display.feed(0.0, pod_delayed=_pod(1.0), robot_delayed=(1.0, 1.0))  # no prediction yet
    scene = display.shown(0.0)
    assert not scene.pod_known and not scene.robot_known
    assert np.all(np.isnan(scene.pod_position)) and math.isnan(scene.pod_yaw)


def test_frames_are_drawn_only_at_the_display_rate_and_held_between():
    display = Display("full")
    n = 200
    shown = []
    for k in range(n):
        t = k * TICK
        display.feed(t, pod_predicted=_pod(t), robot_predicted=(t, 0.0))
        shown.append(display.shown(t))
    assert PERIOD == 17
    assert display.frames == len(range(0, n, PERIOD))
    for k, scene in enumerate(shown):
        drawn = (k // PERIOD) * PERIOD  # the last display tick
        assert scene.time == pytest.approx(drawn * TICK)
        np.testing.assert_allclose(scene.pod_position, _pod(drawn * TICK).position)
        assert scene.robot_position[0] == pytest.approx(drawn * TICK)


def test_a_late_first_feed_waits_for_the_next_display_tick_and_phase_shifts_frames():
    display = Display("none", phase=5)
    times = set()
    for k in range(3, 60):
        display.feed(k * TICK, pod_delayed=_pod(k), robot_delayed=(k, 0.0))
        times.add(display.shown(k * TICK).time)
    assert sorted(round(t / TICK) for t in times if t > -math.inf) == [5, 22, 39, 56]
    assert -math.inf in times  # ticks 3 and 4: nothing drawn yet


def test_a_skipped_display_tick_is_drawn_at_the_next_feed():
    display = Display("none")
    display.feed(0.0, pod_delayed=_pod(0.0))
    display.feed(20 * TICK, pod_delayed=_pod(20.0))  # tick 17 was not fed
    assert display.shown(20 * TICK).time == pytest.approx(20 * TICK)
    display.feed(33 * TICK, pod_delayed=_pod(33.0))  # next due: 34
    assert display.shown(33 * TICK).time == pytest.approx(20 * TICK)
    display.feed(34 * TICK, pod_delayed=_pod(34.0))
    assert display.shown(34 * TICK).time == pytest.approx(34 * TICK)


def test_shown_gives_the_frame_on_screen_at_that_time():
    display = Display("none")
    display.feed(0.0, pod_delayed=_pod(0.0))
    display.feed(17 * TICK, pod_delayed=_pod(17.0))
    assert display.shown(16 * TICK).pod_position[0] == 0.0
    assert display.shown(17 * TICK).pod_position[0] == 17.0
    assert display.shown(-1.0).time == -math.inf


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.integers(1, 40), min_size=1, max_size=60),
    st.sampled_from(DISPLAY_MODES),
    st.integers(0, PERIOD - 1),
)
def test_the_shown_frame_is_never_newer_than_now_nor_older_than_a_period_when_fed_every_tick(
    gaps, mode, phase
):
    display = Display(mode, phase=phase)
    tick = 0
    for gap in gaps:
        for k in range(tick, tick + gap):
            display.feed(k * TICK, pod_delayed=_pod(k), pod_predicted=_pod(k), robot_predicted=(k, 0))
        tick += gap
        now = (tick - 1) * TICK
        scene = display.shown(now)
        if tick - 1 < phase:
            assert scene.time == -math.inf
            continue
        drawn = round(scene.time / TICK)
        assert drawn % PERIOD == phase and 0 <= tick - 1 - drawn < PERIOD
        assert scene.pod_position[0] == drawn  # the content is what was fed on that tick


def test_the_display_rate_can_be_changed_and_bad_settings_are_refused():
    assert Display("full", every=50.0).rate.period == 20
    with pytest.raises(RateError):
        Display("full", every=60.0)  # 16.67 ticks
    with pytest.raises(ConfigError, match="none, robot_only, full"):
        Display("delayed")
    with pytest.raises(ConfigError, match="phase"):
        Display("full", phase=17)
    with pytest.raises(ConfigError, match="robot_delayed"):
        Display("none").feed(0.0, robot_delayed=(1.0,))
    assert display_mode("robot_only") is DisplayMode.ROBOT_ONLY


def test_pod_views_from_the_model_state_and_from_an_estimate():
    # body velocity (1, 0) at yaw π/2: world velocity (0, 1) in the physical reading of eq. (1)
    view = PodView.from_state((0.1, 0.2, math.pi / 2, 1.0, 0.0, 0.3))
    np.testing.assert_allclose(view.position, (0.1, 0.2))
    np.testing.assert_allclose(view.velocity, (0.0, 1.0), atol=1e-12)
    assert view.yaw == pytest.approx(math.pi / 2)
    printed = PodView.from_state((0.1, 0.2, math.pi / 2, 1.0, 0.0, 0.3), PodParams(convention="printed"))
    np.testing.assert_allclose(printed.velocity, (0.0, -1.0), atol=1e-12)
    estimate = PodStateEstimate(1.0, 0.3, 0.4, 0.5, -0.2, -0.3, 0.0, True)
    view = PodView.from_estimate(estimate)
    np.testing.assert_allclose(view.position, (0.3, 0.4))
    np.testing.assert_allclose(view.velocity, (-0.2, -0.3))
    assert view.yaw == 0.5


def test_due_says_exactly_when_a_feed_draws():
    display = Display("none", phase=3)
    for k in range(100):
        t = k * TICK
        due = display.due(t)
        before = display.frames
        display.feed(t, pod_delayed=_pod(t), robot_delayed=(0.0, 0.0))
        assert due == (display.frames > before)
