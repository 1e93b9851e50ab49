"""The two halves of a space trial: the robot site (the test-bed) and the operator's site.

* :class:`PodRemoteHalf`: the air-bearing test-bed (:mod:`lagless.systems.space.world`)
  with the pod at its start pose, the overhead fiducial tracker, the push at the launch
  time, and :class:`~lagless.systems.space.remote.PodRemoteSide`; it judges the first
  contact (its :meth:`~PodRemoteHalf.outcome`: the impacts and whether the pod is caught)
  and may end the trial early (``should_stop``).
* :class:`PodLocalHalf`: the operator station: the haptic device, the local side with
  :class:`~lagless.systems.space.pod_feedback.PodFeedback` (estimation, propagation, the
  local contact model from the declared CAD, the switch, the display, the fixtures) and the
  simulated operator acting on the display.

They share only the link's packets; a trial composes them with
:func:`~lagless.run.run_sites` (:func:`lagless.systems.space.trial.run_trial`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import ClassVar

import numpy as np

from lagless.clock import TICK, Rate, Scheduler, StepFn
from lagless.link import Endpoint
from lagless.local import LocalSide
from lagless.operators import HapticDevice, device_preset
from lagless.run import HalfDefaults, schedule_robot_site
from lagless.scenarios.loop import Hand, OperatorLoop
from lagless.sensors import ForceSensor, IdealEncoders
from lagless.systems.space.cad import declared_contact, declared_shape, robot_home
from lagless.systems.space.display import Display
from lagless.systems.space.fiducial import FiducialTracker
from lagless.systems.space.fixtures import catching_fixtures
from lagless.systems.space.interceptor import DeviceMapping
from lagless.systems.space.local_contact import LocalContactModel
from lagless.systems.space.phantom.robot import VirtualRobot
from lagless.systems.space.pod_feedback import PodFeedback
from lagless.systems.space.propagation import PaperLoopPropagator, PodPropagator
from lagless.systems.space.referee import Impact
from lagless.systems.space.remote import PodRemoteSide
from lagless.systems.space.servo import PodServo, nominal_impedance
from lagless.systems.space.setup import Launch, TrialSetup, make_estimator, pod_params
from lagless.systems.space.switching import ActiveModel, ModelSwitch
from lagless.systems.space.world import PodWorld, build_pod_world

__all__ = ["HandFactory", "PodLocalHalf", "PodRemoteHalf", "StopRule"]

HandFactory = Callable[[Display, DeviceMapping, np.random.Generator], Hand]
"""Makes the simulated operator from the display, the device mapping and its generator."""

_NAN2 = [math.nan, math.nan]
StopRule = Callable[[PodWorld, float], bool]
"""Asked every 0.1 s with the world and the time [s]: whether the trial is over."""


class PodRemoteHalf(HalfDefaults):
    """The robot site of a space trial (see the module notes).

    setup: the trial's setup; launch: the pod's start and push; endpoint: the remote side's
    end of the link; world_rng, tracker_rng: the generators of the world's disturbances
    (the tether) and of the tracker's noise; should_stop: ends the trial early (None: never)
    """

    layout: ClassVar[dict[str, int]] = {
        "pod_true": 3,
        "robot_position": 3,
        "robot_force": 3,
        "contacts": 1,
        "first_contact": 1,
    }
    """The recorded series and their widths: the pod's true pose, the robot's true position
    and the force on it, the contacts begun so far, and the first one's verdict (0 none yet,
    1 a catch, 2 a hit)."""

    def __init__(
        self,
        setup: TrialSetup,
        launch: Launch,
        endpoint: Endpoint,
        world_rng: np.random.Generator,
        tracker_rng: np.random.Generator,
        should_stop: StopRule | None = None,
    ) -> None:
        lp = setup.link
        self.world = world = build_pod_world(setup.world, world_rng)
        world.reset(launch.pose, (0.0, 0.0, 0.0))
        tracker = FiducialTracker(world.fiducial_pose, setup.tracker, tracker_rng)
        home = world.home.copy()
        # The robot's own sensors; simplification: ideal encoders and a noise-free force
        # sensor (the paper gives neither's resolution or noise).
        encoders = IdealEncoders(world)
        force_sensor = ForceSensor(world.tool_force_raw, 0.0, tracker_rng)  # noise-free: never draws
        self.remote = PodRemoteSide(
            world,
            endpoint,
            PodServo(setup.world, home, world.drive_forces()),
            nominal_impedance(setup.world),
            encoders,
            force_sensor,
            tracker,
            Rate(lp.state_period),
            home,
            lp.scale,
            world.timestep,
        )
        self.launch = launch
        self._launch_tick = round(launch.time / TICK)
        self._should_stop = should_stop

    def _push(self, tick: int, t: float) -> None:
        if tick == self._launch_tick:
            self.world.push(self.launch.velocity)

    def schedule(self, scheduler: Scheduler, control: StepFn | None = None) -> None:
        """The robot site's components, the push ("launch") before the physics step."""
        schedule_robot_site(
            scheduler,
            self.remote,
            self.world,
            control,
            before_physics=[("launch", "robot_control", self._push)],
        )

    def row(self) -> list[float]:
        """This tick's values of :attr:`layout`."""
        world = self.world
        impacts = world.impacts
        first = (1.0 if impacts[0].caught else 2.0) if impacts else 0.0
        return [
            *world.pod_pose(),
            *world.tool_position().tolist(),
            *world.tool_force_raw().tolist(),
            float(len(impacts)),
            first,
        ]

    def outcome(self) -> tuple[list[Impact], bool]:
        """The world's verdicts: every contact start, and whether the pod is caught."""
        return self.world.impacts, self.world.caught

    def over(self, t: float) -> bool:
        """What ``should_stop`` says of the world at ``t`` [s]."""
        return self._should_stop is not None and self._should_stop(self.world, t)


