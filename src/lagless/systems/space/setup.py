"""What a space trial is built from: the link and station parameters, the trial setup a
scenario's config gives, the pod's launch, the pod model the operator's side knows a
priori, and the pod-state estimators by name."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

from lagless.config import check, param
from lagless.errors import ConfigError
from lagless.operators import DEVICE_PRESETS, OperatorParams
from lagless.systems.space.cad import CadMismatch, declared_world
from lagless.systems.space.fiducial import FiducialParams
from lagless.systems.space.fixtures import FixtureParams
from lagless.systems.space.pod import PodParams
from lagless.systems.space.pod_state import (
    ButterworthParams,
    ButterworthVelocity,
    PodStateEstimator,
    PodUKF,
    PodUKFParams,
)
from lagless.systems.space.propagation import CONTROL_STEP
from lagless.systems.space.world import PodWorldParams

__all__ = [
    "ESTIMATORS",
    "PROPAGATIONS",
    "Launch",
    "SpaceConfig",
    "SpaceLinkParams",
    "TrialSetup",
    "check_delay",
    "make_estimator",
    "pod_params",
    "setup_of",
]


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
    (:data:`ESTIMATORS`); local_model: switch to the local contact model on contact; cad: how
    the operator side's description of the test-bed differs from ``world`` (none by default)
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
    cad: CadMismatch = field(default_factory=CadMismatch)

    def __post_init__(self) -> None:
        check_delay(self.delay)

    @property
    def declared(self) -> PodWorldParams:
        """The test-bed as the operator's side knows it (:func:`~.cad.declared_world`)."""
        return declared_world(self.world, self.cad)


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
    @property
    def cad(self) -> CadMismatch: ...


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
        config.cad,
    )


class Launch(NamedTuple):
    """The pod's start: its pose (x, y, yaw) [m, m, rad] at rest, and the velocity (vx, vy,
    wz) [m/s, m/s, rad/s] it is pushed to at ``time`` [s]."""

    pose: tuple[float, float, float]
    velocity: tuple[float, float, float]
    time: float


def pod_params(world: PodWorldParams) -> PodParams:
    """The pod's model (eq. (1)) as the local side knows it a priori: the paper's mass,
    inertia and floor tilt."""
    return PodParams(mass=world.pod_mass, izz=world.pod_inertia, ax=world.tilt_accel_x, ay=world.tilt_accel_y)


def make_estimator(name: str, setup: TrialSetup) -> PodStateEstimator:
    """The pod-state estimator called ``name`` (see :data:`ESTIMATORS`)."""
    if name == "butterworth":
        return ButterworthVelocity(setup.butterworth)
    if name == "ukf":
        assumed = PodUKFParams.for_tracker(setup.tracker, setup.cad.tracker_noise)
        return PodUKF(setup.ukf if setup.ukf is not None else assumed)
    raise ConfigError(f"unknown estimator {name!r}; estimators: {', '.join(ESTIMATORS)}")
