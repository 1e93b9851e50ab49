"""The intercepting operator: a simulated human catching a scripted pod from what a display
shows, on the Omni device model with the catching fixtures (space paper, Sec. IV-A).

The closed loop of these tests: every 1 ms tick, the display is fed with what the local
side would know (the vision measurement delayed by the backward delay d/2, its
constant-velocity propagation over the round trip d as the prediction, the robot's
measured position delayed by d, the virtual robot = the command now); the operator pushes
the handle; the fixtures push back; the device moves. The real robot follows the device
one forward delay d/2 later (an ideal position servo). A pod *arrives* when its centre
crosses the contact line; the gripper is *there* when the real robot is within 5 mm of the
point of the interception line in front of that crossing.
"""

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.clock import TICK
from lagless.errors import ConfigError
from lagless.operators import HapticDevice, OperatorParams, device_preset
from lagless.scenarios.loop import Hand
from lagless.systems.space.display import Display, PodView, Scene
from lagless.systems.space.fixtures import catching_fixtures
from lagless.systems.space.interceptor import (
    DeviceMapping,
    InterceptingOperator,
    InterceptParams,
    predict_interception,
)

ARM = OperatorParams()
DEFAULT = InterceptParams()
EARLY = dataclasses.replace(DEFAULT, horizon=5.0)  # commits as soon as it sees the approach
MAPPING = DeviceMapping()
CONTACT_Y = DEFAULT.line_offset + DEFAULT.contact_offset  # the pod centre's y at contact [m]
THERE = 0.005  # [m]


def heading(speed: float, degrees: float, side: int = 1) -> np.ndarray:
    """A velocity towards the robot (−y), ``degrees`` off the x axis, from the +x side (side
    1: moving towards −x) or the −x side (side −1)."""
    a = math.radians(degrees)
    return np.array((-side * speed * math.cos(a), -speed * math.sin(a)))


class Path:
    """A scripted pod: at rest at ``start`` until the first segment begins, then piecewise
    constant velocity; segments are (start time [s], velocity (2,) [m/s])."""

    def __init__(self, start: np.ndarray, segments: list[tuple[float, np.ndarray]]) -> None:
        self.start = np.asarray(start, dtype=float)
        self.segments = segments
        self.corners = [self.start]
        for (t0, v), (t1, _) in itertools.pairwise(segments):
            self.corners.append(self.corners[-1] + v * (t1 - t0))

    def at(self, t: float) -> PodView:
        if t <= self.segments[0][0]:
            return PodView(self.start.copy(), np.zeros(2), 0.0)
        k = max(i for i, (tk, _) in enumerate(self.segments) if tk < t)
        t0, v = self.segments[k]
        return PodView(self.corners[k] + v * (t - t0), v.copy(), 0.0)

    def arrival(self) -> tuple[float, np.ndarray]:
        """When the pod's centre reaches the contact line [s], and the gripper's aim there."""
        for k in range(20000):
            pod = self.at(k * TICK)
            if pod.position[1] <= CONTACT_Y:  # the first tick on or past the line
                crossing = pod.position + pod.velocity * (CONTACT_Y - pod.position[1]) / pod.velocity[1]
                return k * TICK, crossing - DEFAULT.contact_offset * DEFAULT.normal
        raise AssertionError("the pod never arrives")


def straight(speed: float, degrees: float, cross_x: float, travel: float, side: int = 1) -> Path:
    """Pushed at t = 0.5 s from rest, ``travel`` [m] before it crosses the contact line at x."""
    v = heading(speed, degrees, side)
    return Path(np.array((cross_x, CONTACT_Y)) - v / speed * travel, [(0.5, v)])


@dataclasses.dataclass
class Run:
    t: np.ndarray
    handle: np.ndarray  # device positions (n, 3) [m]
    target: np.ndarray  # hand targets (n, 3) [m]
    target_velocity: np.ndarray
    robot: np.ndarray  # the real robot, world (n, 2) [m]
    operator: InterceptingOperator
    fixture_force: float  # the largest fixture force [N]


