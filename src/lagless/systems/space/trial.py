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
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from lagless.clock import TICK, Rate, RunTiming
from lagless.link import SimulatedLink
from lagless.run import run_sites
from lagless.systems.space.fiducial import FiducialReading
from lagless.systems.space.halves import HandFactory, PodLocalHalf, PodRemoteHalf, StopRule
from lagless.systems.space.pod import PodParams
from lagless.systems.space.pod_state import PodStateEstimator, model_state
from lagless.systems.space.propagation import CONTROL_STEP, PodMeasurement, PodPropagator
from lagless.systems.space.referee import Impact
from lagless.systems.space.setup import Launch, TrialSetup

__all__ = [
    "OPERATOR_SITE",
    "RECORD_EVERY",
    "ROBOT_SITE",
    "UNITS",
    "TrialRecord",
    "replay_predictions",
    "run_trial",
    "trial_generator",
    "trial_progress",
]

FloatArray = npt.NDArray[np.float64]

RECORD_EVERY = Rate(2)
"""A trial's series are recorded every 2 ms (the control period)."""


def trial_generator(seed: int, trial: int) -> np.random.Generator:
    """The random stream of trial ``trial`` (from 0) of a run seeded ``seed``: its own child of
    the seed, ``SeedSequence(seed, spawn_key=(trial,))`` (what the seed's generator would
    spawn as its ``trial``-th child), so that any one trial runs alone with the numbers it
    has among the others (``first_trial``)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(trial,))))


def trial_progress(
    on_progress: Callable[[float], None] | None, trial: int, trials: int
) -> Callable[[float], None] | None:
    """The progress callback of trial ``trial`` (from 0) of ``trials``: the whole run's fraction."""
    if on_progress is None:
        return None
    report = on_progress
    return lambda done: report((trial + done) / trials)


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
    "contacts": "-",
    "first_contact": "-",
    "switches": "-",
}
"""The unit of each series of a trial."""

OPERATOR_SITE = ("operator", "local", "device", "local_recorder")
"""The scheduled components of a trial's operator's site (the rest are the robot site's)."""
ROBOT_SITE = ("remote_control", "launch", "world", "remote_sense", "remote_recorder")
"""The scheduled components of a trial's robot site."""


def run_trial(
    setup: TrialSetup,
    launch: Launch,
    make_hand: HandFactory,
    duration: float,
    rng: np.random.Generator,
    *,
    should_stop: StopRule | None = None,
    on_progress: Callable[[float], None] | None = None,
    profile: bool = False,
) -> TrialRecord:
    """Build and run one trial for at most ``duration`` [s] (see the module docstring): its
    two halves (:mod:`lagless.systems.space.halves`) over a simulated link, recorded every
    2 ms, the robot site in a process of its own where ``link.split_sites`` and the delay
    allow.

    make_hand: the operator, given the display, the device mapping and its generator;
    should_stop: asked every 0.1 s with the world and the time, ends the trial early.
    """
    world_rng, link_rng, tracker_rng, operator_rng = rng.spawn(4)
    lp = setup.link
    link = SimulatedLink.symmetric(setup.delay, link_rng, jitter=lp.jitter, loss=lp.loss)
    remote = PodRemoteHalf(setup, launch, link.remote, world_rng, tracker_rng, should_stop)
    local = PodLocalHalf(setup, link.local, make_hand, operator_rng)
    run = run_sites(
        local,
        remote,
        link,
        duration,
        record=RECORD_EVERY,
        split=lp.split_sites,
        on_progress=on_progress,
        profile=profile,
    )
    impacts, caught = run.outcome
    series = run.series  # both halves' (their layouts name them)
    feedback = local.feedback
    return TrialRecord(
        run.time,
        series,
        impacts,
        caught,
        launch,
        feedback.arrivals,
        link,
        run.timing,
        feedback.switch.switches,
    )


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
