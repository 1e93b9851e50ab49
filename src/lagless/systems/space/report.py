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
from lagless.results import FigureSpec, MetricValue, Panel, RunResult, XYFigure, narrowed
from lagless.systems.space.propagation import CONTROL_STEP
from lagless.systems.space.setup import ESTIMATORS, TrialSetup, make_estimator, pod_params
from lagless.systems.space.trial import UNITS, TrialRecord, replay_predictions

if TYPE_CHECKING:
    from lagless.systems.space.catching import CatchingConfig

__all__ = [
    "aligned_prediction",
    "catching_result",
    "converged_errors",
    "free_flight_end",
    "local_model_error",
    "model_share",
    "operator_metrics",
    "pooled_prediction_rmse",
    "prediction_errors",
    "rmse_xy",
    "standard_metrics",
    "trial_result",
]


def free_flight_end(
    time: np.ndarray, pod_true: np.ndarray, first_contact: float | None, contact_y: float
) -> float:
    """When the free flight ends [s]: the first contact (its time, or None without one),
    else the pod reaching the contact line ``contact_y`` [m] (else the end of the samples)."""
    if first_contact is not None:
        return first_contact
    past = np.flatnonzero(pod_true[:, 1] <= contact_y)
    return float(time[past[0]]) if past.size else float(time[-1])


def converged_errors(
    time: np.ndarray,
    pod_true: np.ndarray,
    position: np.ndarray,
    target: np.ndarray,
    start: float,
    end: float,
) -> np.ndarray:
    """The errors (n, 2) [m] of the predictions ``position`` (N, 2) [m] for the times
    ``target`` (N,) [s] that lie in [start, end] [s], against the true pod at those times."""
    keep = np.isfinite(target) & (target >= start) & (target <= end)
    if not keep.any():
        return np.zeros((0, 2))
    true_x = np.interp(target[keep], time, pod_true[:, 0])
    true_y = np.interp(target[keep], time, pod_true[:, 1])
    errors: np.ndarray = position[keep] - np.column_stack((true_x, true_y))
    return errors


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
    time, truth = record.time, record.series["pod_true"]
    first = record.impacts[0].time if record.impacts else None
    end = min(free_flight_end(time, truth, first, contact_y), float(time[-1]))
    return converged_errors(time, truth, position, target, record.launch.time + delay + settle, end)


def rmse_xy(errors: list[np.ndarray]) -> dict[str, float] | None:
    e = np.concatenate(errors) if errors else np.zeros((0, 2))
    if not e.size:
        return None
    return {"x": float(np.sqrt(np.mean(e[:, 0] ** 2))), "y": float(np.sqrt(np.mean(e[:, 1] ** 2)))}


def local_model_error(
    trials: list[tuple[np.ndarray, dict[str, np.ndarray]]], delay: float
) -> dict[str, float] | None:
    """Mean absolute error (x, y) [m] of the local model's pod (see the module docstring),
    over ``trials``: each its sample times [s] and series."""
    errors = []
    for time, series in trials:
        active = series["local_active"] > 0.5
        if not active.any():
            continue
        when = time[active] + delay / 2
        inside = when <= time[-1]
        truth = series["pod_true"]
        shown = series["pod_shown"][active][inside]
        when = when[inside]
        if not when.size:  # in use only in the last forward delay: nothing to compare yet
            continue
        true = np.column_stack((np.interp(when, time, truth[:, 0]), np.interp(when, time, truth[:, 1])))
        errors.append(shown - true)
    if not errors:
        return None
    e = np.abs(np.concatenate(errors))
    return {"x": float(e[:, 0].mean()), "y": float(e[:, 1].mean())}


