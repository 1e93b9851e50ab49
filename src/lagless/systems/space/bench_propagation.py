"""The propagated-model rows of ``lagless bench`` (space paper, Sec. III-C.3).

One :meth:`~lagless.systems.space.propagation.PodPropagator.update` per controller sample (500 Hz),
vision packets at 30 Hz (a drifting, spinning pod with vision noise), at round-trip delays
of 0.5, 2 and 10 s: the per-sample cost over all samples against the target ``p99 < 50 µs,
flat in the delay``, and apart for the samples with and without a packet. Beside it the
straightforward method (:func:`~lagless.systems.space.propagation.propagate_reference`: T_d / T_s
Ralston steps, what the paper runs every sample) from initial values the propagator used,
with the largest difference between the two predictions. The target is ``met`` where every
delay's p99 is under 50 µs and the largest p99 is at most twice the smallest.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
import numpy.typing as npt
from rich.console import Console
from rich.table import Table

from lagless.bench.timing import percentiles
from lagless.systems.space.pod import PodParams
from lagless.systems.space.propagation import (
    CONTROL_STEP,
    PodMeasurement,
    PodPropagator,
    delay_steps,
    propagate_reference,
)
from lagless.tables import print_table

__all__ = ["SPACE_DELAYS", "VISION_RATE", "print_space", "propagation_rows"]

FloatArray = npt.NDArray[np.float64]

SPACE_DELAYS = (0.5, 2.0, 10.0)
"""The round-trip delays measured [s]."""
VISION_RATE = 30.0
"""Rate of the vision packets [Hz]."""

_DURATION = 4.0  # simulated seconds per pass [s]: 2000 samples, 120 packets
_REFERENCE_CALLS = 10  # straightforward propagations timed per pass and delay
_TARGET_US = 50.0
_FLAT_RATIO = 2.0  # "flat in the delay": largest p99 over smallest p99 at most this
_NOISE = np.array((1e-3, 1e-3, 0.01, 2e-3, 2e-3, 0.02))  # vision noise, per component [SI]


def _stream(rng: np.random.Generator) -> list[PodMeasurement | None]:
    """Per controller sample, the vision packet that arrives in it or None: the pod's state at
    the packet's time stamp plus noise. The pod spins at 0.3 rad/s and drifts at 5 cm/s,
    accelerated by the floor tilt (the analytic solution of eq. (1), physical reading)."""
    params = PodParams()
    a = np.array((params.ax, params.ay))
    samples = round(_DURATION / CONTROL_STEP)
    stream: list[PodMeasurement | None] = [None] * samples
    for j in range(int(_DURATION * VISION_RATE)):
        stamp = j / VISION_RATE
        theta, omega = 0.2 + 0.3 * stamp, 0.3
        u = np.array((0.05, -0.02)) + a * stamp  # world velocity [m/s]
        p = np.array((0.1, 0.2)) + np.array((0.05, -0.02)) * stamp + 0.5 * a * stamp**2
        c, s = math.cos(theta), math.sin(theta)
        v = (c * u[0] + s * u[1], -s * u[0] + c * u[1])  # R(θ)ᵀ u
        state = np.array((p[0], p[1], theta, v[0], v[1], omega)) + rng.normal(0.0, _NOISE)
        stream[min(samples - 1, math.ceil(stamp / CONTROL_STEP - 1e-9))] = PodMeasurement(stamp, state)
    return stream


def _pass(delay: float, stream: list[PodMeasurement | None]) -> tuple[FloatArray, list[FloatArray]]:
    """Per-sample cost [s] of one fresh propagator over ``stream``, and the initial values it
    used (every 100th sample)."""
    propagator = PodPropagator(PodParams(), delay)
    clock = time.perf_counter_ns
    costs = np.empty(len(stream))
    initials: list[FloatArray] = []
    for k, packet in enumerate(stream):
        t0 = clock()
        prediction = propagator.update(k * CONTROL_STEP, packet)
        costs[k] = clock() - t0
        if prediction is not None and k % 100 == 0:
            initials.append(prediction.initial)
    return costs * 1e-9, initials


def _delay_row(
    delay: float, stream: list[PodMeasurement | None], costs: FloatArray, repeat: int
) -> dict[str, Any]:
    """One delay's rows from its per-sample ``costs`` [s] over ``repeat`` passes of ``stream``."""
    params = PodParams()
    has_packet = np.tile([packet is not None for packet in stream], repeat)
    # the straightforward method from initial values of the run, and the difference
    _, initials = _pass(delay, stream)
    reference: list[float] = []
    difference = 0.0
    for _ in range(repeat):
        for initial in initials[:_REFERENCE_CALLS]:
            t0 = time.perf_counter_ns()
            slow = propagate_reference(initial, delay, CONTROL_STEP, params)
            reference.append((time.perf_counter_ns() - t0) * 1e-9)
            fast = PodPropagator(params, delay)
            prediction = fast.update(0.0, initial)
            assert prediction is not None
            difference = max(difference, float(np.max(np.abs(prediction.state - slow))))
    ours: dict[str, Any] = {**percentiles(costs), "calls": len(costs)}
    ours["target"] = {
        "figure": "p99_us",
        "op": "<",
        "value": _TARGET_US,
        "text": f"p99 < {_TARGET_US:g} µs",
        "met": bool(ours["p99_us"] < _TARGET_US),
    }
    ref = {**percentiles(np.array(reference)), "calls": len(reference)}
    return {
        "delay_s": delay,
        "steps": delay_steps(delay, CONTROL_STEP),
        "propagator": ours,
        "packet_samples": {**percentiles(costs[has_packet]), "calls": int(has_packet.sum())},
        "between_packets": {**percentiles(costs[~has_packet]), "calls": int((~has_packet).sum())},
        "worst_us": float(costs.max() * 1e6),
        "reference": ref,
        "reference_over_ours_p50": ref["p50_us"] / ours["p50_us"],
        "max_abs_difference": difference,
    }


