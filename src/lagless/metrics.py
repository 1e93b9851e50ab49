"""Metrics shared by the scenarios: energy at the operator's port, link traffic, errors.

Stability criterion (used for the ``stable`` metric of every scenario). The operator
holds the device; the power flowing from the hand into the teleoperator is
``P = F_hand · v_device``, and its integral ``E(t)`` is the energy the operator has put
in so far. A passive teleoperator can only give back what it was given, so ``E(t)``
never falls below zero. An unstable one generates energy that it pushes into the hand,
and ``E(t)`` falls below zero and keeps falling as the oscillation grows. We call a run
*stable* when the energy generated at the operator's port, ``max(0, -min_t E(t))``,
stays within a small tolerance (default 0.05 J), and every force stayed finite.
"""

from __future__ import annotations

import math

import numpy as np

from lagless.clock import TICK
from lagless.link import ChannelStats

__all__ = [
    "energy_generated",
    "link_metrics",
    "operator_port_metrics",
    "port_energy",
    "rms",
    "timing_metrics",
]


def port_energy(force: np.ndarray, velocity: np.ndarray, dt: float) -> np.ndarray:
    """The energy that entered a port up to each sample [J].

    force: (N, 3) force applied at the port [N]; velocity: (N, 3) port velocity [m/s];
    dt: sample interval [s]. Rectangle rule: E[k] = dt · sum_{i <= k} F[i]·v[i].
    """
    power = np.einsum("ij,ij->i", force, velocity)
    return np.cumsum(power, dtype=np.float64) * dt


def energy_generated(energy: np.ndarray) -> float:
    """Energy a port gave back beyond what it received, ``max(0, -min E)`` [J]."""
    if energy.size == 0:
        return 0.0
    return float(max(0.0, -np.min(energy)))


def rms(values: np.ndarray) -> float:
    """Root mean square of the norms of the rows of ``values`` (or of a 1-D array)."""
    if values.size == 0:
        return 0.0
    if values.ndim == 2:
        return float(np.sqrt(np.mean(np.einsum("ij,ij->i", values, values))))
    return float(np.sqrt(np.mean(values * values)))


def link_metrics(
    forward: ChannelStats, backward: ChannelStats, duration: float
) -> dict[str, float | int | None]:
    """Packet and bit rates, loss and latency of both link directions.

    forward, backward: the :class:`~lagless.link.ChannelStats` of each direction;
    duration: the run's simulated duration [s]. A direction that delivered no packet has no
    latency (None).
    """
    out: dict[str, float | int | None] = {}
    for direction, stats in (("forward", forward), ("backward", backward)):
        s = stats.summary(duration)
        out[f"packet_rate_{direction}_hz"] = float(s["packet_rate_hz"])
        out[f"bitrate_{direction}_bps"] = float(s["bitrate_bps"])
        out[f"loss_rate_{direction}"] = float(s["loss_rate"])
        latency = float(s["mean_latency_s"])
        out[f"mean_latency_{direction}_s"] = None if math.isnan(latency) else latency
        out[f"decode_errors_{direction}"] = int(stats.decode_errors)
    return out


def operator_port_metrics(series: dict[str, np.ndarray], energy_tolerance: float) -> dict[str, float | bool]:
    """The operator's port of a run recorded at the tick: ``stable`` (every given series
    finite and at most ``energy_tolerance`` [J] generated), ``energy_generated_J``,
    ``operator_energy_J`` (E at the end) and ``max_operator_force_N``; adds the series
    ``operator_energy`` [J]. Reads ``hand_force``, ``operator_velocity`` and ``display_force``."""
    # The hand force of a tick acts while the handle moves at the tick's new velocity.
    energy = port_energy(series["hand_force"], series["operator_velocity"], TICK)
    series["operator_energy"] = energy
    generated = energy_generated(energy)
    finite = all(np.isfinite(v).all() for v in series.values())
    return {
        "stable": bool(finite and generated <= energy_tolerance),
        "energy_generated_J": generated,
        "operator_energy_J": float(energy[-1]) if energy.size else 0.0,
        "max_operator_force_N": float(np.max(np.linalg.norm(series["display_force"], axis=1), initial=0.0)),
    }


def timing_metrics(sim_time: float, wall_time: float) -> dict[str, float]:
    """Simulated and wall-clock time of a run [s] and their ratio."""
    return {
        "sim_time_s": sim_time,
        "wall_time_s": wall_time,
        "real_time_factor": sim_time / wall_time if wall_time > 0 else float("inf"),
    }
