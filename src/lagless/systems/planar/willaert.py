"""Scenarios ``willaert_estimator`` and ``willaert_bilateral``: planar MMT over a curved
surface with a plane model estimated from five information sources (Willaert et al.,
vision-augmented multi-DOF MMT paper).

* ``willaert_estimator`` (Fig. 3): unilateral teleoperation. The operator slides the slave
  along the surface, with no force feedback; the remote side runs the plane estimator,
  and the run records the normal angle from the force, camera and trajectory sources
  against the true surface normal.
* ``willaert_bilateral`` (Fig. 4): model-mediated teleoperation, by default at a 1 s round trip
  (the paper states no delay for it: the 1 s is ours).
  The operator touches the surface on its side badly seen by the camera, then moves to
  its centre, where the camera sees it well, and slides along it and back. The local side
  renders the plane model with a proxy; the remote side executes the task with the
  hybrid controller of eq. (4).
"""

from __future__ import annotations

from dataclasses import dataclass

from lagless.clock import Rate
from lagless.config import check, group, param
from lagless.operators import DEVICE_PRESETS, OperatorParams
from lagless.results import RunResult
from lagless.run import Plan, run_plan, symmetric_channels
from lagless.scenarios.base import ProgressFn
from lagless.systems.planar.hybrid import HybridGains
from lagless.systems.planar.report import (
    planar_joint_metrics,
    planar_local_metrics,
    planar_remote_metrics,
    willaert_result,
)
from lagless.systems.planar.selector import PlaneEstimatorParams
from lagless.systems.planar.sides import (
    PlanarLocalHalf,
    PlanarRemoteHalf,
    planar_capabilities,
    planar_streams,
)
from lagless.systems.planar.stereo import StereoParams
from lagless.systems.planar.world import CurvedSurfaceParams

__all__ = [
    "WillaertBilateral",
    "WillaertConfig",
    "WillaertEstimator",
    "WillaertEstimatorConfig",
    "planar_plan",
]


@dataclass(frozen=True)
class WillaertConfig:
    """Parameters of ``willaert_bilateral`` (see ``lagless params willaert_bilateral``)."""

    delay: float = param(
        1.0, "s", "round-trip delay, split equally between the directions", low=0.0, high=10.0
    )
    duration: float = param(18.0, "s", "simulated duration", low=0.01, high=3600.0)
    jitter: float = param(0.0, "s", "delay jitter (normal std) in each direction", low=0.0, high=1.0)
    loss: float = param(0.0, "-", "packet loss probability in each direction", low=0.0, high=1.0)
    device: str = param("omega6", "-", "haptic device preset", choices=tuple(DEVICE_PRESETS))
    proxy_stiffness: float = param(
        3000.0, "N/m", "stiffness K of the rendered plane, eq. (3)", low=1.0, high=1e5
    )
    model_smoothing: float = param(
        0.05,
        "s",
        "time constant of the local plane following updates (0: eq. (2) as published)",
        low=0.0,
        high=10.0,
    )
    command_rate: float = param(1000.0, "Hz", "rate of task packets (1000/n Hz)", low=1.0, high=1000.0)
    model_rate: float = param(100.0, "Hz", "rate of plane model packets (1000/n Hz)", low=1.0, high=1000.0)
    state_rate: float = param(100.0, "Hz", "rate of robot state packets (1000/n Hz)", low=1.0, high=1000.0)
    estimator_rate: float = param(
        250.0, "Hz", "rate of the plane estimator (1000/n Hz)", low=1.0, high=1000.0
    )
    force_noise: float = param(0.05, "N", "force sensor noise (std per axis)", low=0.0, high=10.0)
    press_force: float = param(2.0, "N", "force the operator presses with", low=0.1, high=20.0)
    vision: bool = param(True, "-", "use the stereo camera (false: force, position and history only)")
    energy_tolerance: float = param(
        0.05, "J", "energy the operator's port may generate and still count as stable", low=0.0, high=100.0
    )
    # A 0.1 m radius keeps the explored arc inside the device's workspace; a stiffer arm than
    # the scene's default still errs by 10-17 mm under 3 N over the explored arc (3-6 mm near
    # its centre) and keeps the measured contact points usable.
    surface: CurvedSurfaceParams = group(
        CurvedSurfaceParams,
        start_clearance=0.03,
        surface_radius=0.1,
        shoulder_stiffness=200.0,
        elbow_stiffness=30.0,
    )
    camera: StereoParams = group(StereoParams)
    estimator: PlaneEstimatorParams = group(PlaneEstimatorParams)
    # Damping along the model normal (our addition to eq. (4); 0 is the law as published)
    # settles the loop the 1 s delay closes through the arm's compliance: the measured contact
    # point, hence the model plane, moves with the slave's force by several mm/N. Without it
    # the force wobbles while sliding, and so does the measured path, so the trajectory normal
    # is seldom reliable (about 1 % of the contact time at seeds 0-2, against 12-15 % with it).
    execution: HybridGains = group(HybridGains, normal_damping=100.0)
    operator: OperatorParams = group(OperatorParams)

    def __post_init__(self) -> None:
        check(self)
        for rate in (self.command_rate, self.model_rate, self.state_rate, self.estimator_rate):
            Rate.from_hz(rate)


