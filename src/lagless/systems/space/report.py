"""Metrics and figures of the space paper's scenarios (``catching``, ``contact``), computed
from the trials' recorded series after the runs.

Prediction error (``prediction_rmse_m``, Sec. IV-A). A prediction made at local time t is for
the pod at remote time ``t_p`` (the measurement's capture time plus T_d, moved on by the
samples since): it is compared with the true pod at ``t_p``. It counts once it has
converged: ``t_p`` at least one round trip plus ``settle`` after the push (the push is first
propagated one round trip after it happened), and until the pod meets the robot (the first
contact) or, for a miss, reaches the contact line. Pooled over every attempt of every trial;
x and y apart, as the paper reports them.

Local model error (``local_model_error_m``, Sec. IV-B). While the local model is in use, its
pod at local time t predicts the remote pod one forward delay later (when the command of t
arrives): the mean absolute difference, x and y apart.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from lagless.clock import TICK
from lagless.metrics import energy_generated, port_energy
from lagless.results import FigureSpec, MetricValue, Panel, RunResult, XYFigure
from lagless.systems.space.propagation import CONTROL_STEP
from lagless.systems.space.setup import ESTIMATORS, TrialSetup, make_estimator, pod_params
from lagless.systems.space.trial import UNITS, TrialRecord, replay_predictions

if TYPE_CHECKING:
    from lagless.systems.space.catching import CatchingConfig
    from lagless.systems.space.world import PodWorldParams

__all__ = [
    "aligned_prediction",
    "catching_result",
    "local_model_error",
    "model_share",
    "pooled_prediction_rmse",
    "prediction_errors",
    "standard_metrics",
    "trial_result",
]


def _free_flight_end(record: TrialRecord, contact_y: float) -> float:
    """When the free flight ends [s]: the first contact, else the pod reaching the contact line."""
    if record.impacts:
        return record.impacts[0].time
    y = record.series["pod_true"][:, 1]
    past = np.flatnonzero(y <= contact_y)
    return float(record.time[past[0]]) if past.size else float(record.time[-1])


def prediction_errors(
    record: TrialRecord,
    position: np.ndarray,
    target: np.ndarray,
    delay: float,
    settle: float,
    contact_y: float,
) -> np.ndarray:
    """The converged predictions' errors (n, 2) [m] of one attempt (see the module docstring).

    position: predicted (x, y) (N, 2) [m]; target: the times they are for (N,) [s]."""
    start = record.launch.time + delay + settle
    end = min(_free_flight_end(record, contact_y), float(record.time[-1]))
    keep = np.isfinite(target) & (target >= start) & (target <= end)
    if not keep.any():
        return np.zeros((0, 2))
    truth = record.series["pod_true"]
    true_x = np.interp(target[keep], record.time, truth[:, 0])
    true_y = np.interp(target[keep], record.time, truth[:, 1])
    errors: np.ndarray = position[keep] - np.column_stack((true_x, true_y))
    return errors


def _rmse(errors: list[np.ndarray]) -> dict[str, float] | None:
    e = np.concatenate(errors) if errors else np.zeros((0, 2))
    if not e.size:
        return None
    return {"x": float(np.sqrt(np.mean(e[:, 0] ** 2))), "y": float(np.sqrt(np.mean(e[:, 1] ** 2)))}


def local_model_error(records: list[TrialRecord], delay: float) -> dict[str, float] | None:
    """Mean absolute error (x, y) [m] of the local model's pod (see the module docstring)."""
    errors = []
    for r in records:
        active = r.series["local_active"] > 0.5
        if not active.any():
            continue
        when = r.time[active] + delay / 2
        inside = when <= r.time[-1]
        truth = r.series["pod_true"]
        shown = r.series["pod_shown"][active][inside]
        when = when[inside]
        true = np.column_stack((np.interp(when, r.time, truth[:, 0]), np.interp(when, r.time, truth[:, 1])))
        errors.append(shown - true)
    if not errors:
        return None
    e = np.abs(np.concatenate(errors))
    return {"x": float(e[:, 0].mean()), "y": float(e[:, 1].mean())}


