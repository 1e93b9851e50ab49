"""The vision-augmented paper's claims checked against its runs' metrics: pure functions of
the numbers.

:func:`willaert_claims` checks the six qualitative claims of Willaert et al., Sec. VI (Figs.
3 and 4) against the metrics of a ``willaert_estimator`` and a ``willaert_bilateral`` run;
:func:`felt_before_contact` measures, from the bilateral run's series, what the sixth claim
needs and the scenario's metrics do not hold. :mod:`.reproduce` runs the scenarios and
writes the summary.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from lagless.report.claims import Claim, metric_text
from lagless.results import jsonable
from lagless.systems.planar.report import SOURCE_CODES

__all__ = ["FELT_LEAD_KEY", "FELT_VISION_KEY", "felt_before_contact", "willaert_claims"]


FELT_LEAD_KEY = "felt_before_contact_s"
"""Key, in the bilateral metrics handed to :func:`willaert_claims`, of the longest time the
operator felt the model before the slave touched the surface [s] (see :func:`felt_before_contact`)."""


FELT_VISION_KEY = "felt_before_contact_p_vision_share"
"""Key of the share of that stretch in which the camera supplied the plane's location p."""


_ANGLE_LIMIT_DEG = 10.0  # "agrees with the truth" / "reflects the curvature": RMS error below this [°]


def _number(metrics: Mapping[str, Any], key: str) -> float | None:
    value = metrics.get(key)
    if value is None or isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if np.isfinite(value) else None


def _deg(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3g}°"


def _is_subsequence(wanted: Sequence[str], sequence: Sequence[str]) -> bool:
    remaining = iter(sequence)
    return all(name in remaining for name in wanted)