def aligned_prediction(time: np.ndarray, series: dict[str, np.ndarray]) -> np.ndarray:
    """The prediction (N, 2) [m] drawn at the time it is for (Fig. 5's shift), NaN where
    none is for that time."""
    target = series["prediction_time"]
    position = series["pod_predicted"]
    ok = np.isfinite(target)
    out = np.full((len(time), 2), math.nan)
    if ok.sum() < 2:
        return out
    order = np.argsort(target[ok], kind="stable")
    xp = target[ok][order]
    inside = (time >= xp[0]) & (time <= xp[-1])
    for k in range(2):
        out[inside, k] = np.interp(time[inside], xp, position[ok][order][:, k])
    return out


def operator_metrics(trials: list[dict[str, np.ndarray]], tolerance: float) -> dict[str, MetricValue]:
    """Stability at the operator's port over the trials' series: ``stable`` (no value
    infinite, no displayed force NaN, and no trial's port generating more than ``tolerance``
    [J]), the most energy generated [J] and the largest displayed force [N]."""
    finite = all(all(np.isfinite(v[~np.isnan(v)]).all() for v in s.values()) for s in trials)
    forces = [np.linalg.norm(s["display_force"], axis=1) for s in trials]
    generated = max(
        energy_generated(port_energy(s["hand_force"], s["device_velocity"], CONTROL_STEP)) for s in trials
    )
    return {
        "stable": bool(finite and generated <= tolerance and all(np.isfinite(f).all() for f in forces)),
        "energy_generated_J": generated,
        "max_operator_force_N": float(max(f.max(initial=0.0) for f in forces)),
    }


def standard_metrics(records: list[TrialRecord], tolerance: float) -> dict[str, MetricValue]:
    """The standard metrics over every attempt (rates over the total simulated time)."""
    sim = sum(r.timing.sim_time_s for r in records)
    wall = sum(r.timing.wall_time_s for r in records)
    out = operator_metrics([r.series for r in records], tolerance)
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


def model_share(series: list[dict[str, np.ndarray]]) -> dict[str, float]:
    """The share of samples with a prediction in which each model was in use, over the
    trials' ``series``."""
    known = np.concatenate([np.isfinite(s["prediction_time"]) for s in series])
    local = np.concatenate([s["local_active"] > 0.5 for s in series])
    n = max(int(known.sum()), 1)
    return {"propagated": float((known & ~local).sum() / n), "local": float((known & local).sum() / n)}


_POD_TRUE = "pod, true (robot site)"
_SHOWN = "pod as shown to the operator"
_ROBOT = "remote robot (gripper)"


def _figures(what: str) -> tuple[FigureSpec | XYFigure, ...]:
    later = f"{_SHOWN}, one forward delay later"
    pods = (_POD_TRUE, later, "pod, delayed measurement", _ROBOT)
    robots = ("haptic device handle (device frame)", "virtual robot (operator's side)", _ROBOT)
    return (
        FigureSpec(
            "prediction",
            f"Remote and shown pod (shown: one forward delay later), {what}",
            (
                Panel(
                    ("pod_true[0]", "pod_shown_aligned[0]", "pod_delayed[0]", "robot_position[0]"),
                    "x, world frame [m]",
                    pods,
                ),
                Panel(
                    ("pod_true[1]", "pod_shown_aligned[1]", "pod_delayed[1]", "robot_position[1]"),
                    "y, world frame [m]",
                    pods,
                ),
                Panel(("local_active",), "local model in use (1 = yes)", ("local contact model in use",)),
            ),
        ),
        FigureSpec(
            "robot",
            f"Device, virtual and remote robot (Fig. 7), {what}",
            (
                Panel(
                    ("device_position[0]", "virtual_robot[0]", "robot_position[0]"), "x position [m]", robots
                ),
                Panel(
                    ("device_position[1]", "virtual_robot[1]", "robot_position[1]"), "y position [m]", robots
                ),
                Panel(
                    ("display_force[0]", "display_force[1]", "local_contact_force[1]"),
                    "force [N]",
                    (
                        "on the handle, x",
                        "on the handle, y",
                        "local contact model on the virtual robot, y",
                    ),
                ),
            ),
        ),
        XYFigure(
            "paths",
            f"Pod and gripper paths on the test-bed, seen from above, {what}",
            (
                (_POD_TRUE, "pod_true[0]", "pod_true[1]"),
                (_SHOWN, "pod_shown[0]", "pod_shown[1]"),
                (_ROBOT, "robot_position[0]", "robot_position[1]"),
            ),
            "x, world frame [m]",
            "y, world frame [m]",
        ),
    )