def simulate(mode: str, delay: float, path: Path, strategy: InterceptParams, t_end: float, rng=None) -> Run:
    device = HapticDevice(device_preset("omni"))
    fixtures = catching_fixtures()
    display = Display(mode)
    operator = InterceptingOperator(ARM, display, strategy, MAPPING, rng=rng)
    hand: Hand = operator  # it is a Hand for OperatorLoop
    n, half = round(t_end / TICK), round(delay / 2 / TICK)
    handle, target, velocity = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
    robot = np.zeros((n, 2))
    largest = 0.0
    for k in range(n):
        t = k * TICK
        handle[k] = device.position
        seen = path.at(t - half * TICK)
        predicted = PodView(seen.position + seen.velocity * 2 * half * TICK, seen.velocity, seen.yaw)
        display.feed(
            t,
            pod_delayed=seen,
            pod_predicted=predicted,
            robot_delayed=MAPPING.to_world(handle[max(0, k - 2 * half)]),
            robot_predicted=MAPPING.to_world(device.position),
        )
        force = hand.hand_force(t, device.position, device.velocity, device.force)
        target[k], velocity[k] = operator.target, operator.target_velocity
        robot[k] = MAPPING.to_world(handle[max(0, k - half)])
        motor = fixtures.force(device.position, device.velocity)
        largest = max(largest, float(np.linalg.norm(motor)))
        device.step_inplace(TICK, force, motor, ARM.hand_mass)
    return Run(np.arange(n) * TICK, handle, target, velocity, robot, operator, largest)


def outcome(run: Run, path: Path) -> tuple[float, float | None]:
    """The gripper's distance from the aim when the pod arrives [m], and how long before the
    arrival it had got there and stayed [s] (None: not there)."""
    t_arrive, aim = path.arrival()
    error = np.linalg.norm(run.robot - aim, axis=1)
    k = round(t_arrive / TICK)
    if error[k] >= THERE:
        return float(error[k]), None
    first = k
    while first > 0 and error[first - 1] < THERE:
        first -= 1
    return float(error[k]), t_arrive - first * TICK


def check_limits(run: Run, strategy: InterceptParams) -> None:
    """The hand target's speed and acceleration stay within the operator's limits."""
    speed = np.linalg.norm(np.diff(run.target, axis=0), axis=1) / TICK
    accel = np.linalg.norm(np.diff(run.target_velocity, axis=0), axis=1) / TICK
    assert speed.max() <= strategy.max_speed * (1 + 1e-6)
    assert accel.max() <= strategy.max_accel * (1 + 1e-3)
    assert np.all(np.isfinite(run.handle))


# --- the strategy's geometry ------------------------------------------------------------


def scene(position, velocity, time=0.0, robot=(0.0, 0.0)) -> Scene:
    return Scene(
        np.array(position, float), np.array(velocity, float), 0.0, np.array(robot, float), time, "", ""
    )


def test_the_aim_is_on_the_interception_line_in_front_of_the_crossing():
    aim = predict_interception(scene((0.5, 0.595), (-0.3, -0.4), time=2.0), EARLY, (0.0, 0.0))
    assert aim is not None
    # the centre has 0.5 m to go in y at 0.4 m/s: 1.25 s, and moves 0.375 m in x meanwhile
    np.testing.assert_allclose(aim.crossing, (0.125, CONTACT_Y))
    np.testing.assert_allclose(aim.point, (0.125, DEFAULT.line_offset))
    assert aim.crossing_time == pytest.approx(3.25)


def test_no_aim_for_a_pod_that_is_unseen_receding_slow_past_or_too_far_ahead():
    home = (0.0, 0.0)
    assert predict_interception(scene((np.nan, np.nan), (np.nan, np.nan)), DEFAULT, home) is None
    assert predict_interception(scene((0.0, 0.5), (0.0, 0.3)), DEFAULT, home) is None  # receding
    assert predict_interception(scene((0.0, 0.5), (0.3, -0.04)), DEFAULT, home) is None  # too slow
    assert predict_interception(scene((0.0, 0.05), (0.0, -0.4)), DEFAULT, home) is None  # past
    assert predict_interception(scene((0.0, 0.7), (0.0, -0.4)), DEFAULT, home) is None  # 1.5 s > 1.2 s
    assert predict_interception(scene((0.0, 0.7), (0.0, -0.4)), EARLY, home) is not None


@settings(max_examples=200, deadline=None)
@given(
    speed=st.floats(0.35, 0.5),
    degrees=st.floats(50.0, 55.0),
    back=st.floats(0.0, 1.0),
    start=st.floats(0.3, 1.0),
)
def test_a_delayed_view_of_a_straight_path_gives_the_same_aim(speed, degrees, back, start):
    """Constant-velocity extrapolation from an older point of the same straight path finds
    the same crossing: a delayed view costs time, not aim (module docstring)."""
    v = heading(speed, degrees)
    now = np.array((0.0, CONTACT_Y)) - v / speed * start
    fresh = predict_interception(scene(now, v, time=10.0), EARLY, (0.0, 0.0))
    old = predict_interception(scene(now - v * back, v, time=10.0 - back), EARLY, (0.0, 0.0))
    assert fresh is not None and old is not None
    np.testing.assert_allclose(old.point, fresh.point, atol=1e-9)
    assert old.crossing_time == pytest.approx(fresh.crossing_time, abs=1e-9)