def willaert_claims(
    estimator_metrics: Mapping[str, Any], bilateral_metrics: Mapping[str, Any]
) -> list[Claim]:
    """The claims of the paper's Sec. VI (Figs. 3 and 4) checked against two runs' metrics.

    estimator_metrics: the metrics of a ``willaert_estimator`` run
    bilateral_metrics: the metrics of a ``willaert_bilateral`` run; the sixth claim is
        measured only where they also hold :data:`FELT_LEAD_KEY` and :data:`FELT_VISION_KEY`
        (the scenario does not compute them; :func:`reproduce_willaert` adds them)

    A claim whose metrics are missing or undefined (a source never reliable, no contact)
    is returned with ``holds`` None.
    """
    e, b = estimator_metrics, bilateral_metrics
    claims: list[Claim] = []

    force, vision, trajectory = (
        _number(e, f"angle_rms_error_deg_{s}") for s in ("force", "vision", "trajectory")
    )
    errors = f"RMS angle error: force {_deg(force)}, vision {_deg(vision)}, trajectory {_deg(trajectory)}"
    largest: bool | None = None
    if force is not None and vision is not None and trajectory is not None:
        largest = force > max(vision, trajectory)
    claims.append(
        Claim(
            "Fig. 3",
            "Friction biases the normal taken from the contact force: of the three sources it errs the most",
            errors,
            largest,
        )
    )

    agree: bool | None = None
    apart = ""
    if vision is not None and trajectory is not None:
        agree = vision < _ANGLE_LIMIT_DEG and trajectory < _ANGLE_LIMIT_DEG
        apart = f"; {abs(vision - trajectory):.3g}° apart"
    claims.append(
        Claim(
            "Fig. 3",
            f"The camera and trajectory normals agree with each other and with the truth "
            f"(both below {_ANGLE_LIMIT_DEG:g}° RMS)",
            f"RMS angle error: vision {_deg(vision)}, trajectory {_deg(trajectory)}{apart}",
            agree,
        )
    )

    share = _number(e, "reliable_share_vision")
    contact = _number(e, "contact_time_s")
    no_contact = contact is not None and contact <= 0.0
    claims.append(
        Claim(
            "Fig. 3",
            "Where the surface turns parallel to the camera axis the camera gives no reliable normal "
            "(reliable for part, not all, of the contact)",
            "no contact"
            if no_contact or share is None
            else f"camera reliable for {share:.1%} of the contact time "
            "(where it failed is not checked; see Fig. 3)",
            None if no_contact or share is None else bool(0.0 < share < 1.0),
        )
    )

    untouched = "the slave never touched the surface"
    bilateral_contact = _number(b, "contact_time_s")
    touched = bilateral_contact is None or bilateral_contact > 0.0
    sequence = b.get("n_source_sequence")
    names = sequence.split(">") if isinstance(sequence, str) and sequence else []
    in_order: bool | None = None
    if touched and isinstance(sequence, str):
        in_order = _is_subsequence(("force", "vision", "trajectory"), names)
    claims.append(
        Claim(
            "Fig. 4",
            "The source of the normal n moves from force to vision to trajectory",
            untouched
            if not touched
            else (
                f"sources of n in contact: `{sequence}`" if names else "no source of n recorded in contact"
            ),
            in_order,
        )
    )

    stable = jsonable(b.get("stable"))
    normal = _number(b, "normal_rms_error_deg")
    forward, backward = _number(b, "mean_latency_forward_s"), _number(b, "mean_latency_backward_s")
    round_trip = None if forward is None or backward is None else forward + backward
    energy, penetration = _number(b, "energy_generated_J"), _number(b, "max_model_penetration_m")
    parts = [
        "round trip " + ("n/a" if round_trip is None else f"{round_trip:.3g} s"),
        f"stable {metric_text(stable)}"
        + ("" if energy is None else f" (operator port generated {energy:.3g} J)"),
        f"normal RMS error {_deg(normal)}",
    ]
    if penetration is not None:
        parts.append(f"max model penetration {penetration * 1000:.3g} mm")
    loop: bool | None = None
    if isinstance(stable, bool) and normal is not None:
        loop = stable and normal < _ANGLE_LIMIT_DEG
    claims.append(
        Claim(
            "Fig. 4",
            "The model-mediated loop stays stable and renders the curvature (normal below "
            f"{_ANGLE_LIMIT_DEG:g}° RMS); the paper states no delay: the round trip is the run's "
            "(`willaert_bilateral` defaults to 1 s, lagless's choice)",
            "; ".join(parts),
            loop,
        )
    )

    lead, vision_share = _number(b, FELT_LEAD_KEY), _number(b, FELT_VISION_KEY)
    if lead is None or vision_share is None:
        measured, felt = "not measured", None
    elif not touched:
        measured, felt = untouched, None
    elif lead <= 0.0:
        measured, felt = "the operator never felt the model before the slave touched the surface", False
    else:
        measured = (
            f"the operator felt the model {lead:.3g} s before the slave touched the surface; "
            f"the camera placed the plane for {vision_share:.0%} of that time"
        )
        felt = vision_share >= 0.5
    claims.append(
        Claim(
            "Fig. 4",
            "With the camera placing the plane in free space, the operator feels the surface "
            "before the slave touches it",
            measured,
            felt,
        )
    )
    return claims


def felt_before_contact(
    time: np.ndarray, series: Mapping[str, np.ndarray], backward_delay_s: float, threshold_N: float = 1.0
) -> tuple[float, float]:
    """How long the operator felt the model before the slave touched the surface, from a
    ``willaert_bilateral`` run's series.

    For each onset of the slave's contact (``estimator_contact``), the stretch just before
    it in which the operator was displayed more than ``threshold_N`` [N] while the slave
    was still in free space; returns the longest such stretch [s] and the share of it in
    which the camera supplied the plane's location ``p`` (looked up ``backward_delay_s``
    [s] earlier, when the model the operator felt left the remote side). (0, 0) if none.
    """
    contact = np.asarray(series["estimator_contact"]) > 0.5
    display = np.linalg.norm(np.asarray(series["display_force"]), axis=1)
    felt_free = (display > threshold_N) & ~contact
    p_vision = np.asarray(series["p_source"]).astype(int) == SOURCE_CODES["vision"]
    step = float(time[1] - time[0]) if len(time) > 1 else 1.0
    lag = round(backward_delay_s / step)
    best, best_share = 0.0, 0.0
    for k in np.flatnonzero(contact[1:] & ~contact[:-1]) + 1:
        j = int(k)
        while j > 0 and felt_free[j - 1]:
            j -= 1
        lead = float(time[k] - time[j])
        if lead > best:
            window = p_vision[max(j - lag, 0) : max(int(k) - lag, 0)]
            best, best_share = lead, float(window.mean()) if len(window) else 0.0
    return best, best_share