def _later(values: np.ndarray, shift: float) -> np.ndarray:
    """``values`` (sampled every 2 ms) drawn ``shift`` [s] later, NaN before (all of them when
    the run is shorter than the shift)."""
    k = min(round(shift / CONTROL_STEP), len(values))
    out = np.full_like(values, math.nan)
    out[k:] = values[: len(values) - k]
    return out


def trial_result(
    name: str,
    config_dict: dict[str, Any],
    seed: int,
    time: np.ndarray,
    recorded: dict[str, np.ndarray],
    metrics: dict[str, MetricValue],
    what: str,
    delay: float,
) -> RunResult:
    """A :class:`RunResult` with a trial's series (sampled at ``time`` [s]; both halves', or
    one half's: units, figures and topics are narrowed to the series present), its figures
    and the given metrics.

    Besides the trial's series, where its halves' are there: ``pod_aligned``, the propagated
    prediction drawn at the time it is for (Fig. 5's shift), and ``pod_shown_aligned``, the
    shown pod (propagated or local) drawn one forward delay (``delay / 2``) later, when the
    command of its time lands."""
    series = dict(recorded)
    if "pod_predicted" in series:
        series["pod_aligned"] = aligned_prediction(time, recorded)
        series["pod_shown_aligned"] = _later(recorded["pod_shown"], delay / 2)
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
    units, figures, topics = narrowed(series, units, _figures(what), topics)
    return RunResult(name, config_dict, seed, time, series, units, metrics, figures, topics)


def catching_result(
    name: str, config_dict: dict[str, Any], seed: int, config: CatchingConfig, trials: list[list[TrialRecord]]
) -> RunResult:
    """The catching run's result: Table I's counts, the RMSEs, the first trial's series."""
    from lagless.systems.space.cad import robot_home
    from lagless.systems.space.catching import attempt_outcome, contact_line

    home = robot_home()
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
        "local_model_error_m": local_model_error([(r.time, r.series) for r in attempts], config.delay),
        "model_active_share": model_share([r.series for r in attempts]),
        **standard_metrics(attempts, config.link.energy_tolerance),
    }
    what = f"trial 1 ({outcomes[0]}), {config.mode} display, {config.delay:g} s"
    first = trials[0][-1]
    return trial_result(name, config_dict, seed, first.time, first.series, metrics, what, config.delay)


class _Predicting(Protocol):
    """What the RMSE needs of a scenario's config."""

    @property
    def delay(self) -> float: ...
    @property
    def settle(self) -> float: ...
    @property
    def estimator(self) -> str: ...


def pooled_prediction_rmse(
    records: list[TrialRecord], config: _Predicting, setup: TrialSetup, contact_y: float
) -> dict[str, dict[str, float] | None]:
    """``prediction_rmse_m`` (x, y) of each estimator, pooled over ``records`` (see the module
    docstring): the on-line one as recorded, the others replayed on the same poses, with the
    pod model the operator's side has (the declared one)."""
    pod = pod_params(setup.declared)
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
        rmse[estimator] = rmse_xy(errors)
    return rmse


def _on_grid(
    sample_time: np.ndarray, position: np.ndarray, target: np.ndarray, times: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A replayed trace picked at the recorded samples' times (both on the 2 ms grid; NaN
    where the trace has no sample)."""
    if not len(sample_time):
        return np.full((len(times), 2), math.nan), np.full(len(times), math.nan)
    index = np.clip(np.round(times / CONTROL_STEP).astype(int), 0, len(sample_time) - 1)
    return position[index], target[index]
