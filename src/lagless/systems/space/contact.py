"""Scenario ``contact``: pushing the free-floating pod under delay with the local model's contact
mechanics (the space paper, Sec. IV-B, Figs. 6-7).

The robot carries the foam pad. Three cases (``case``), each tried ``trials`` times with new
noise (trial k's from its own stream of the seed, ``SeedSequence(seed, spawn_key=(k,))``:
:func:`~lagless.systems.space.trial.trial_generator`; ``trials=1, first_trial=k`` runs the
k-th trial alone):

* ``push`` (Fig. 6, left): the pod rests ``gap`` in front of the pad; the operator pushes it
  in +y and draws back;
* ``stop_push`` (Fig. 6, right): the pod drifts towards the robot at ``approach_speed``; the
  operator waits, stops it on the pad, then pushes it back;
* ``side_push`` (Fig. 7): the pod rests beside the pad, on its -x side; the operator pushes it
  in -x with the side of the pad.

The operator follows a timed plan (:class:`lagless.systems.space.pusher.ScriptedHand`; reach
lengths in world metres, mapped to the device through the scale). On the local side, the
propagated model runs in free space, and on contact Fig. 3's switch hands over to the local
model, whose contact force pushes the virtual pod and, opposite, the virtual robot and the
device. The metrics are those of ``catching`` (the prediction RMSE, the active models), with
``local_model_error_m`` (the paper: 0.54 cm in y for the push from rest, over five trials).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lagless.config import as_dict, check, group, param
from lagless.errors import ConfigError
from lagless.operators import OperatorParams
from lagless.results import MetricValue, RunResult
from lagless.run import Plan, Streams
from lagless.scenarios.base import ProgressFn
from lagless.scenarios.loop import Hand
from lagless.systems.space.cad import EFFECTOR_HALF, CadMismatch, robot_home
from lagless.systems.space.display import DISPLAY_MODES, Display
from lagless.systems.space.fiducial import FiducialParams
from lagless.systems.space.fixtures import FixtureParams
from lagless.systems.space.halves import HandFactory
from lagless.systems.space.interceptor import DeviceMapping
from lagless.systems.space.pod_state import ButterworthParams
from lagless.systems.space.pusher import Reach, ScriptedHand
from lagless.systems.space.report import (
    local_model_error,
    model_share,
    pooled_prediction_rmse,
    standard_metrics,
    trial_result,
)
from lagless.systems.space.setup import ESTIMATORS, Launch, SpaceLinkParams, TrialSetup, check_delay, setup_of
from lagless.systems.space.trial import TrialRecord, run_trial, trial_generator, trial_progress
from lagless.systems.space.trial_plan import trial_plan
from lagless.systems.space.world import PodWorldParams

__all__ = ["CASES", "ContactConfig", "SpaceContact"]

CASES = ("push", "stop_push", "side_push")
"""The contact experiment's cases (Figs. 6-7)."""


