"""Metrics and figures of the ``xu_wave`` scenario, from its recorded series.

"In contact" means the slave's measured force exceeds ``contact_threshold`` (0.3 N):
``|f_s| > 0.3 N``, as the remote side itself could tell. Comparisons across the link shift
the receiving side's series by the nominal one-way delay, ``delay / 2`` (the two directions
are equal here; jitter is left out of the shift).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lagless.clock import TICK
from lagless.config import as_dict
from lagless.metrics import energy_generated, port_energy, rms
from lagless.results import FigureSpec, MetricValue, Panel, RunResult, narrowed
from lagless.systems.pointcloud.plan import POSITION_SCALE, exploration_plan

if TYPE_CHECKING:
    from lagless.systems.pointcloud.wave_comparator import XuWaveConfig

__all__ = ["UNITS", "wave_joint_metrics", "wave_local_metrics", "wave_remote_metrics", "xu_wave_result"]

UNITS = {
    "operator_position": "m",
    "operator_velocity": "m/s",
    "hand_target": "m",
    "hand_force": "N",
    "display_force": "N",
    "device_position_scaled": "m",
    "robot_position": "m",
    "robot_command": "m",
    "measured_force": "N",
    "contact_force": "N",
    "wave_forward": "√W",
    "wave_backward": "√W",
    "sent_forward": "-",
    "sent_backward": "-",
    "hold_energy_forward": "J",
    "hold_energy_backward": "J",
    "segment": "-",
    "operator_energy": "J",
    "packet_rate_forward": "1/s",
    "packet_rate_backward": "1/s",
}
"""The unit of every recorded series (positions: device frame for the device, robot minus
``MAP_ORIGIN`` for the robot; wave variables in √W = √(N·m/s); sent_*: packets sent so far;
hold_energy_*: the deadband's hold energy so far)."""


def _shift(values: np.ndarray, ticks: int) -> tuple[np.ndarray, np.ndarray]:
    """(values[k - ticks], mask of k where that exists): a series delayed by ``ticks``."""
    out = np.roll(values, ticks, axis=0)
    valid = np.arange(len(values)) >= ticks
    return out, valid


def _per_second(sent: np.ndarray) -> np.ndarray:
    """The packets sent per second in each sample's 1 s bin [1/s], from the packets sent so
    far at each 1 ms sample (a last, shorter bin scaled by its length)."""
    if not len(sent):
        return np.zeros(0)
    per_tick = round(1.0 / TICK)
    bins = np.arange(len(sent)) // per_tick
    totals = np.zeros(int(bins[-1]) + 1)
    np.maximum.at(totals, bins, sent)
    per_bin = np.diff(totals, prepend=0.0)
    width = np.minimum(per_tick, len(sent) - per_tick * np.arange(len(totals))) * TICK
    out: np.ndarray = (per_bin / width)[bins]
    return out


def _in_contact(config: XuWaveConfig, series: dict[str, np.ndarray]) -> np.ndarray:
    """Where the slave's measured force exceeds ``contact_threshold``."""
    return np.asarray(np.linalg.norm(series["measured_force"], axis=1) > config.contact_threshold)


def _final(values: np.ndarray) -> float:
    return float(values[-1]) if values.size else 0.0


def _hold_energy(series: dict[str, np.ndarray], direction: str) -> dict[str, MetricValue]:
    """The wave deadband's hold energy in ``direction`` [J], where the coupling has one
    (``coupling=wave``)."""
    name = f"hold_energy_{direction}"
    return {f"deadband_energy_{direction}_J": _final(series[name])} if name in series else {}


def wave_local_metrics(config: XuWaveConfig, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    """The operator's port: energy, stability (every series finite, and no more energy
    generated than the config's tolerance), the largest displayed force, and the forward
    wave deadband's hold energy (:func:`_hold_energy`). Adds the series ``operator_energy`` [J],
    ``device_position_scaled`` [m] and ``packet_rate_forward`` [1/s]."""
    energy = port_energy(series["hand_force"], series["operator_velocity"], TICK)
    series["operator_energy"] = energy
    series["device_position_scaled"] = POSITION_SCALE * series["operator_position"]
    series["packet_rate_forward"] = _per_second(series["sent_forward"])
    generated = energy_generated(energy)
    finite = all(np.isfinite(v).all() for v in series.values())
    return {
        "stable": bool(finite and generated <= config.energy_tolerance),
        "energy_generated_J": generated,
        "operator_energy_J": _final(energy),
        "max_operator_force_N": float(np.max(np.linalg.norm(series["display_force"], axis=1), initial=0.0)),
        **_hold_energy(series, "forward"),
    }


def wave_remote_metrics(config: XuWaveConfig, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    """The contact and the backward packets: the true contact force, the contact time, the
    backward packet rate in contact and the backward wave deadband's hold energy. Adds the
    series ``packet_rate_backward`` [1/s]."""
    series["packet_rate_backward"] = _per_second(series["sent_backward"])
    in_contact = _in_contact(config, series)
    contact_s = float(np.count_nonzero(in_contact) * TICK)
    sent = np.diff(series["sent_backward"], prepend=0.0)
    truth = np.linalg.norm(series["contact_force"], axis=1)
    return {
        "max_contact_force_N": float(np.max(truth, initial=0.0)),
        "mean_contact_force_N": float(truth[in_contact].mean()) if in_contact.any() else 0.0,
        "contact_time_s": contact_s,
        "packet_rate_contact_hz": float(sent[in_contact].sum() / contact_s) if contact_s else 0.0,
        **_hold_energy(series, "backward"),
    }


def wave_joint_metrics(config: XuWaveConfig, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    """What needs both halves' series: force and position tracking (the receiving side's
    series shifted by the one-way delay), the slave's contact while the operator presses,
    and the forward packet rate in contact."""
    one_way = round(config.delay / 2 / TICK)
    in_contact = _in_contact(config, series)
    contact_s = float(np.count_nonzero(in_contact) * TICK)
    sent = np.diff(series["sent_forward"], prepend=0.0)
    # Force tracking: the displayed force against the measured force one way earlier.
    remote_force, valid = _shift(config.force_scale * series["measured_force"], one_way)
    force_rms = rms((series["display_force"] - remote_force)[valid])
    # Position tracking: the robot against the scaled device one way earlier.
    device_then, valid_p = _shift(POSITION_SCALE * series["operator_position"], one_way)
    position_error = (series["robot_position"] - device_then)[valid_p]
    # The slave keeps contact while the operator presses (the plan shifted by the forward delay).
    scene = config.scene
    plan = exploration_plan(config.press_force, scene.tool_radius, scene)
    pressing = np.array([w.press for w in plan], dtype=bool)
    segment_then, valid_s = _shift(series["segment"].astype(int), one_way)
    pressed = valid_s & pressing[np.clip(segment_then, 0, len(pressing) - 1)]
    return {
        "contact_fraction_pressing": float(in_contact[pressed].mean()) if pressed.any() else 0.0,
        "force_tracking_rms_N": force_rms,
        "position_error_rms_m": rms(position_error),
        "final_position_error_m": float(np.linalg.norm(position_error[-1])) if len(position_error) else 0.0,
        "packet_rate_contact_forward_hz": float(sent[in_contact].sum() / contact_s) if contact_s else 0.0,
    }


def xu_wave_result(
    config: XuWaveConfig,
    seed: int,
    t: np.ndarray,
    series: dict[str, np.ndarray],
    metrics: dict[str, MetricValue],
) -> RunResult:
    """The :class:`RunResult` of ``xu_wave`` for the series recorded (both halves', or one
    half's: the units, figures and MCAP topics are narrowed to the series present)."""
    handle = "handle (operator's device), scaled"
    command = "robot command"
    robot = "robot tool"
    felt = ("displayed on the handle", "robot's force sensor", "surface on the robot tool (true)")
    figures = (
        FigureSpec(
            "position",
            "Scaled device, robot command and robot position (robot minus MAP_ORIGIN)",
            (
                Panel(
                    ("device_position_scaled[0]", "robot_command[0]", "robot_position[0]"),
                    "x, along the path [m]",
                    (handle, command, robot),
                ),
                Panel(
                    ("device_position_scaled[2]", "robot_command[2]", "robot_position[2]"),
                    "z, up [m]",
                    (handle, command, robot),
                ),
            ),
        ),
        FigureSpec(
            "force",
            "Displayed, measured and true contact force",
            (
                Panel(("display_force[2]", "measured_force[2]", "contact_force[2]"), "force z, up [N]", felt),
                Panel(
                    ("display_force[0]", "measured_force[0]", "contact_force[0]"), "force x, along [N]", felt
                ),
            ),
        ),
        FigureSpec(
            "packet_rate",
            "Packets sent per second (1 s bins)",
            (
                Panel(
                    ("packet_rate_forward", "packet_rate_backward"),
                    "packet rate [1/s]",
                    ("forward (operator to robot)", "backward (robot to operator)"),
                ),
            ),
        ),
        FigureSpec(
            "energy",
            "Energy at the operator's port",
            (
                Panel(
                    ("operator_energy",), "energy into the port [J]", ("from the hand (below 0: generated)",)
                ),
            ),
        ),
    )
    topics = {
        "/operator": (
            "operator_position",
            "operator_velocity",
            "hand_target",
            "hand_force",
            "display_force",
            "device_position_scaled",
            "operator_energy",
            "segment",
        ),
        "/robot": ("robot_position", "robot_command", "measured_force", "contact_force"),
        "/link": (
            "wave_forward",
            "wave_backward",
            "sent_forward",
            "sent_backward",
            "hold_energy_forward",
            "hold_energy_backward",
            "packet_rate_forward",
            "packet_rate_backward",
        ),
    }
    units, kept, topics = narrowed(series, UNITS, figures, topics)
    return RunResult("xu_wave", as_dict(config), seed, t, series, units, metrics, kept, topics)