def propagation_rows(repeat: int) -> dict[str, Any]:
    """The rows of the propagated-model table (see the module docstring), each delay over
    ``repeat`` passes of the same 4 s packet stream, each with a fresh propagator."""
    repeat = max(1, repeat)
    stream = _stream(np.random.default_rng(11))
    for delay in SPACE_DELAYS:
        _pass(delay, stream)  # warm-up, not counted
    costs: dict[float, list[FloatArray]] = {delay: [] for delay in SPACE_DELAYS}
    for _ in range(repeat):  # the delays in turn, so that a change of the machine's load hits all alike
        for delay in SPACE_DELAYS:
            costs[delay].append(_pass(delay, stream)[0])
    rows = {
        f"{delay:g}": _delay_row(delay, stream, np.concatenate(costs[delay]), repeat)
        for delay in SPACE_DELAYS
    }
    p99 = [row["propagator"]["p99_us"] for row in rows.values()]
    ratio = max(p99) / min(p99)
    return {
        "control_rate_hz": 1.0 / CONTROL_STEP,
        "vision_rate_hz": VISION_RATE,
        "samples_per_pass": len(stream),
        "packets_per_pass": sum(packet is not None for packet in stream),
        "passes": repeat,
        "delays": rows,
        "target": {
            "figure": "p99_us",
            "op": "<",
            "value": _TARGET_US,
            "text": f"p99 < {_TARGET_US:g} µs, flat in the delay",
            "flat_ratio_limit": _FLAT_RATIO,
            "p99_ratio": ratio,
            "met": bool(max(p99) < _TARGET_US and ratio <= _FLAT_RATIO),
        },
    }


def print_space(console: Console, rows: dict[str, Any]) -> None:
    """The propagated-model table, from the ``propagation_rows`` results."""
    target = rows["target"]
    table = Table(
        title="propagated pod model (space paper, Sec. III-C.3)",
        caption=(
            f"One update per {1e3 / rows['control_rate_hz']:g} ms sample, vision packets at "
            f"{rows['vision_rate_hz']:g} Hz; {rows['passes']} passes of {rows['samples_per_pass']} samples "
            f"({rows['packets_per_pass']} packets) per delay. Straightforward: T_d / T_s Ralston steps "
            "every sample, as in the paper; (Nx) is its p50 over ours, Δ the largest difference of the "
            f"predictions. Flat: largest p99 / smallest = {target['p99_ratio']:.2f} "
            f"(limit {target['flat_ratio_limit']:g}); target met: {'yes' if target['met'] else 'no'}."
        ),
    )
    for column in ("what", "p50", "p99", "target", "meets target"):
        table.add_column(column, justify="left" if column == "what" else "right")

    def us(value: float) -> str:
        return f"{value:.1f} µs" if value < 1e4 else f"{value / 1e3:.1f} ms"

    for row in rows["delays"].values():
        ours = row["propagator"]
        table.add_row(
            f"T_d = {row['delay_s']:g} s ({row['steps']} steps), every sample",
            us(ours["p50_us"]),
            us(ours["p99_us"]),
            target["text"],
            "yes" if ours["target"]["met"] else "no",
        )
        for key, label in (("packet_samples", "with a packet"), ("between_packets", "between packets")):
            part = row[key]
            table.add_row(f"  {label} ({part['calls']})", us(part["p50_us"]), us(part["p99_us"]), "", "")
        ref = row["reference"]
        table.add_row(
            f"  straightforward ({row['reference_over_ours_p50']:.0f}x, Δ {row['max_abs_difference']:.1e})",
            us(ref["p50_us"]),
            us(ref["p99_us"]),
            "",
            "",
        )
    print_table(console, table)
