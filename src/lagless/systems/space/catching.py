"""Scenario ``catching``: catching a free-floating pod under delay (the space paper, Sec. IV-A,
Table I and Fig. 5).

Each trial (:mod:`lagless.systems.space.trial`): the pod rests on the air-bearing
test-bed, ``travel`` from where it will meet the gripper; at ``launch_time`` it is pushed
towards the robot at a speed drawn in [speed_min, speed_max], ``angle_min``-``angle_max``
off the x axis (from the +x side), aimed at a point ``cross_min``-``cross_max`` to the left
or right of the robot's home (the gripper has to move there: at home it would meet the pod
off the middle of its face, a hit, or miss it), a little turned (``yaw_spread``) and
spinning (``spin_std``), as a person pushes it. Trial k draws from its own stream of the
seed (:func:`~lagless.systems.space.trial.trial_generator`: ``SeedSequence(seed,
spawn_key=(k,))``; each attempt spawns the launch's and the run's generators from it), so
that ``trials=1, first_trial=k`` runs exactly the k-th trial of a longer run. The simulated operator
(:class:`lagless.systems.space.interceptor.InterceptingOperator`) watches the display in the chosen mode and
moves the gripper to intercept. The world judges the first contact: a catch (the latch
engaged), else a hit. A trial ends at a catch (plus ``after_catch``), when the pod has
passed the robot, or at its time limit; one without a catch or a contact is a miss. As in
the paper, a trial that ends with a hit is noted and tried again (a new draw), up to
``max_attempts`` times; the hits are counted apart, and the last attempt's catch or miss is
the trial's (a trial whose every attempt is a hit counts as a miss). An attempt's outcome is
its first contact's: a pod caught after bouncing off is still a hit.

As in the paper's catching experiment, the local model is off by default (``local_model``):
the shown pod passes through the gripper, and the operator feels only the fixtures.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lagless.config import as_dict, check, group, param
from lagless.errors import ConfigError
from lagless.operators import OperatorParams
from lagless.results import RunResult
from lagless.run import Plan, Streams
from lagless.scenarios.base import ProgressFn
from lagless.scenarios.loop import Hand
from lagless.systems.space.cad import CadMismatch, robot_home
from lagless.systems.space.display import DISPLAY_MODES, Display
from lagless.systems.space.fiducial import FiducialParams
from lagless.systems.space.fixtures import FixtureParams
from lagless.systems.space.halves import HandFactory, StopRule
from lagless.systems.space.interceptor import DeviceMapping, InterceptingOperator, InterceptParams
from lagless.systems.space.pod_state import ButterworthParams
from lagless.systems.space.report import catching_result
from lagless.systems.space.setup import ESTIMATORS, Launch, SpaceLinkParams, TrialSetup, check_delay, setup_of
from lagless.systems.space.trial import TrialRecord, run_trial, trial_generator, trial_progress
from lagless.systems.space.trial_plan import trial_plan
from lagless.systems.space.world import PodWorld, PodWorldParams

__all__ = ["CatchingConfig", "SpaceCatching", "draw_launch"]


@dataclass(frozen=True)
class CatchingConfig:
    """Parameters of ``catching`` (see ``lagless params catching``)."""

    delay: float = param(
        1.0, "s", "round-trip delay T_d, a multiple of 2 ms (Table I: 0, 0.5, 1, 2)", low=0.0, high=10.0
    )
    mode: str = param(
        "full", "-", "display: delayed (none), robot_only or full prediction", choices=DISPLAY_MODES
    )
    trials: int = param(5, "-", "trials (Table I: 5 per delay and mode)", low=1, high=1000)
    first_trial: int = param(
        0, "-", "index of the first trial: trial k's draws are the seed's k-th stream", low=0, high=1_000_000
    )
    duration: float = param(
        0.0,
        "s",
        "time limit of each trial (0: the pod's arrival, one delay and 2 s more)",
        low=0.0,
        high=3600.0,
    )
    estimator: str = param("butterworth", "-", "pod-state estimator shown and propagated", choices=ESTIMATORS)
    local_model: bool = param(False, "-", "switch to the local contact model on contact (off in Sec. IV-A)")
    speed_min: float = param(0.35, "m/s", "slowest push (Sec. IV-A)", low=0.01, high=5.0)
    speed_max: float = param(0.5, "m/s", "fastest push (Sec. IV-A)", low=0.01, high=5.0)
    angle_min: float = param(
        math.radians(50.0), "rad", "push direction off the x axis, least", low=0.0, high=math.pi
    )
    angle_max: float = param(
        math.radians(55.0), "rad", "push direction off the x axis, most", low=0.0, high=math.pi
    )
    travel: float = param(
        1.4, "m", "path from the pod's start to where it meets the gripper", low=0.1, high=5.0
    )
    cross_min: float = param(
        0.07, "m", "the aim point's distance from the robot's home in x, least", low=0.0, high=0.5
    )
    cross_max: float = param(
        0.12, "m", "the aim point's distance from the robot's home in x, most", low=0.0, high=0.5
    )
    yaw_spread: float = param(
        math.radians(3.0), "rad", "pod's turn from face-on at the start, most", low=0.0, high=1.0
    )
    spin_std: float = param(0.02, "rad/s", "std of the spin the push gives", low=0.0, high=2.0)
    launch_time: float = param(0.5, "s", "when the pod is pushed", low=0.0, high=60.0)
    after_catch: float = param(0.3, "s", "a trial goes on this long after the catch", low=0.0, high=10.0)
    max_attempts: int = param(
        5, "-", "attempts of a trial whose first contacts are hits (Sec. IV-A); then a miss", low=1, high=20
    )
    settle: float = param(
        0.64,
        "s",
        "predictions count for the RMSE this long after the push's first propagation",
        low=0.0,
        high=10.0,
    )
    link: SpaceLinkParams = group(SpaceLinkParams)
    world: PodWorldParams = group(PodWorldParams)
    tracker: FiducialParams = group(FiducialParams)
    butterworth: ButterworthParams = group(ButterworthParams)
    intercept: InterceptParams = group(InterceptParams)
    arm: OperatorParams = group(OperatorParams)
    fixtures: FixtureParams = group(FixtureParams)
    cad: CadMismatch = group(CadMismatch)

    def __post_init__(self) -> None:
        check(self)
        check_delay(self.delay)
        if self.world.effector != "gripper":
            raise ConfigError("catching needs world.effector=gripper")
        if (
            self.speed_min > self.speed_max
            or self.angle_min > self.angle_max
            or self.cross_min > self.cross_max
        ):
            raise ConfigError(
                "speed_min, angle_min and cross_min must not exceed speed_max, angle_max and cross_max"
            )

    def setup(self) -> TrialSetup:
        """The trial setup these parameters give."""
        return setup_of(self)


def attempt_outcome(record: TrialRecord) -> str:
    """``catch`` if the attempt's first contact latched, ``hit`` if it did not, ``miss`` without
    a contact (a pod caught after bouncing off the gripper is still a hit: the paper repeated
    such trials)."""
    if not record.impacts:
        return "miss"
    return "catch" if record.impacts[0].caught else "hit"


def contact_line(config: CatchingConfig, home: np.ndarray) -> float:
    """The y [m] of the pod's centre when its face meets the gripper on the interception line."""
    return float(home[1] + config.intercept.line_offset + config.world.pod_width / 2)