class PodLocalHalf(HalfDefaults):
    """The operator's site of a space trial (see the module notes).

    setup: the trial's setup; endpoint: the local side's end of the link; make_hand: the
    simulated operator; operator_rng: its generator

    Everything it knows of the test-bed is declared (:mod:`lagless.systems.space.cad`): the
    robot's home, which the device maps around, the pod's model and the local contact
    model, from the setup's world parameters with its CAD mismatch applied.
    """

    layout: ClassVar[dict[str, int]] = {
        "pod_delayed": 2,
        "pod_predicted": 2,
        "prediction_time": 1,
        "pod_shown": 2,
        "local_active": 1,
        "virtual_robot": 3,
        "device_position": 3,
        "device_velocity": 3,
        "hand_force": 3,
        "display_force": 3,
        "local_contact_force": 3,
        "switches": 1,
    }
    """The recorded series and their widths (NaN before the first prediction); ``switches``
    counts the switches to the local model so far."""

    def __init__(
        self,
        setup: TrialSetup,
        endpoint: Endpoint,
        make_hand: HandFactory,
        operator_rng: np.random.Generator,
    ) -> None:
        lp = setup.link
        home = robot_home()
        declared = setup.declared  # the test-bed as this side knows it
        pod = pod_params(declared)
        robot = VirtualRobot()
        robot = VirtualRobot(base=tuple((home - robot.position).tolist()))  # its home is the robot's
        self.device = device = HapticDevice(device_preset(lp.device))
        self.shape = declared_shape(declared)  # the pod's and the effector's drawings
        propagator = (PodPropagator if lp.propagation == "incremental" else PaperLoopPropagator)(
            pod, setup.delay
        )
        self.feedback = PodFeedback(
            make_estimator(setup.estimator, setup),
            propagator,
            robot,
            LocalContactModel(pod, declared_contact(declared), self.shape),
            ModelSwitch(setup.delay),
            Display(setup.mode),
            home,
            lp.scale,
            declared.effector_yaw,
            pod,
            fixtures=catching_fixtures(setup.fixtures),
            local_model=setup.local_model,
            max_force=device.params.max_force,
        )
        self.local = LocalSide(device, endpoint, self.feedback, Rate(lp.command_period))
        self.mapping = mapping = DeviceMapping(
            origin_x=float(home[0]), origin_y=float(home[1]), scale=lp.scale
        )
        self.hand = make_hand(self.feedback.display, mapping, operator_rng)
        self.hands = OperatorLoop(self.hand, self.local, setup.arm.hand_mass)

    def schedule(self, scheduler: Scheduler) -> None:
        """Add "operator", "local" and "device" to ``scheduler``, at the haptic rate."""
        self.hands.add_to(scheduler)

    def row(self) -> list[float]:
        """This tick's values of :attr:`layout`."""
        feedback, device = self.feedback, self.device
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
            *self.hands.hand_force.tolist(),
            *feedback.force_out.tolist(),
            *feedback.contact_force.tolist(),
            float(feedback.switch.switches),
        ]