@settings(max_examples=100, deadline=None)
@given(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), st.floats(0.5, 5.0), st.floats(-1, 1), st.floats(-1, 1))
def test_the_device_mapping_round_trips(point, scale, ox, oy):
    mapping = DeviceMapping(origin_x=ox, origin_y=oy, scale=scale, height=0.01)
    device = mapping.to_device(point)
    assert device[2] == 0.01
    np.testing.assert_allclose(mapping.to_world(device), point, atol=1e-12)


def test_bad_parameters_are_refused():
    with pytest.raises(ConfigError, match="min_reaction_time"):
        InterceptParams(reaction_time=0.05)
    with pytest.raises(ConfigError, match="max_speed"):
        InterceptParams(max_speed=0.0)
    with pytest.raises(ConfigError, match="scale"):
        DeviceMapping(scale=0.0)
    with pytest.raises(ConfigError, match="start"):
        InterceptingOperator(ARM, Display("full"), start=(math.nan, 0.0))


# --- catching with a truthful display ---------------------------------------------------

TRUTHFUL_CASES = [
    (0.35, 50.0, -0.10, 1),
    (0.44, 52.5, 0.06, 1),
    (0.50, 55.0, 0.12, 1),
    (0.50, 50.0, -0.12, -1),
    (0.35, 55.0, 0.08, -1),
]


@pytest.mark.parametrize(("speed", "degrees", "cross_x", "side"), TRUTHFUL_CASES)
def test_with_a_truthful_display_the_gripper_is_there_before_the_pod(speed, degrees, cross_x, side):
    """No delay. Measured: the gripper is there 0.66-0.73 s before the pod arrives (the
    operator commits at a shown time to contact of 1.2 s, reacts in 0.24 s and reaches in
    0.2-0.3 s), within 3e-8 m of the aim; the hand target is the aim (to 1e-9 m) and the
    handle within 2e-8 m of it. Peak hand-target speed 0.33-0.44 m/s, handle 0.39-0.51 m/s
    (the arm's spring-damper overshoots a little)."""
    path = straight(speed, degrees, cross_x, 1.4, side)
    t_arrive, aim = path.arrival()
    run = simulate("full", 0.0, path, DEFAULT, t_arrive + 0.3)
    error, margin = outcome(run, path)
    assert margin is not None and margin > 0.5 and error < 1e-3
    k = round(t_arrive / TICK)
    goal = MAPPING.to_device(aim)
    np.testing.assert_allclose(run.target[k], goal, atol=1e-9)  # the hand target settled on the aim
    assert np.all(run.target_velocity[k - round(0.3 / TICK) : k + 1] == 0.0)
    assert np.linalg.norm(run.handle[k] - goal) < 1e-3  # and the handle with it
    assert [d.kind for d in run.operator.decisions] == ["reach"]
    assert run.fixture_force == 0.0  # the aim is inside the fixtures' region
    check_limits(run, DEFAULT)


@pytest.mark.parametrize("delay", [1.0, 2.0])
def test_with_the_full_prediction_the_operator_still_catches_under_delay(delay):
    """Round-trip delay 1 and 2 s, predicted pod and robot. Measured margins: 0.72 s (1 s) and
    0.70 s (2 s), as without delay: the launch is seen d/2 late, but 1.4 m out the pod is
    still beyond the commit horizon then (a launch closer than d + ~0.5 s of travel would
    be missed even with prediction)."""
    path = straight(0.44, 52.5, 0.06, 1.4)
    run = simulate("full", delay, path, DEFAULT, path.arrival()[0] + 0.3)
    error, margin = outcome(run, path)
    assert margin is not None and margin > 0.1 and error < 1e-3
    check_limits(run, DEFAULT)