def aligned_prediction(record: TrialRecord) -> np.ndarray:
    """The prediction (N, 2) [m] drawn at the time it is for (Fig. 5's shift), NaN where
    none is for that time."""
    target = record.series["prediction_time"]
    position = record.series["pod_predicted"]
    ok = np.isfinite(target)
    out = np.full((len(record.time), 2), math.nan)
    if ok.sum() < 2:
        return out
    order = np.argsort(target[ok], kind="stable")
    xp = target[ok][order]
    inside = (record.time >= xp[0]) & (record.time <= xp[-1])
    for k in range(2):
        out[inside, k] = np.interp(record.time[inside], xp, position[ok][order][:, k])
    return out


def standard_metrics(records: list[TrialRecord], tolerance: float) -> dict[str, MetricValue]:
    """The standard metrics over every attempt (rates over the total simulated time)."""
    sim = sum(r.timing.sim_time_s for r in records)
    wall = sum(r.timing.wall_time_s for r in records)
    finite = all(all(np.isfinite(v[~np.isnan(v)]).all() for v in r.series.values()) for r in records)
    forces = [np.linalg.norm(r.series["display_force"], axis=1) for r in records]
    generated = max(
        energy_generated(port_energy(r.series["hand_force"], r.series["device_velocity"], CONTROL_STEP))
        for r in records
    )
    out: dict[str, MetricValue] = {
        "stable": bool(finite and generated <= tolerance and all(np.isfinite(f).all() for f in forces)),
        "energy_generated_J": generated,
        "max_operator_force_N": float(max(f.max(initial=0.0) for f in forces)),
    }
    for direction in ("forward", "backward"):
        stats = [getattr(r.link, direction).stats for r in records]
        packets = sum(s.sent_packets for s in stats)
        sent_bytes = sum(s.sent_bytes for s in stats)
        out[f"packet_rate_{direction}_hz"] = packets / sim if sim > 0 else 0.0
        out[f"bitrate_{direction}_bps"] = 8 * sent_bytes / sim if sim > 0 else 0.0
    out["sim_time_s"] = sim
    out["wall_time_s"] = wall
    out["real_time_factor"] = sim / wall if wall > 0 else float("inf")
    return out


def model_share(records: list[TrialRecord]) -> dict[str, float]:
    """The share of samples with a prediction in which each model was in use."""
    known = np.concatenate([np.isfinite(r.series["prediction_time"]) for r in records])
    local = np.concatenate([r.series["local_active"] > 0.5 for r in records])
    n = max(int(known.sum()), 1)
    return {"propagated": float((known & ~local).sum() / n), "local": float((known & local).sum() / n)}


def _figures(record: TrialRecord, what: str) -> tuple[FigureSpec | XYFigure, ...]:
    return (
        FigureSpec(
            "prediction",
            f"Remote and shown pod (shown: one forward delay later), {what}",
            (
                Panel(
                    ("pod_true[0]", "pod_shown_aligned[0]", "pod_delayed[0]", "robot_position[0]"), "x [m]"
                ),
                Panel(
                    ("pod_true[1]", "pod_shown_aligned[1]", "pod_delayed[1]", "robot_position[1]"), "y [m]"
                ),
                Panel(("local_active",), "local model in use"),
            ),
        ),
        FigureSpec(
            "robot",
            f"Device, virtual and remote robot (Fig. 7), {what}",
            (
                Panel(("device_position[0]", "virtual_robot[0]", "robot_position[0]"), "x [m]"),
                Panel(("device_position[1]", "virtual_robot[1]", "robot_position[1]"), "y [m]"),
                Panel(("display_force[0]", "display_force[1]", "local_contact_force[1]"), "force [N]"),
            ),
        ),
        XYFigure(
            "paths",
            f"Pod and gripper paths on the test-bed, {what}",
            (
                ("pod (true)", "pod_true[0]", "pod_true[1]"),
                ("pod (shown model)", "pod_shown[0]", "pod_shown[1]"),
                ("robot", "robot_position[0]", "robot_position[1]"),
            ),
            "x [m]",
            "y [m]",
        ),
    )


def _later(values: np.ndarray, shift: float) -> np.ndarray:
    """``values`` (sampled every 2 ms) drawn ``shift`` [s] later, NaN before."""
    k = round(shift / CONTROL_STEP)
    out = np.full_like(values, math.nan)
    out[k:] = values[: len(values) - k]
    return out