def draw_launch(config: CatchingConfig, home: np.ndarray, rng: np.random.Generator) -> Launch:
    """A push as Sec. IV-A describes it (see the module docstring)."""
    speed = float(rng.uniform(config.speed_min, config.speed_max))
    angle = float(rng.uniform(config.angle_min, config.angle_max))
    side = 1.0 if rng.random() < 0.5 else -1.0
    cross_x = float(home[0] + side * rng.uniform(config.cross_min, config.cross_max))
    yaw_error = float(rng.uniform(-config.yaw_spread, config.yaw_spread))
    spin = float(config.spin_std * rng.standard_normal())
    direction = np.array((-math.cos(angle), -math.sin(angle)))  # towards -y, from the +x side
    start = np.array((cross_x, contact_line(config, home))) - config.travel * direction
    # face-on: the pod's +x face towards the gripper, whose face points along effector_yaw
    yaw = config.world.effector_yaw + math.pi + yaw_error
    velocity = speed * direction
    return Launch(
        (float(start[0]), float(start[1]), math.remainder(yaw, 2 * math.pi)),
        (float(velocity[0]), float(velocity[1]), spin),
        config.launch_time,
    )


def trial_duration(config: CatchingConfig, launch: Launch) -> float:
    """The time limit of a trial [s]: ``duration``, or when 0, the pod's arrival, one delay and
    2 s more."""
    if config.duration > 0:
        return config.duration
    speed = math.hypot(launch.velocity[0], launch.velocity[1])
    return launch.time + config.travel / speed + config.delay + 2.0