@dataclass(frozen=True)
class ContactConfig:
    """Parameters of ``contact`` (see ``lagless params contact``)."""

    delay: float = param(
        0.5, "s", "round-trip delay T_d, a multiple of 2 ms (Sec. IV-B: 0.5 s)", low=0.0, high=10.0
    )
    case: str = param("push", "-", "push from rest (+y), stop and push back, side push (-x)", choices=CASES)
    trials: int = param(5, "-", "trials of the case (the paper: five)", low=1, high=1000)
    first_trial: int = param(
        0, "-", "index of the first trial: trial k's draws are the seed's k-th stream", low=0, high=1_000_000
    )
    duration: float = param(
        0.0, "s", "time limit of each trial (0: the plan's end plus 1 s)", low=0.0, high=3600.0
    )
    mode: str = param(
        "full", "-", "display: delayed (none), robot_only or full prediction", choices=DISPLAY_MODES
    )
    estimator: str = param("butterworth", "-", "pod-state estimator shown and propagated", choices=ESTIMATORS)
    local_model: bool = param(True, "-", "switch to the local contact model on contact (Fig. 3)")
    gap: float = param(0.05, "m", "pad to pod at the start (push, side push)", low=0.0, high=0.5)
    push_length: float = param(0.08, "m", "how far the hand pushes, world", low=0.0, high=0.2)
    push_time: float = param(2.0, "s", "duration of the push", low=0.1, high=20.0)
    hold_time: float = param(0.5, "s", "the hand holds still after the push", low=0.0, high=20.0)
    retract_time: float = param(1.0, "s", "back to the start after the hold", low=0.1, high=20.0)
    start_time: float = param(1.0, "s", "when the push starts (push, side push)", low=0.0, high=60.0)
    approach_gap: float = param(0.25, "m", "pad to pod when it is launched (stop_push)", low=0.01, high=2.0)
    approach_speed: float = param(
        0.12, "m/s", "the pod's speed towards the robot (stop_push)", low=0.01, high=1.0
    )
    stop_time: float = param(
        0.8, "s", "the pod rests on the pad this long before the push back", low=0.0, high=10.0
    )
    launch_time: float = param(0.5, "s", "when the pod is launched (stop_push)", low=0.0, high=60.0)
    settle: float = param(
        0.64, "s", "predictions count for the RMSE this long after a launch", low=0.0, high=10.0
    )
    link: SpaceLinkParams = group(SpaceLinkParams)
    world: PodWorldParams = group(PodWorldParams, effector="pad")
    tracker: FiducialParams = group(FiducialParams)
    butterworth: ButterworthParams = group(ButterworthParams)
    arm: OperatorParams = group(OperatorParams)
    fixtures: FixtureParams = group(FixtureParams)
    cad: CadMismatch = group(CadMismatch)

    def __post_init__(self) -> None:
        check(self)
        check_delay(self.delay)
        if self.world.effector != "pad":
            raise ConfigError("contact needs world.effector=pad")

    def setup(self) -> TrialSetup:
        """The trial setup these parameters give."""
        return setup_of(self)


def _start(config: ContactConfig, home: np.ndarray) -> tuple[Launch, np.ndarray, float]:
    """The case's pod start, the push direction (2,) (world) and when the push starts [s]."""
    w = config.world
    normal = np.array((math.cos(w.effector_yaw), math.sin(w.effector_yaw)))
    along = np.array((-normal[1], normal[0]))  # the pad's face, to the normal's left
    face_on = w.effector_yaw + math.pi  # the pod's +x face towards the pad
    half = w.pod_width / 2
    if config.case == "push":
        centre = home[:2] + normal * (config.gap + half)
        return (
            Launch((float(centre[0]), float(centre[1]), face_on), (0.0, 0.0, 0.0), config.start_time),
            normal,
            config.start_time,
        )
    if config.case == "stop_push":
        centre = home[:2] + normal * (config.approach_gap + half)
        v = -config.approach_speed * normal
        arrival = config.launch_time + config.approach_gap / config.approach_speed
        start = (float(centre[0]), float(centre[1]), face_on)
        launch = Launch(start, (float(v[0]), float(v[1]), 0.0), config.launch_time)
        return launch, normal, arrival + config.stop_time
    # side_push: the pod on the side of the pad's face along -along (its -x side when it faces
    # +y), level with the pad's body (half its depth behind the face)
    pad_half_depth, pad_half_width, _ = EFFECTOR_HALF["pad"]  # the pad's drawing
    centre = home[:2] + along * (pad_half_width + config.gap + half) - normal * pad_half_depth
    direction = along
    return (
        Launch((float(centre[0]), float(centre[1]), face_on), (0.0, 0.0, 0.0), config.start_time),
        direction,
        config.start_time,
    )


def contact_plan(config: ContactConfig, direction: np.ndarray, push_at: float) -> list[Reach]:
    """The operator's reaches, device frame: push ``push_length`` (world) along ``direction``,
    hold, and draw back to the start."""
    s = config.link.scale
    goal = (float(direction[0] * config.push_length / s), float(direction[1] * config.push_length / s), 0.0)
    back_at = push_at + config.push_time + config.hold_time
    return [Reach(push_at, config.push_time, goal), Reach(back_at, config.retract_time, (0.0, 0.0, 0.0))]


