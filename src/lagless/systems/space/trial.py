"""One trial of the space paper's experiments (Sec. IV): the air-bearing test-bed, the link,
the operator station and a simulated operator, composed and run until the trial is over.

The remote site (:class:`lagless.systems.space.remote.PodRemoteSide`) runs the world
(:mod:`lagless.systems.space.world`) with its fiducial tracker and sends poses and the robot's
state; the local side (:class:`lagless.local.LocalSide` with
:class:`lagless.systems.space.pod_feedback.PodFeedback`) estimates, propagates, switches, renders and
displays; the operator acts on the display (catching) or follows a timed plan (contact).
They share only the encoded packets of a :class:`lagless.link.SimulatedLink`, so the robot
site may run in a process of its own (:mod:`lagless.split_run`, ``link.split_sites``), with
the results of one process.

Frames: world (the test-bed's), x right, y into the test-bed, z up; the robot's home is the
end effector's home. The device maps to the robot as ``robot = home + scale · device``, on
both sides. The pod is launched (an impulse, :meth:`lagless.systems.space.world.PodWorld.push`) at
``launch_time`` from rest.

:func:`replay_predictions` runs an estimator and a propagator on the poses the local side
received, after the run, so that both estimators are compared on the same inputs (the
on-line one drives the display; both give ``prediction_rmse_m``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np
import numpy.typing as npt

from lagless.clock import TICK, Rate, RunTiming, Scheduler, ticks_for
from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.link import SimulatedLink
from lagless.local import LocalSide
from lagless.operators import DEVICE_PRESETS, HapticDevice, OperatorParams, device_preset
from lagless.recorder import Recorder
from lagless.run import schedule_robot_site
from lagless.scenarios.loop import Hand, OperatorLoop
from lagless.split_run import run_split, split_window
from lagless.systems.space.cad import declared_contact, declared_shape
from lagless.systems.space.display import Display
from lagless.systems.space.fiducial import FiducialParams, FiducialReading, FiducialTracker
from lagless.systems.space.fixtures import FixtureParams, catching_fixtures
from lagless.systems.space.interceptor import DeviceMapping
from lagless.systems.space.local_contact import LocalContactModel
from lagless.systems.space.phantom.robot import VirtualRobot
from lagless.systems.space.pod import PodParams
from lagless.systems.space.pod_feedback import PodFeedback
from lagless.systems.space.pod_state import (
    ButterworthParams,
    ButterworthVelocity,
    PodStateEstimator,
    PodUKF,
    PodUKFParams,
    model_state,
)
from lagless.systems.space.propagation import CONTROL_STEP, PaperLoopPropagator, PodMeasurement, PodPropagator
from lagless.systems.space.remote import PodRemoteSide
from lagless.systems.space.switching import ActiveModel, ModelSwitch
from lagless.systems.space.world import Impact, PodWorld, PodWorldParams, build_pod_world

__all__ = [
    "ESTIMATORS",
    "OPERATOR_SITE",
    "PROPAGATIONS",
    "ROBOT_SITE",
    "UNITS",
    "Launch",
    "SpaceConfig",
    "SpaceLinkParams",
    "TrialRecord",
    "TrialSetup",
    "check_delay",
    "replay_predictions",
    "run_trial",
    "setup_of",
    "trial_progress",
]

FloatArray = npt.NDArray[np.float64]

PROPAGATIONS = ("incremental", "paper_loop")
"""How the propagated model is computed: :class:`~lagless.systems.space.propagation.PodPropagator`
(incremental, flat cost) or :class:`~lagless.systems.space.propagation.PaperLoopPropagator` (the
paper's T_d / T_s steps per sample: the baseline)."""

ESTIMATORS = ("butterworth", "ukf")
"""The pod-state estimators: the paper's finite difference with a 0.75 Hz Butterworth, and
the unscented Kalman filter on eq. (1)."""


@dataclass(frozen=True)
class SpaceLinkParams:
    """The operator station and the link of the space test-bed (Sec. III-C.1), beyond the
    delay and the display mode."""

    jitter: float = param(0.0, "s", "delay jitter (normal std) in each direction", low=0.0, high=1.0)
    loss: float = param(0.0, "-", "packet loss probability in each direction", low=0.0, high=1.0)
    scale: float = param(2.0, "-", "robot displacement per device displacement", low=0.01, high=100.0)
    command_period: int = param(2, "ticks", "period of the operator's commands (500 Hz)", low=1, high=1000)
    state_period: int = param(2, "ticks", "period of the robot state sent back (500 Hz)", low=1, high=1000)
    device: str = param(
        "omni", "-", "haptic device preset (the paper's PHANToM Omni)", choices=tuple(DEVICE_PRESETS)
    )
    propagation: str = param(
        "incremental",
        "-",
        "propagated model: incremental (same predictions, flat cost) or the paper's loop",
        choices=PROPAGATIONS,
    )
    energy_tolerance: float = param(
        0.05, "J", "energy the operator's port may generate and still count as stable", low=0.0, high=100.0
    )
    split_sites: bool = param(
        True, "-", "robot site in a process of its own where the delay allows (same results)"
    )

    def __post_init__(self) -> None:
        check(self)


def check_delay(delay: float) -> None:
    """Refuse a round-trip delay [s] that is not a whole number of 2 ms samples."""
    if abs(delay / CONTROL_STEP - round(delay / CONTROL_STEP)) > 1e-6:
        raise ConfigError(f"delay must be a whole number of 2 ms samples, got {delay:g} s")


@dataclass(frozen=True)
class TrialSetup:
    """Everything one trial is built from (the scenarios' configs fill it in).

    delay: round-trip delay [s]; mode: display mode; estimator: the on-line estimator
    (:data:`ESTIMATORS`); local_model: switch to the local contact model on contact
    """

    delay: float
    mode: str
    estimator: str
    local_model: bool
    link: SpaceLinkParams = field(default_factory=SpaceLinkParams)
    world: PodWorldParams = field(default_factory=PodWorldParams)
    tracker: FiducialParams = field(default_factory=FiducialParams)
    butterworth: ButterworthParams = field(default_factory=ButterworthParams)
    ukf: PodUKFParams | None = None  # None: tuned to the tracker (PodUKFParams.for_tracker)
    fixtures: FixtureParams = field(default_factory=FixtureParams)
    arm: OperatorParams = field(default_factory=OperatorParams)

    def __post_init__(self) -> None:
        check_delay(self.delay)


class SpaceConfig(Protocol):
    """What a space scenario's config holds for its trials (``catching``, ``contact``)."""

    @property
    def delay(self) -> float: ...
    @property
    def mode(self) -> str: ...
    @property
    def estimator(self) -> str: ...
    @property
    def local_model(self) -> bool: ...
    @property
    def link(self) -> SpaceLinkParams: ...
    @property
    def world(self) -> PodWorldParams: ...
    @property
    def tracker(self) -> FiducialParams: ...
    @property
    def butterworth(self) -> ButterworthParams: ...
    @property
    def fixtures(self) -> FixtureParams: ...
    @property
    def arm(self) -> OperatorParams: ...


def setup_of(config: SpaceConfig) -> TrialSetup:
    """The trial setup a scenario's config gives (the UKF tuned to its tracker)."""
    return TrialSetup(
        config.delay,
        config.mode,
        config.estimator,
        config.local_model,
        config.link,
        config.world,
        config.tracker,
        config.butterworth,
        None,
        config.fixtures,
        config.arm,
    )


def trial_progress(
    on_progress: Callable[[float], None] | None, trial: int, trials: int
) -> Callable[[float], None] | None:
    """The progress callback of trial ``trial`` (from 0) of ``trials``: the whole run's fraction."""
    if on_progress is None:
        return None
    report = on_progress
    return lambda done: report((trial + done) / trials)


class Launch(NamedTuple):
    """The pod's start: its pose (x, y, yaw) [m, m, rad] at rest, and the velocity (vx, vy,
    wz) [m/s, m/s, rad/s] it is pushed to at ``time`` [s]."""

    pose: tuple[float, float, float]
    velocity: tuple[float, float, float]
    time: float


@dataclass
class TrialRecord:
    """What one trial leaves behind: its series (every 2 ms), the world's verdicts and what
    the local side received."""

    time: FloatArray
    series: dict[str, FloatArray]
    impacts: list[Impact]
    caught: bool
    launch: Launch
    arrivals: list[tuple[float, FiducialReading]]
    link: SimulatedLink
    timing: RunTiming
    switches: int


def pod_params(world: PodWorldParams) -> PodParams:
    """The pod's model (eq. (1)) as the local side knows it a priori: the paper's mass,
    inertia and floor tilt."""
    return PodParams(mass=world.pod_mass, izz=world.pod_inertia, ax=world.tilt_accel_x, ay=world.tilt_accel_y)


def make_estimator(name: str, setup: TrialSetup) -> PodStateEstimator:
    """The pod-state estimator called ``name`` (see :data:`ESTIMATORS`)."""
    if name == "butterworth":
        return ButterworthVelocity(setup.butterworth)
    if name == "ukf":
        return PodUKF(setup.ukf if setup.ukf is not None else PodUKFParams.for_tracker(setup.tracker))
    raise ConfigError(f"unknown estimator {name!r}; estimators: {', '.join(ESTIMATORS)}")


_LAYOUT = {
    "pod_true": 3,
    "pod_delayed": 2,
    "pod_predicted": 2,
    "prediction_time": 1,
    "pod_shown": 2,
    "local_active": 1,
    "robot_position": 3,
    "virtual_robot": 3,
    "device_position": 3,
    "device_velocity": 3,
    "hand_force": 3,
    "display_force": 3,
    "local_contact_force": 3,
    "robot_force": 3,
}

UNITS = {
    "pod_true": "m, m, rad",
    "pod_delayed": "m",
    "pod_predicted": "m",
    "prediction_time": "s",
    "pod_shown": "m",
    "local_active": "-",
    "robot_position": "m",
    "virtual_robot": "m",
    "device_position": "m",
    "device_velocity": "m/s",
    "hand_force": "N",
    "display_force": "N",
    "local_contact_force": "N",
    "robot_force": "N",
}
"""The unit of each series of a trial."""

OPERATOR_SITE = ("operator", "local", "device", "local_recorder")
"""The scheduled components of a trial's operator's site (the rest are the robot site's)."""
ROBOT_SITE = ("remote_control", "launch", "world", "remote_sense", "remote_recorder")
"""The scheduled components of a trial's robot site."""

_REMOTE_LAYOUT = {name: _LAYOUT[name] for name in ("pod_true", "robot_position", "robot_force")}
_LOCAL_LAYOUT = {name: width for name, width in _LAYOUT.items() if name not in _REMOTE_LAYOUT}

_NAN2 = [math.nan, math.nan]


def run_trial(
    setup: TrialSetup,
    launch: Launch,
    make_hand: Callable[[Display, DeviceMapping, np.random.Generator], Hand],
    duration: float,
    rng: np.random.Generator,
    *,
    should_stop: Callable[[PodWorld, float], bool] | None = None,
    on_progress: Callable[[float], None] | None = None,
    profile: bool = False,
) -> TrialRecord:
    """Build and run one trial for at most ``duration`` [s] (see the module docstring).

    make_hand: the operator, given the display, the device mapping and its generator;
    should_stop: asked every 0.1 s with the world and the time, ends the trial early.
    """
    world_rng, link_rng, tracker_rng, operator_rng = rng.spawn(4)
    world = build_pod_world(setup.world, world_rng)
    world.reset(launch.pose, (0.0, 0.0, 0.0))
    lp = setup.link
    link = SimulatedLink.symmetric(setup.delay, link_rng, jitter=lp.jitter, loss=lp.loss)
    home = world.home.copy()
    tracker = FiducialTracker(world.fiducial_pose, setup.tracker, tracker_rng)
    remote = PodRemoteSide(world, link.remote, tracker, Rate(lp.state_period), home, lp.scale)

    pod = pod_params(setup.world)
    robot = VirtualRobot()
    robot = VirtualRobot(base=tuple((home - robot.position).tolist()))  # its home is the robot's
    display = Display(setup.mode)
    device = HapticDevice(device_preset(lp.device))
    feedback = PodFeedback(
        make_estimator(setup.estimator, setup),
        (PodPropagator if lp.propagation == "incremental" else PaperLoopPropagator)(pod, setup.delay),
        robot,
        LocalContactModel(pod, declared_contact(setup.world), declared_shape(setup.world)),
        ModelSwitch(setup.delay),
        display,
        home,
        lp.scale,
        setup.world.effector_yaw,
        pod,
        fixtures=catching_fixtures(setup.fixtures),
        local_model=setup.local_model,
        max_force=device.params.max_force,
    )
    local = LocalSide(device, link.local, feedback, Rate(lp.command_period))
    mapping = DeviceMapping(origin_x=float(home[0]), origin_y=float(home[1]), scale=lp.scale)
    hand = make_hand(display, mapping, operator_rng)
    hands = OperatorLoop(hand, local, setup.arm.hand_mass)

    def local_row() -> list[float]:
        prediction = feedback.prediction
        shown = feedback.pod_shown
        delayed = feedback.pod_delayed
        return [
            *(delayed.position.tolist() if delayed is not None else _NAN2),
            *(prediction.state[:2].tolist() if prediction is not None else _NAN2),
            prediction.time if prediction is not None else math.nan,
            *(shown[:2].tolist() if shown is not None else _NAN2),
            float(feedback.model is ActiveModel.LOCAL),
            *feedback.effector.tolist(),
            *device.position.tolist(),
            *device.velocity.tolist(),
            *hands.hand_force.tolist(),
            *feedback.force_out.tolist(),
            *feedback.contact_force.tolist(),
        ]

    def remote_row() -> list[float]:
        return [*world.pod_pose(), *world.tool_position().tolist(), *world.tool_force_raw().tolist()]

    n = ticks_for(duration)
    local_recorder = Recorder(n, _LOCAL_LAYOUT, local_row)
    remote_recorder = Recorder(n, _REMOTE_LAYOUT, remote_row)
    launch_tick = round(launch.time / TICK)
    window = split_window(link) if lp.split_sites else 0
    operator_site = Scheduler()
    robot_site = Scheduler() if window > 0 else operator_site  # unsplit: one scheduler, both sites
    hands.add_to(operator_site)
    operator_site.add("local_recorder", Rate(2), lambda tick, t: local_recorder.sample(t))

    def launcher(tick: int, t: float) -> None:
        if tick == launch_tick:
            world.push(launch.velocity)

    schedule_robot_site(robot_site, remote, world, before_physics=[("launch", "robot_control", launcher)])
    robot_site.add("remote_recorder", Rate(2), lambda tick, t: remote_recorder.sample(t))
    stop = None if should_stop is None else (lambda: should_stop(world, robot_site.time))
    report = None if on_progress is None else (lambda done: on_progress(done / max(n, 1)))

    def robot_site_result() -> tuple[dict[str, FloatArray], list[Impact], bool]:
        return remote_recorder.result()[1], world.impacts, world.caught

    if window > 0:
        timing, (remote_series, impacts, caught) = run_split(
            operator_site,
            robot_site,
            link,
            n,
            window,
            remote_result=robot_site_result,
            remote_stop=stop,
            on_progress=report,
            profile=profile,
        )
    else:
        timing = operator_site.run(n, on_progress=report, should_stop=stop, profile=profile)
        remote_series, impacts, caught = robot_site_result()
    t, local_series = local_recorder.result()
    both = {**local_series, **remote_series}
    series = {name: both[name] for name in _LAYOUT}
    switches = feedback.switch.switches
    return TrialRecord(t, series, impacts, caught, launch, feedback.arrivals, link, timing, switches)


class PredictionTrace(NamedTuple):
    """The propagated model's predictions at each 2 ms sample: the sample times [s], the
    predicted positions (N, 2) [m] and the times they are for [s] (NaN before the first)."""

    sample_time: FloatArray
    position: FloatArray
    target_time: FloatArray


def replay_predictions(
    arrivals: list[tuple[float, FiducialReading]],
    estimator: PodStateEstimator,
    pod: PodParams,
    delay: float,
    duration: float,
) -> PredictionTrace:
    """The predictions the local side would have made with ``estimator``, from the same
    poses arriving at the same times: on each 2 ms sample up to ``duration`` [s], the poses
    that arrived by then go to the estimator, and its newest valid state to the propagator
    (as :class:`lagless.systems.space.pod_feedback.PodFeedback` does)."""
    propagator = PodPropagator(pod, delay)
    n = round(duration / CONTROL_STEP)
    times = np.arange(n) * CONTROL_STEP
    position = np.full((n, 2), math.nan)
    target = np.full(n, math.nan)
    k = 0
    for i, t in enumerate(times):
        measurement = None
        while k < len(arrivals) and arrivals[k][0] <= t + 0.5 * TICK:
            estimate = estimator.update(arrivals[k][1])
            if estimate.valid:
                measurement = PodMeasurement(estimate.t, model_state(estimate, pod))
            k += 1
        prediction = propagator.update(t, measurement)
        if prediction is not None:
            position[i] = prediction.state[:2]
            target[i] = prediction.time
    return PredictionTrace(times.astype(np.float64), position, target)