@dataclass(frozen=True)
class WillaertEstimatorConfig(WillaertConfig):
    """Parameters of ``willaert_estimator``: as the bilateral ones, with no delay by default."""

    delay: float = param(
        0.0, "s", "round-trip delay, split equally between the directions", low=0.0, high=10.0
    )
    duration: float = param(15.0, "s", "simulated duration", low=0.01, high=3600.0)


def planar_plan(name: str, bilateral: bool) -> Plan:
    """The plan of scenario ``name``: its two halves over a link (the operator's site
    rendering the plane model if ``bilateral``), and its metrics. The remote side keeps its
    own control step (the task execution) when served live."""
    return Plan(
        name=name,
        streams=planar_streams,
        link_configs=symmetric_channels,
        build_remote=lambda config, endpoint, rngs, live: PlanarRemoteHalf(config, endpoint, *rngs),
        build_local=lambda config, endpoint, rngs, live: PlanarLocalHalf(config, endpoint, bilateral),
        capabilities=planar_capabilities,
        remote_metrics=planar_remote_metrics,
        local_metrics=planar_local_metrics,
        joint_metrics=planar_joint_metrics,
        result=lambda config, seed, t, series, metrics: willaert_result(
            name, bilateral, config, seed, t, series, metrics
        ),
        own_control=True,
    )


class _Willaert:
    """What both scenarios share: the plan, with or without the plane model rendered."""

    name = ""
    description = ""
    bilateral = True

    def default_config(self) -> WillaertConfig:
        return WillaertConfig()

    def plan(self) -> Plan:
        return planar_plan(self.name, self.bilateral)

    def run(
        self,
        config: WillaertConfig,
        *,
        seed: int = 0,
        on_progress: ProgressFn | None = None,
        profile: bool = False,
    ) -> RunResult:
        return run_plan(self.plan(), config, seed=seed, on_progress=on_progress, profile=profile)


class WillaertEstimator(_Willaert):
    """Unilateral recording of the normal estimates over a curved surface (Fig. 3)."""

    name = "willaert_estimator"
    description = "planar plane estimation from force, camera and trajectory over a curved surface (Fig. 3)"
    bilateral = False

    def default_config(self) -> WillaertEstimatorConfig:
        return WillaertEstimatorConfig()


class WillaertBilateral(_Willaert):
    """Model-mediated teleoperation over a curved surface (Fig. 4), by default at 1 s delay
    (the paper states none)."""

    name = "willaert_bilateral"
    description = "planar model-mediated teleoperation from five information sources (Fig. 4), at 1 s delay"
    bilateral = True