def _reaches(config: ContactConfig) -> tuple[Launch, list[Reach]]:
    """The trial's launch and the operator's reaches."""
    launch, direction, push_at = _start(config, robot_home())
    return launch, contact_plan(config, direction, push_at)


class _ContactTrial:
    """A contact trial, for the live plan (:func:`~lagless.systems.space.trial_plan.trial_plan`)."""

    def launch(self, config: ContactConfig, draw: np.random.Generator | None) -> Launch:
        return _reaches(config)[0]

    def launch_time(self, config: ContactConfig) -> float:
        return self.launch(config, None).time

    def hand(self, config: ContactConfig) -> HandFactory:
        reaches = _reaches(config)[1]

        def make_hand(display: Display, mapping: DeviceMapping, r: np.random.Generator) -> Hand:
            return ScriptedHand(config.arm, reaches)

        return make_hand

    def stop_rule(self, config: ContactConfig) -> None:
        return None

    def longest(self, config: ContactConfig) -> float:
        """``duration``, or when 0 the plan's end plus 1 s."""
        if config.duration > 0:
            return config.duration
        last = _reaches(config)[1][-1]
        return last.start + last.duration + 1.0

    def contact_y(self, config: ContactConfig) -> float:
        return float("-inf")  # the free flight ends at the first contact


def _contact_streams(seed: int) -> Streams:
    """The streams of the first trial, as :meth:`SpaceContact.run` draws them from ``seed``:
    the world's and the tracker's on the remote side, the operator's on the local side."""
    trial_rng = trial_generator(seed, 0)
    world_rng, link_rng, tracker_rng, operator_rng = trial_rng.spawn(4)
    return Streams(link_rng, (world_rng, tracker_rng), (operator_rng,))


class SpaceContact:
    """Pushing the pod with the local contact model (Figs. 6-7)."""

    name = "contact"
    description = "pushing a free-floating pod at 0.5 s delay with propagated and local models (Figs. 6-7)"

    def default_config(self) -> ContactConfig:
        return ContactConfig()

    def plan(self) -> Plan:
        """One trial, served live (:mod:`lagless.systems.space.trial_plan`)."""
        return trial_plan(self.name, _ContactTrial(), _contact_streams)

    def run(
        self,
        config: ContactConfig,
        *,
        seed: int = 0,
        on_progress: ProgressFn | None = None,
        profile: bool = False,
    ) -> RunResult:
        setup = config.setup()
        trial = _ContactTrial()
        launch, make_hand, duration = trial.launch(config, None), trial.hand(config), trial.longest(config)
        records: list[TrialRecord] = []
        for k in range(config.trials):
            progress = trial_progress(on_progress, k, config.trials)
            records.append(
                run_trial(
                    setup,
                    launch,
                    make_hand,
                    duration,
                    trial_generator(seed, config.first_trial + k),  # each trial its own stream
                    on_progress=progress,
                    profile=profile,
                )
            )
        contact_y = float("-inf")  # the free flight ends at the first contact
        rmse = pooled_prediction_rmse(records, config, setup, contact_y)
        metrics: dict[str, MetricValue] = {
            "case": config.case,
            "contacts": sum(len(r.impacts) for r in records),
            "switches_to_local": sum(r.switches for r in records),
            "local_model_error_m": local_model_error([(r.time, r.series) for r in records], config.delay),
            "prediction_rmse_m": rmse[config.estimator],
            **{f"prediction_rmse_m_{e}": rmse[e] for e in ESTIMATORS},
            "model_active_share": model_share([r.series for r in records]),
            **standard_metrics(records, config.link.energy_tolerance),
        }
        what = f"{config.case}, trial 1, {config.delay:g} s"
        first = records[0]
        result = trial_result(
            self.name, as_dict(config), seed, first.time, first.series, metrics, what, config.delay
        )
        result.timing = records[0].timing  # the first trial's (its component costs, if profiled)
        return result