@pytest.mark.parametrize("mode", ["none", "robot_only"])
@pytest.mark.parametrize("delay", [1.0, 2.0])
@pytest.mark.parametrize(("speed", "cross_x"), [(0.35, -0.10), (0.5, 0.12)])
def test_with_a_delayed_view_the_gripper_is_at_the_wrong_place_when_the_pod_arrives(
    mode, delay, speed, cross_x
):
    """The same launches with the pod shown as measured (d/2 late). Measured: when the pod
    arrives the gripper is still at home, 10.8 or 12.7 cm from the aim; it gets to the right
    aim (constant-velocity extrapolation of a straight path) only 0.24-0.25 s (1 s) or
    1.23-1.26 s (2 s) after the pod. At 0.5 s the same operator still catches (margins
    0.16-0.22 s, next test), as in Table I."""
    path = straight(speed, 52.5, cross_x, 1.4)
    t_arrive, aim = path.arrival()
    run = simulate(mode, delay, path, DEFAULT, t_arrive + delay + 1.0)
    error, margin = outcome(run, path)
    assert margin is None and error > 0.03
    np.testing.assert_allclose(run.robot[-1], aim, atol=1e-3)  # the right place, too late
    check_limits(run, DEFAULT)


def test_half_a_second_of_delay_without_prediction_still_catches():
    path = straight(0.44, 52.5, 0.06, 1.4)
    run = simulate("none", 0.5, path, DEFAULT, path.arrival()[0] + 0.3)
    error, margin = outcome(run, path)
    assert margin is not None and margin > 0.05 and error < 1e-3


def turning_path(speed: float) -> tuple[Path, np.ndarray]:
    """Launched towards a crossing at x = +10 cm, turned 1.0 s before it arrives onto a path
    crossing at x = −5 cm (a second push); returns the path and the first path's aim."""
    v = heading(speed, 52.5)
    first = np.array((0.10, CONTACT_Y))
    start = first - v / speed * 1.2
    t_turn = 0.5 + (1.2 - speed * 1.0) / speed
    corner = start + v * (t_turn - 0.5)
    second = np.array((-0.05, CONTACT_Y)) - corner
    return Path(start, [(0.5, v), (t_turn, second / np.linalg.norm(second) * speed)]), first - (
        0.0,
        DEFAULT.contact_offset,
    )


@pytest.mark.parametrize("speed", [0.35, 0.5])
def test_the_operator_replans_when_the_shown_path_changes(speed):
    """Truthful display. Measured: after the turn, the operator re-plans one reaction time
    after the first frame that shows it, and is at the new aim 0.65 s (0.5 m/s) or 0.74 s
    (0.35 m/s) before the pod."""
    path, _ = turning_path(speed)
    t_arrive, aim = path.arrival()
    run = simulate("full", 0.0, path, EARLY, t_arrive + 0.3)
    error, margin = outcome(run, path)
    assert margin is not None and margin > 0.4 and error < 1e-3
    first, second = run.operator.decisions
    assert (first.kind, second.kind) == ("reach", "reach")
    t_turn = path.segments[1][0]
    assert t_turn <= second.stimulus_time < t_turn + 17 * TICK
    assert second.acted_at - second.stimulus_time == pytest.approx(DEFAULT.reaction_time, abs=1.5 * TICK)
    np.testing.assert_allclose(second.aim, aim, atol=2e-3)
    check_limits(run, EARLY)


@pytest.mark.parametrize("mode", ["none", "robot_only"])
@pytest.mark.parametrize("delay", [1.0, 2.0])
def test_with_a_delayed_view_the_operator_waits_at_the_old_paths_crossing(mode, delay):
    """The turn happens within the view's delay: when the pod arrives the gripper is waiting
    at the first path's aim (within 1.2 mm), 14.9-15 cm from where the pod crosses. (The full
    prediction cannot help here either: it too learns of the turn only from the delayed
    measurement.)"""
    path, old_aim = turning_path(0.5)
    t_arrive, _ = path.arrival()
    run = simulate(mode, delay, path, EARLY, t_arrive + 0.1)
    error, margin = outcome(run, path)
    k = round(t_arrive / TICK)
    assert margin is None and error > 0.1
    assert np.linalg.norm(run.robot[k] - old_aim) < 0.01  # at the wrong place, waiting
    check_limits(run, EARLY)


# --- reflexes and limits ----------------------------------------------------------------


def test_the_hand_does_not_move_before_one_reaction_time_after_the_launch_is_shown():
    path = straight(0.44, 52.5, 0.06, 0.5)  # 1.1 s from the line: the aim is seen at once
    run = simulate("full", 0.0, path, DEFAULT, 2.0)
    (decision,) = run.operator.decisions
    assert 0.5 <= decision.stimulus_time < 0.5 + 17 * TICK  # the first frame after the launch
    assert decision.acted_at == pytest.approx(decision.stimulus_time + DEFAULT.reaction_time, abs=1.5 * TICK)
    still = run.t < decision.acted_at
    assert np.all(run.target[still] == run.target[0])


