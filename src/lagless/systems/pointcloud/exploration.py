"""Scenario ``xu_exploration``: point-cloud model-mediated teleoperation with perception-based
model updating (Xu et al., the point-cloud MMT paper, Sec. V).

The remote world is the book-and-plank scene (:mod:`lagless.systems.pointcloud.world`): a hardcover
book flat on a hard base and a rougher plank sloping down on foam, under a Cartesian robot
with a force/torque sensor and a ToF camera more than 20 cm from its tool. The operator
follows Fig. 11 (:mod:`lagless.systems.pointcloud.plan`): above A in free space, touch A on the
book, slide across the book and onto the plank, hold, and leave at B; at T_f = T_b = 0.5 s.

* The remote side (:class:`lagless.systems.pointcloud.remote.CloudRemoteSide`) sends the filtered depth
  maps in free space, estimates k and µ in contact and sends them when they change by a JND,
  compensates position errors and protects against over-pressing (Sec. IV).
* The local side (:class:`lagless.systems.pointcloud.cloud_feedback.CloudFeedback`) renders the newest point
  cloud with the friction-cone proxy at 1 kHz, blending new k and µ in over 500 ms.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from lagless.codecs import CODECS
from lagless.config import check, group, param
from lagless.control import CartesianGains
from lagless.operators import DEVICE_PRESETS, OperatorParams
from lagless.results import MetricValue, RunResult
from lagless.run import Plan, run_plan, symmetric_channels
from lagless.scenarios.base import ProgressFn
from lagless.systems.pointcloud.contact_properties import ContactPropertyParams
from lagless.systems.pointcloud.proxy import CloudProxyParams
from lagless.systems.pointcloud.remote import CloudRemoteParams
from lagless.systems.pointcloud.report import xu_joint_metrics, xu_local_metrics, xu_remote_metrics, xu_result
from lagless.systems.pointcloud.sides import (
    XuLocalHalf,
    XuRemoteHalf,
    xu_capabilities,
    xu_streams,
)
from lagless.systems.pointcloud.tof import ToFParams
from lagless.systems.pointcloud.world import BookPlankParams

__all__ = ["XuConfig", "XuExploration", "xu_plan"]


@dataclass(frozen=True)
class XuConfig:
    """Parameters of ``xu_exploration`` (see ``lagless params xu_exploration``)."""

    delay: float = param(1.0, "s", "round-trip delay, split equally (T_f = T_b)", low=0.0, high=10.0)
    duration: float = param(16.5, "s", "simulated duration", low=0.01, high=3600.0)
    jitter: float = param(0.0, "s", "delay jitter (normal std) in each direction", low=0.0, high=1.0)
    loss: float = param(0.0, "-", "packet loss probability in each direction", low=0.0, high=1.0)
    device: str = param("omega6", "-", "haptic device preset", choices=tuple(DEVICE_PRESETS))
    press_force: float = param(4.0, "N", "force the operator presses with", low=0.1, high=20.0)
    blend_period: float = param(
        0.5, "s", "updating period of k and µ on the local side", low=0.001, high=10.0
    )
    force_noise: float = param(0.02, "N", "force sensor noise (std per axis)", low=0.0, high=10.0)
    encoder_resolution: float = param(1e-6, "m", "joint encoder count", low=1e-9, high=1e-3)
    codec: str = param(
        "default",
        "-",
        "depth codec of the geometry stream (default: the best measured)",
        choices=("default", *CODECS),
    )
    wave_comparison: bool = param(
        True, "-", "also run the wave-variable comparator (Table IV) for its packet rate"
    )
    energy_tolerance: float = param(
        0.05, "J", "energy the operator's port may generate and still count as stable", low=0.0, high=100.0
    )
    scene: BookPlankParams = group(BookPlankParams)
    tof: ToFParams = group(ToFParams)
    # The proxy's R2 is the tool's radius, so that the model is touched where the tool
    # touches the object; R1 sits the paper's 5 mm inside it. It rests R2 above a plane
    # fitted to the points near it (surface=points: in the band, as published; see
    # lagless.systems.pointcloud.proxy), the surface the remote side estimates k against.
    proxy: CloudProxyParams = group(CloudProxyParams, r1=0.005, band=0.005, r3=0.02, surface="plane")
    estimator: ContactPropertyParams = group(ContactPropertyParams)
    remote: CloudRemoteParams = group(CloudRemoteParams)
    # A stiff, position-like slave (the paper's KUKA LWR): its command and its tool differ
    # little, so eq. (6)'s d measures the object's compliance
    slave: CartesianGains = group(CartesianGains, stiffness=20000.0, damping=120.0, mass=0.5)
    operator: OperatorParams = group(OperatorParams)

    def __post_init__(self) -> None:
        check(self)


def xu_plan() -> Plan:
    """The plan of ``xu_exploration``: its two halves over a link, its metrics, and (if the
    config asks) the wave-variable comparator's packet rate in contact."""
    return Plan(
        name="xu_exploration",
        streams=xu_streams,
        link_configs=symmetric_channels,
        build_remote=lambda config, endpoint, rngs, live: XuRemoteHalf(config, endpoint, *rngs, live=live),
        build_local=lambda config, endpoint, rngs, live: XuLocalHalf(config, endpoint, live=live),
        capabilities=xu_capabilities,
        remote_metrics=xu_remote_metrics,
        local_metrics=xu_local_metrics,
        joint_metrics=xu_joint_metrics,
        result=xu_result,
        own_control=True,
        extra_metrics=_wave_metrics,
    )


class XuExploration:
    """Point-cloud MMT over the book and the plank (Figs. 11-14, Tables II-IV)."""

    name = "xu_exploration"
    description = "point-cloud MMT with JND-triggered k and µ updates over a book and a plank (Figs. 11-14)"

    def default_config(self) -> XuConfig:
        return XuConfig()

    def plan(self) -> Plan:
        return xu_plan()

    def run(
        self,
        config: XuConfig,
        *,
        seed: int = 0,
        on_progress: ProgressFn | None = None,
        profile: bool = False,
    ) -> RunResult:
        return run_plan(xu_plan(), config, seed=seed, on_progress=on_progress, profile=profile)


def _wave_metrics(config: XuConfig, seed: int) -> dict[str, MetricValue]:
    """``packet_rate_contact_wave_hz`` (None if the config does not ask for the comparison)."""
    rate = _wave_packet_rate(config, seed) if config.wave_comparison else None
    return {"packet_rate_contact_wave_hz": rate}


def _wave_packet_rate(config: XuConfig, seed: int) -> float:
    """The backward packet rate during contact of the wave-variable comparator [1/s]."""
    from lagless.scenarios import get_scenario

    scenario = get_scenario("xu_wave")
    wave_config = scenario.default_config()
    wave_config = dataclasses.replace(
        wave_config,
        delay=config.delay,
        jitter=config.jitter,
        loss=config.loss,
        duration=config.duration,
        device=config.device,
        press_force=config.press_force,
    )
    metrics = scenario.run(wave_config, seed=seed).metrics
    return float(metrics["packet_rate_contact_hz"])  # type: ignore[arg-type]
