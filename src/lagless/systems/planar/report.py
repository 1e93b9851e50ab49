"""Metrics and figures of the ``willaert_*`` scenarios, from their recorded series.

Angles are those of the normal against the world x axis [°] (the paper's convention); a
source's angle is recorded only while that source is reliable (NaN otherwise). "In
contact" means the remote estimator's contact test, ``|F_e| > F_thres``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lagless.clock import TICK
from lagless.config import as_dict
from lagless.metrics import energy_generated, port_energy, rms
from lagless.results import FigureSpec, MetricValue, Panel, RunResult, XYFigure, narrowed
from lagless.systems.planar.script import SurfaceLayout

__all__ = [
    "SOURCE_CODES",
    "planar_joint_metrics",
    "planar_local_metrics",
    "planar_remote_metrics",
    "willaert_result",
]

SOURCE_CODES = {"none": 0, "force": 1, "history": 2, "vision": 3, "trajectory": 4, "position": 5}
"""The number each information source is recorded as in the ``n_source``/``p_source`` series."""
_NAMES = {code: name for name, code in SOURCE_CODES.items()}
_MIN_RUN_S = 0.05  # a source must supply n this long to count in the sequence [s]


def _wrap(degrees: np.ndarray) -> np.ndarray:
    """Angles folded into [-180, 180) [°]."""
    return (np.asarray(degrees, dtype=np.float64) + 180.0) % 360.0 - 180.0


def _angle_error_rms(estimate: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> float | None:
    """RMS of the angle error [°] where ``mask`` holds and the estimate exists; None if never."""
    use = mask & np.isfinite(estimate)
    if not use.any():
        return None
    return float(np.sqrt(np.mean(_wrap(estimate[use] - truth[use]) ** 2)))


def source_sequence(codes: np.ndarray, mask: np.ndarray) -> str:
    """The order in which sources supplied n while ``mask`` held, e.g. ``force>vision``;
    runs shorter than 50 ms are left out (except force, which by design supplies n for a
    single step before the history takes over), repeats merged."""
    names: list[str] = []
    k = 0
    samples = codes[mask].astype(int)
    minimum = round(_MIN_RUN_S / TICK)
    while k < len(samples):
        end = k
        while end < len(samples) and samples[end] == samples[k]:
            end += 1
        name = _NAMES[int(samples[k])]
        # Force only ever re-initialises n for a step (history takes over), so it counts at once.
        long_enough = end - k >= minimum or name == "force"
        if long_enough and name != "none" and (not names or names[-1] != name):
            names.append(name)
        k = end
    return ">".join(names)


def _orientation(force: np.ndarray, threshold: float = 1.0) -> np.ndarray:
    """The angle of each force [°], NaN where it is below ``threshold`` [N]."""
    magnitude = np.linalg.norm(force, axis=1)
    return np.where(magnitude > threshold, np.degrees(np.arctan2(force[:, 1], force[:, 0])), np.nan)


def planar_local_metrics(config: Any, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    """The operator's port and the model: energy, stability (every series finite but the
    angles and the model point, which may be NaN, and no more energy generated than the
    config's tolerance), the largest displayed force and the deepest model penetration.
    Adds the series ``operator_energy`` [J] and ``operator_force_deg`` [°]."""
    s = series
    energy = port_energy(s["hand_force"], s["operator_velocity"], TICK)
    s["operator_energy"] = energy
    s["operator_force_deg"] = _orientation(s["display_force"][:, :2])
    generated = energy_generated(energy)
    finite = all(np.isfinite(v).all() for k, v in s.items() if not k.endswith("_deg") and k != "model_point")
    return {
        "stable": bool(finite and generated <= config.energy_tolerance),
        "energy_generated_J": generated,
        "max_model_penetration_m": float(np.max(s["model_depth"], initial=0.0)),
        "max_operator_force_N": float(np.max(np.linalg.norm(s["display_force"], axis=1), initial=0.0)),
    }


def planar_remote_metrics(config: Any, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    """The plane estimation in contact: the model's and each source's normal error, each
    source's share, the sequence of sources, the contact force and time. Adds the series
    ``environment_force_deg`` [°]."""
    s = series
    s["environment_force_deg"] = _orientation(s["contact_force"])
    contact = s["estimator_contact"] > 0.5
    codes = s["n_source"].astype(int)
    contact_time = int(np.count_nonzero(contact))
    share = {
        source: (float(np.count_nonzero(contact & (codes == code))) / contact_time if contact_time else 0.0)
        for source, code in SOURCE_CODES.items()
        if source != "position"
    }
    metrics: dict[str, MetricValue] = {
        "normal_rms_error_deg": _angle_error_rms(s["model_normal_deg"], s["true_normal_deg"], contact),
        "source_share": share,
        "n_source_sequence": source_sequence(codes, contact),
        "max_contact_force_N": float(np.max(np.linalg.norm(s["contact_force"], axis=1), initial=0.0)),
        "contact_time_s": contact_time * TICK,
    }
    for source in ("force", "vision", "trajectory"):
        angles = s[f"n_{source}_deg"]
        metrics[f"angle_rms_error_deg_{source}"] = _angle_error_rms(angles, s["true_normal_deg"], contact)
        reliable = np.count_nonzero(contact & np.isfinite(angles))
        metrics[f"reliable_share_{source}"] = reliable / contact_time if contact_time else 0.0
    return metrics


def planar_joint_metrics(config: Any, series: dict[str, np.ndarray]) -> dict[str, MetricValue]:
    """Tracking: the slave's tip against where the operator's device was one forward delay
    ago [m] (both halves' series, on one time base)."""
    s = series
    n = len(s["tip_position"])
    lag = min(round(config.delay / 2 / TICK), n)
    tracking = s["tip_position"][lag:] - s["operator_position"][: n - lag, :2]
    return {"tracking_rms_error_m": rms(tracking)}


def willaert_result(
    name: str,
    bilateral: bool,
    config: Any,
    seed: int,
    t: np.ndarray,
    series: dict[str, np.ndarray],
    metrics: dict[str, MetricValue],
) -> RunResult:
    """The :class:`RunResult` of one run of ``name`` for the series recorded (both halves',
    or one half's: the units, figures and MCAP topics are narrowed to the series present)."""
    s = series
    arc = np.radians(np.linspace(-70.0, 70.0, 141))
    surface = SurfaceLayout.declared(config.surface).arc(arc)
    trajectory = XYFigure(
        "trajectory",
        "Operator and slave over the curved surface, seen from above (task frame)",
        (
            ("handle (operator's device)", "operator_position[0]", "operator_position[1]"),
            ("slave tip (true)", "tip_position[0]", "tip_position[1]"),
            ("slave tip (from the encoders)", "tip_measured[0]", "tip_measured[1]"),
        ),
        "x, from the tip's start [m]",
        "y, from the tip's start [m]",
        static=(("curved surface", tuple(surface[:, 0].tolist()), tuple(surface[:, 1].tolist())),),
    )
    truth = "true surface normal at the tip"
    normal = FigureSpec(
        "normal",
        "Normal angle against the x axis: sources (where reliable) and truth",
        (
            Panel(
                ("true_normal_deg", "n_force_deg", "n_vision_deg", "n_trajectory_deg"),
                "normal angle [°]",
                (truth, "from the contact force", "from stereo vision", "from the tip's trajectory"),
            ),
            Panel(
                ("true_normal_deg", "model_normal_deg"),
                "model normal angle [°]",
                (truth, "plane model's normal (the estimator's choice)"),
            ),
        ),
    )
    sources = FigureSpec(
        "sources",
        "Information source of n and p (0 none, 1 force, 2 history, 3 vision, 4 trajectory, 5 position)",
        (
            Panel(("n_source",), "source of n (code)", ("source of the normal n",)),
            Panel(("p_source",), "source of p (code)", ("source of the point p",)),
            Panel(
                ("estimator_contact",),
                "in contact (1 = yes)",
                ("estimator's contact test (force above its threshold)",),
            ),
        ),
    )
    forces = FigureSpec(
        "force_orientation",
        "Orientation of the interaction forces (above 1 N)",
        (
            Panel(
                ("operator_force_deg", "environment_force_deg"),
                "force angle against the x axis [°]",
                ("displayed on the operator's hand", "surface on the slave tip"),
            ),
        ),
    )
    figures = (trajectory, normal, sources, forces) if bilateral else (trajectory, normal)
    units = {k: ("°" if k.endswith("_deg") else "-") for k in s}
    units.update(
        {
            "operator_position": "m",
            "operator_velocity": "m/s",
            "hand_force": "N",
            "display_force": "N",
            "tip_position": "m",
            "tip_measured": "m",
            "contact_force": "N",
            "measured_force": "N",
            "model_depth": "m",
            "model_point": "m",
            "operator_energy": "J",
        }
    )
    topics = {
        "/operator": (
            "operator_position",
            "operator_velocity",
            "hand_force",
            "display_force",
            "operator_energy",
            "operator_force_deg",
            "model_depth",
        ),
        "/robot": (
            "tip_position",
            "tip_measured",
            "contact_force",
            "measured_force",
            "environment_force_deg",
        ),
        "/estimator": (
            "true_normal_deg",
            "model_normal_deg",
            "model_point",
            "n_force_deg",
            "n_vision_deg",
            "n_trajectory_deg",
            "n_source",
            "p_source",
            "estimator_contact",
        ),
    }
    units, kept, topics = narrowed(s, units, figures, topics)
    return RunResult(name, as_dict(config), seed, t, s, units, metrics, kept, topics)