def _stopper(config: CatchingConfig, home: np.ndarray) -> StopRule:
    """Ends a trial once it is decided: caught (plus after_catch), or the pod past the robot."""
    passed_y = float(home[1] - config.world.pod_width)

    def should_stop(world: PodWorld, t: float) -> bool:
        catch = world.catch_time
        if catch is not None:
            return t >= catch + config.after_catch
        return world.pod_pose().y < passed_y

    return should_stop


class _CatchingTrial:
    """A catching trial, for the live plan (:func:`~lagless.systems.space.trial_plan.trial_plan`)."""

    def launch(self, config: CatchingConfig, draw: np.random.Generator | None) -> Launch:
        if draw is None:
            raise ValueError("a catching launch is drawn: it needs its generator")
        return draw_launch(config, robot_home(), draw)

    def launch_time(self, config: CatchingConfig) -> float:
        return config.launch_time

    def hand(self, config: CatchingConfig) -> HandFactory:
        def make_hand(display: Display, mapping: DeviceMapping, r: np.random.Generator) -> Hand:
            return InterceptingOperator(config.arm, display, config.intercept, mapping, rng=r)

        return make_hand

    def stop_rule(self, config: CatchingConfig) -> StopRule:
        return _stopper(config, robot_home())

    def longest(self, config: CatchingConfig) -> float:
        """``duration``, or when 0 the slowest push's time limit."""
        if config.duration > 0:
            return config.duration
        return config.launch_time + config.travel / config.speed_min + config.delay + 2.0

    def contact_y(self, config: CatchingConfig) -> float:
        return contact_line(config, robot_home())


def _catching_streams(seed: int) -> Streams:
    """The streams of the first attempt of the first trial, as :meth:`SpaceCatching.run`
    draws them from ``seed``: the launch's, the world's and the tracker's on the remote
    side, the operator's on the local side."""
    draw_rng, trial_rng = trial_generator(seed, 0).spawn(2)
    world_rng, link_rng, tracker_rng, operator_rng = trial_rng.spawn(4)
    return Streams(link_rng, (draw_rng, world_rng, tracker_rng), (operator_rng,))


class SpaceCatching:
    """Catching a pushed pod under delay (Table I, Fig. 5)."""

    name = "catching"
    description = (
        "catching a free-floating pod under 0-2 s delay with propagated prediction (Table I, Fig. 5)"
    )

    def default_config(self) -> CatchingConfig:
        return CatchingConfig()

    def plan(self) -> Plan:
        """One trial, served live (:mod:`lagless.systems.space.trial_plan`)."""
        return trial_plan(self.name, _CatchingTrial(), _catching_streams)

    def run(
        self,
        config: CatchingConfig,
        *,
        seed: int = 0,
        on_progress: ProgressFn | None = None,
        profile: bool = False,
    ) -> RunResult:
        setup = config.setup()
        home = robot_home()
        trial = _CatchingTrial()
        records: list[list[TrialRecord]] = []  # per trial, its attempts
        for k in range(config.trials):
            rng = trial_generator(seed, config.first_trial + k)  # each trial its own stream
            attempts: list[TrialRecord] = []
            for _ in range(config.max_attempts):
                draw_rng, trial_rng = rng.spawn(2)
                launch = draw_launch(config, home, draw_rng)
                record = run_trial(
                    setup,
                    launch,
                    trial.hand(config),
                    trial_duration(config, launch),
                    trial_rng,
                    should_stop=_stopper(config, home),
                    on_progress=trial_progress(on_progress, k, config.trials),
                    profile=profile,
                )
                attempts.append(record)
                if attempt_outcome(record) != "hit":
                    break  # a catch or a miss ends the trial; a hit is tried again
            records.append(attempts)
        result = catching_result(self.name, as_dict(config), seed, config, records)
        result.timing = records[0][0].timing  # the first attempt's (its component costs, if profiled)
        return result