def trial_result(
    name: str,
    config_dict: dict[str, Any],
    seed: int,
    record: TrialRecord,
    metrics: dict[str, MetricValue],
    what: str,
    delay: float,
) -> RunResult:
    """A :class:`RunResult` with ``record``'s series and figures and the given metrics.

    Besides the trial's series: ``pod_aligned``, the propagated prediction drawn at the time
    it is for (Fig. 5's shift), and ``pod_shown_aligned``, the shown pod (propagated or
    local) drawn one forward delay (``delay / 2``) later, when the command of its time lands."""
    series = dict(record.series)
    series["pod_aligned"] = aligned_prediction(record)
    series["pod_shown_aligned"] = _later(record.series["pod_shown"], delay / 2)
    units = {**UNITS, "pod_aligned": "m", "pod_shown_aligned": "m"}
    topics = {
        "/pod": (
            "pod_true",
            "pod_delayed",
            "pod_predicted",
            "prediction_time",
            "pod_shown",
            "pod_aligned",
            "pod_shown_aligned",
        ),
        "/robot": ("robot_position", "virtual_robot", "robot_force", "local_active"),
        "/operator": (
            "device_position",
            "device_velocity",
            "hand_force",
            "display_force",
            "local_contact_force",
        ),
    }
    return RunResult(
        name, config_dict, seed, record.time, series, units, metrics, _figures(record, what), topics
    )


def catching_result(
    name: str, config_dict: dict[str, Any], seed: int, config: CatchingConfig, trials: list[list[TrialRecord]]
) -> RunResult:
    """The catching run's result: Table I's counts, the RMSEs, the first trial's series."""
    from lagless.systems.space.catching import attempt_outcome, contact_line
    from lagless.systems.space.world import robot_home

    home = robot_home(config.world)
    contact_y = contact_line(config, home)
    attempts = [r for trial in trials for r in trial]
    last = [attempt_outcome(t[-1]) for t in trials]
    outcomes = ["catch" if o == "catch" else "miss" for o in last]  # all attempts hits: a miss
    hits = sum(1 for r in attempts if attempt_outcome(r) == "hit")
    rmse = pooled_prediction_rmse(attempts, config, config.setup(), contact_y)
    metrics: dict[str, MetricValue] = {
        "catches": outcomes.count("catch"),
        "misses": outcomes.count("miss"),
        "hits": hits,
        "attempts": len(attempts),
        "trial_outcomes": ",".join(outcomes),
        "prediction_rmse_m": rmse[config.estimator],
        **{f"prediction_rmse_m_{e}": rmse[e] for e in ESTIMATORS},
        "local_model_error_m": local_model_error(attempts, config.delay),
        "model_active_share": model_share(attempts),
        **standard_metrics(attempts, config.link.energy_tolerance),
    }
    what = f"trial 1 ({outcomes[0]}), {config.mode} display, {config.delay:g} s"
    return trial_result(name, config_dict, seed, trials[0][-1], metrics, what, config.delay)


class _Predicting(Protocol):
    """What the RMSE needs of a scenario's config."""

    @property
    def delay(self) -> float: ...
    @property
    def settle(self) -> float: ...
    @property
    def estimator(self) -> str: ...
    @property
    def world(self) -> PodWorldParams: ...


def pooled_prediction_rmse(
    records: list[TrialRecord], config: _Predicting, setup: TrialSetup, contact_y: float
) -> dict[str, dict[str, float] | None]:
    """``prediction_rmse_m`` (x, y) of each estimator, pooled over ``records`` (see the module
    docstring): the on-line one as recorded, the others replayed on the same poses."""
    pod = pod_params(config.world)
    rmse: dict[str, dict[str, float] | None] = {}
    for estimator in ESTIMATORS:
        errors = []
        for r in records:
            if estimator == config.estimator:
                position, target = r.series["pod_predicted"], r.series["prediction_time"]
            else:
                trace = replay_predictions(
                    r.arrivals, make_estimator(estimator, setup), pod, config.delay, float(r.time[-1]) + TICK
                )
                position, target = _on_grid(trace.sample_time, trace.position, trace.target_time, r.time)
            errors.append(prediction_errors(r, position, target, config.delay, config.settle, contact_y))
        rmse[estimator] = _rmse(errors)
    return rmse


def _on_grid(
    sample_time: np.ndarray, position: np.ndarray, target: np.ndarray, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A replayed trace picked at the recorded samples' times (both on the 2 ms grid)."""
    index = np.clip(np.round(times / CONTROL_STEP).astype(int), 0, len(sample_time) - 1)
    return position[index], target[index]