def test_reaction_time_jitter_is_seeded_and_floored():
    strategy = dataclasses.replace(EARLY, reaction_jitter=0.1)
    turns = ((80, 1), (80, -1), (75, 1), (85, -1))
    path = Path(np.array((0.0, 0.7)), [(0.5 + 0.4 * i, heading(0.4, d, s)) for i, (d, s) in enumerate(turns)])
    delays = []
    for seed in (1, 1, 2):
        run = simulate("full", 0.0, path, strategy, 2.5, rng=np.random.default_rng(seed))
        delays.append([d.acted_at - d.stimulus_time for d in run.operator.decisions])
        check_limits(run, strategy)
    assert delays[0] == delays[1] and delays[0] != delays[2]  # deterministic by seed
    flat = np.concatenate(delays)
    assert flat.min() >= strategy.min_reaction_time - 1e-9 and np.ptp(flat) > 0.05


@settings(max_examples=12, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.1, 0.4), st.floats(30.0, 150.0), st.floats(0.3, 0.6)), min_size=2, max_size=6
    )
)
def test_superimposed_replans_keep_the_hand_within_its_speed_and_acceleration(turns):
    """A pod that keeps changing course: re-plans land during reaches; the superimposed
    submovements stay within the limits and the hand target stays smooth."""
    segments, t = [], 0.3
    for gap, degrees, speed in turns:
        a = math.radians(degrees)
        segments.append((t, np.array((speed * math.cos(a), -speed * math.sin(a)))))
        t += gap
    path = Path(np.array((0.0, 0.8)), segments)
    run = simulate("full", 0.0, path, EARLY, t + 0.6)
    check_limits(run, EARLY)
    final = run.operator.decisions[-1].target if run.operator.decisions else run.target[0, :2]
    if not run.operator.moving:
        np.testing.assert_allclose(run.target[-1, :2], final, atol=1e-9)


def test_aims_out_of_reach_are_clamped_to_the_reach():
    path = straight(0.44, 52.5, 0.30, 1.0)  # crossing 30 cm to the side: 15 cm on the device
    run = simulate("full", 0.0, path, DEFAULT, path.arrival()[0])
    assert run.target[-1, 0] == pytest.approx(DEFAULT.reach_x)
    assert run.fixture_force < 0.5  # the hand stays at the side wall, hardly in it


def test_the_lunge_meets_the_pod_on_its_path():
    lunge = dataclasses.replace(DEFAULT, lunge_reach=0.03)
    path = straight(0.44, 52.5, 0.06, 1.4)
    t_arrive, aim = path.arrival()
    run = simulate("full", 0.0, path, lunge, t_arrive + 0.3)
    reach, jump = run.operator.decisions
    assert (reach.kind, jump.kind) == ("reach", "lunge") and run.operator.lunged
    assert jump.acted_at - jump.stimulus_time == pytest.approx(DEFAULT.reaction_time, abs=1.5 * TICK)
    # the shown time to contact was within lunge_tau when it was decided
    pod = path.at(jump.stimulus_time)
    gap = pod.position[1] - aim[1] - DEFAULT.contact_offset
    assert 0 < gap / -pod.velocity[1] <= lunge.lunge_tau + 17 * TICK
    # the hand ends lunge_reach (world) back along the pod's path from the aim
    unit = pod.velocity / np.linalg.norm(pod.velocity)
    np.testing.assert_allclose(run.target[-1, :2], MAPPING.to_device(aim)[:2] - 0.03 / 2.0 * unit, atol=1e-9)
    check_limits(run, lunge)
    without = simulate("full", 0.0, path, DEFAULT, t_arrive)
    assert [d.kind for d in without.operator.decisions] == ["reach"]


def test_the_hand_force_is_the_arm_spring_damper_and_never_nan():
    operator = InterceptingOperator(ARM, Display("full"), start=(0.01, -0.02))
    at_rest = operator.hand_force(0.0, np.array((0.01, -0.02, 0.0)), np.zeros(3), np.zeros(3))
    np.testing.assert_array_equal(at_rest, np.zeros(3))
    off = operator.hand_force(0.001, np.array((0.0, -0.02, 0.01)), np.array((0.1, 0, 0)), np.zeros(3))
    np.testing.assert_allclose(off, (ARM.stiffness * 0.01 - ARM.damping * 0.1, 0.0, -ARM.stiffness * 0.01))
    bad = operator.hand_force(0.002, np.array((math.nan, 0, 0)), np.zeros(3), np.zeros(3))
    np.testing.assert_array_equal(bad, np.zeros(3))
