"""The operator side's watch on the link (lagless.local.LinkWatch): a held force fades out
when the robot side falls silent, passively, and comes back without a jump."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.clock import TICK
from lagless.local import LinkLossParams, LinkWatch

PARAMS = LinkLossParams(timeout=0.25, fade=0.2, settle=0.5, budget=0.0)


def run(watch: LinkWatch, heard: list[bool], force: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    return np.array([watch.shown(k * TICK, h, force, velocity) for k, h in enumerate(heard)])


def test_a_silent_link_fades_the_force_out_within_the_timeout_and_the_fade() -> None:
    watch = LinkWatch(PARAMS)
    heard = [True] * 500 + [False] * 1000  # the robot side falls silent at 0.5 s
    shown = run(watch, heard, np.array((2.0, -0.6, 0.1)), np.zeros(3))
    last = 499 * TICK
    assert np.allclose(shown[:750], (2.0, -0.6, 0.1))  # up to the timeout: as it is
    after = round((last + PARAMS.timeout + PARAMS.fade) / TICK) + 2
    assert np.linalg.norm(shown[after:], axis=1).max() < 0.1
    assert watch.down and watch.losses == 1 and watch.weight == 0.0
    assert "faded out" in watch.status()


def test_the_force_comes_back_without_a_jump() -> None:
    watch = LinkWatch(PARAMS)
    heard = [True] * 100 + [False] * 600 + [True] * 400
    shown = np.linalg.norm(run(watch, heard, np.array((0.0, 0.0, 3.0)), np.zeros(3)), axis=1)
    assert np.abs(np.diff(shown)).max() <= 3.0 * TICK / PARAMS.fade + 1e-12  # never a step
    assert shown[-1] == pytest.approx(3.0) and not watch.down


def test_a_model_that_stays_valid_goes_on_being_rendered_but_the_watch_says_so() -> None:
    watch = LinkWatch(PARAMS, fades=False)
    shown = run(watch, [True] * 10 + [False] * 600, np.array((1.0, 0.0, 0.0)), np.zeros(3))
    assert np.allclose(shown, (1.0, 0.0, 0.0))
    assert watch.down and watch.status() == "link down: rendering the last model"


def test_nothing_heard_yet_is_not_a_lost_link() -> None:
    watch = LinkWatch(PARAMS)
    shown = run(watch, [False] * 1000, np.array((1.0, 0.0, 0.0)), np.zeros(3))
    assert np.allclose(shown, (1.0, 0.0, 0.0)) and not watch.down


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
    st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3),
    st.floats(0.0, 3.0),
)
def test_the_fade_never_does_net_work_on_the_operator(force, velocity, swing) -> None:
    """Whatever the hand does while the force fades (a constant velocity plus a swing), the
    shown force puts no net energy into it from the moment the link is lost."""
    watch = LinkWatch(PARAMS)
    f = np.array(force) * 10.0
    for k in range(100):
        watch.shown(k * TICK, True, f, np.zeros(3))
    work = 0.0
    for k in range(100, 1000):
        v = np.array(velocity) * np.cos(swing * k * TICK * 2 * np.pi)
        shown = watch.shown(k * TICK, False, f, v)
        if watch.down:
            work += float(shown @ v) * TICK
    assert work <= 1e-12
    assert watch.weight == 0.0


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
    st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3),
    st.floats(0.0, 3.0),
    st.integers(300, 700),
)
def test_a_loss_and_return_never_does_net_work_on_the_operator(force, velocity, swing, back) -> None:
    """The link lost at 0.1 s and back after ``back`` ms, the hand moving as it likes: from
    the loss until the force has been whole again for the settling time, the shown force puts
    no more net energy into the hand than one ramp's worth (the weight steps back down the
    ramp rather than jump). A hand pushed along by the force for ever keeps it off: the
    return waits until the port allows it."""
    watch = LinkWatch(PARAMS)
    f = np.array(force) * 10.0
    work = 0.0
    for k in range(2500):
        t = k * TICK
        heard = k < 100 or k >= 100 + back
        v = np.array(velocity) * np.cos(swing * t * 2 * np.pi)
        before = watch.guarding
        shown = watch.shown(t, heard, f, v)
        if before or watch.guarding:  # this tick's force was shown under the observer
            work += float(shown @ v) * TICK
    ramp = float(np.linalg.norm(f) * np.linalg.norm(velocity)) * PARAMS.fade  # [J]
    assert work <= ramp + 1e-9
    assert watch.losses == 1 and not watch.down
