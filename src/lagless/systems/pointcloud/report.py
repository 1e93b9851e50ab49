"""Metrics and figures of ``xu_exploration`` (Figs. 12-14, Tables II-IV of the point-cloud
MMT paper), computed from the recorded series after the run."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from lagless.clock import TICK
from lagless.config import as_dict
from lagless.metrics import operator_port_metrics, rms
from lagless.results import FigureSpec, MetricValue, Panel, RunResult, XYFigure, narrowed
from lagless.systems.pointcloud.plan import POINT_A, POINT_B
from lagless.systems.pointcloud.world import OBJECTS, book_edge, surface_height

if TYPE_CHECKING:
    from lagless.systems.pointcloud.exploration import XuConfig

__all__ = ["stable_model_mask", "xu_joint_metrics", "xu_local_metrics", "xu_remote_metrics", "xu_result"]

Series = dict[str, np.ndarray]

_SETTLE_S = 0.3  # estimates count for Table II this long after the tool reaches an object [s]
_JND = 0.10  # force JND of the transparency measure [-]
_MIN_FORCE = 0.3  # contact samples for the force comparison: remote force above f_thres [N]
_SETTLED_S = 0.5  # a model counts as stable after this long with no update due [s]


def _object_masks(series: dict[str, np.ndarray], contact: np.ndarray, margin: float) -> dict[str, np.ndarray]:
    """Samples with the tool in contact on each object (ground truth), at least ``margin``
    [m] from the boundary (there the tool touches both) and after settling on it."""
    x = series["tool_position"][:, 0]
    edge = book_edge()
    on = {"book": contact & (x <= edge - margin), "plank": contact & (x > edge + margin)}
    settle = round(_SETTLE_S / TICK)
    out = {}
    for name, mask in on.items():
        started = np.convolve(mask.astype(float), np.ones(settle), mode="full")[: len(mask)] >= settle
        out[name] = mask & started
    return out


def _stats(values: dict[str, np.ndarray], truths: dict[str, float]) -> dict[str, float]:
    """Per object: ``<object>_mean``, ``_std`` (left out without samples), ``_true`` and
    ``_samples``."""
    out: dict[str, float] = {}
    for name, v in values.items():
        if v.size:
            out[f"{name}_mean"] = float(v.mean())
            out[f"{name}_std"] = float(v.std())
        out[f"{name}_true"] = truths[name]
        out[f"{name}_samples"] = float(v.size)
    return out


THINNED = 100
"""Ticks between the samples of the thinned significance tests (0.1 s): the estimates are
correlated from tick to tick, so the tests over every tick overstate the evidence."""


def difference_tests(values: dict[str, np.ndarray]) -> dict[str, float]:
    """Whether the book's and the plank's estimates differ (Sec. V-B: t-test and rank-sum,
    p < 0.01 for both k and µ): Welch's t-test and the Wilcoxon rank-sum test of the book's
    samples against the plank's, the p-value of each over every tick (``t_test_p``,
    ``rank_sum_p``, as the paper's samples) and over samples 0.1 s apart (``_thinned``);
    left out where an object has fewer than two samples, or neither varies (no test is
    defined)."""
    from scipy import stats

    out: dict[str, float] = {}
    for suffix, step in (("", 1), ("_thinned", THINNED)):
        book, plank = values["book"][::step], values["plank"][::step]
        spread = book.size >= 2 and plank.size >= 2 and bool(np.ptp(book) > 0 or np.ptp(plank) > 0)
        if spread:
            out[f"t_test_p{suffix}"] = float(stats.ttest_ind(book, plank, equal_var=False).pvalue)
            out[f"rank_sum_p{suffix}"] = float(stats.ranksums(book, plank).pvalue)
    return out


def stable_model_mask(
    contact: np.ndarray,
    rendered: tuple[np.ndarray, np.ndarray],
    estimated: tuple[np.ndarray, np.ndarray],
    valid: tuple[np.ndarray, np.ndarray],
    jnd: tuple[float, float],
    hold: float,
) -> np.ndarray:
    """Samples on which the system has a stable model of the object touched (Sec. V-C
    compared the forces "after the system estimates a stable environment model"): in
    contact, after the rendered k or µ first changed in this contact (an estimate of this
    object arrived: not the initial k0 and µ0), and with the remote side's valid estimates
    within their JND (eq. (9)) of the rendered values throughout the last ``hold`` [s] (no
    update due). rendered, estimated: (k, µ) series on the same time base; valid: the
    estimates' validity flags; jnd: (k, µ) relative JNDs."""
    (rk, rm), (ek, em), (kv, mv) = rendered, estimated, valid
    agree = (~kv | (np.abs(ek - rk) <= jnd[0] * rk)) & (~mv | (np.abs(em - rm) <= jnd[1] * rm))
    window = max(1, round(hold / TICK))
    held = np.convolve((~agree).astype(float), np.ones(window), mode="full")[: len(agree)] == 0
    changed = np.zeros(len(contact), dtype=bool)
    changed[1:] = (np.diff(rk) != 0.0) | (np.diff(rm) != 0.0)
    updated = np.zeros(len(contact), dtype=bool)
    seen = False
    for k in range(len(contact)):
        seen = bool(contact[k]) and (seen or bool(changed[k]))
        updated[k] = seen
    mask: np.ndarray = contact & updated & held
    return mask


def _delay_shift(values: np.ndarray, ticks: int) -> np.ndarray:
    """``values`` moved ``ticks`` later (the first samples repeat the first value; all of
    them when the run is shorter than the shift)."""
    if ticks <= 0 or not len(values):
        return values
    ticks = min(ticks, len(values))
    return np.concatenate((np.repeat(values[:1], ticks, axis=0), values[: len(values) - ticks]))


def xu_local_metrics(config: XuConfig, series: Series) -> dict[str, MetricValue]:
    """The operator's site: :func:`lagless.metrics.operator_port_metrics` (adds the series
    ``operator_energy`` [J]) and the rejected updates."""
    return {
        **operator_port_metrics(series, config.energy_tolerance),
        "rejected_updates": _last_count(series["rejected_updates"]),
    }


def _last_count(values: np.ndarray) -> int:
    return int(values.ravel()[-1]) if values.size else 0


def xu_remote_metrics(config: XuConfig, series: Series) -> dict[str, MetricValue]:
    """The robot site: the k and µ estimates per object (Table II) and whether they differ
    between the objects (:func:`difference_tests`), the backward packet
    rate in contact (Fig. 14; adds the series ``backward_packet_rate`` [1/s]) and the
    geometry stream's sizes."""
    true_force = np.linalg.norm(series["contact_force"], axis=1)
    contact = true_force > config.remote.f_thres
    slave_contact = series["slave_contact"].ravel() > 0.5
    masks = _object_masks(series, contact, config.scene.tool_radius)
    k = series["estimated_k"].ravel()
    mu = series["estimated_mu"].ravel()
    k_ok = series["k_valid"].ravel() > 0.5
    mu_ok = series["mu_valid"].ravel() > 0.5
    k_samples = {o: k[masks[o] & k_ok] for o in OBJECTS}
    mu_samples = {o: mu[masks[o] & mu_ok] for o in OBJECTS}
    stiffness = _stats(
        k_samples, {"book": config.scene.book_stiffness, "plank": config.scene.plank_stiffness}
    )
    friction = _stats(mu_samples, {"book": config.scene.book_friction, "plank": config.scene.plank_friction})
    # Backward packets while the slave is in contact (t1..t5 of Fig. 14).
    sent = series["backward_packets"].ravel()
    per_tick = np.diff(sent, prepend=sent[:1])
    contact_time = float(np.count_nonzero(slave_contact) * TICK)
    contact_rate = float(per_tick[slave_contact].sum() / contact_time) if contact_time > 0 else 0.0
    # packets in the second around each sample [1/s] (the window cut to the run's length)
    window = np.ones(min(1000, max(len(per_tick), 1)))
    series["backward_packet_rate"] = np.convolve(per_tick, window, mode="same")[: len(per_tick)]
    # Each geometry frame is one step of the bytes sent so far (at most one frame a tick).
    total = series["geometry_bytes"].ravel()
    sizes = np.diff(total, prepend=0.0)
    geometry = sizes[sizes > 0]
    free_time = float(np.count_nonzero(~slave_contact) * TICK)
    return {
        "stiffness_estimates": stiffness,
        "friction_estimates": friction,
        "stiffness_difference_tests": difference_tests(k_samples),
        "friction_difference_tests": difference_tests(mu_samples),
        "packet_rate_contact_hz": contact_rate,
        "packet_rate_contact_baseline_hz": 1.0 / TICK,
        "property_updates": _last_count(series["property_updates"]),
        "geometry_frames": int(geometry.size),
        "depth_bytes_per_frame": float(geometry.mean()) if geometry.size else 0.0,
        "depth_bytes_per_frame_max": float(geometry.max()) if geometry.size else 0.0,
        "depth_bytes_per_frame_min": float(geometry.min()) if geometry.size else 0.0,
        "geometry_bitrate_bps": float(geometry.sum() * 8 / free_time) if free_time > 0 else 0.0,
        "contact_time_s": contact_time,
        "max_contact_force_N": float(true_force.max(initial=0.0)),
        "frame_errors": _last_count(series["frame_errors"]),
    }


def xu_joint_metrics(config: XuConfig, series: Series) -> dict[str, MetricValue]:
    """Transparency (Fig. 12), from both halves' series on one time base: the local force
    against the remote force a forward delay later. Adds the series of the
    ``transparency`` figure: ``display_force_norm_shifted`` and ``measured_force_norm`` [N],
    and, on the compared samples (NaN elsewhere), ``forces_agree`` and ``stable_model``
    (1 or 0)."""
    forward = round(config.delay / 2 / TICK)
    slave_contact = series["slave_contact"].ravel() > 0.5
    local = _delay_shift(series["display_force"], forward)
    remote_force = series["measured_force"]
    magnitude = np.linalg.norm(remote_force, axis=1)
    compared = slave_contact & (magnitude > _MIN_FORCE)
    # Weber's law: what is perceived is the force's magnitude (a JND of 10 % of it)
    error = np.abs(np.linalg.norm(local, axis=1) - magnitude)
    agree = error < _JND * magnitude
    within = float(np.mean(agree[compared])) if compared.any() else None
    # The same on the samples with a stable model (stable_model_mask), the rendered values
    # moved a forward delay later, onto the remote samples' time
    rendered = (_delay_shift(series["rendered_k"], forward), _delay_shift(series["rendered_mu"], forward))
    estimated = (series["estimated_k"], series["estimated_mu"])
    valid = (series["k_valid"] > 0.5, series["mu_valid"] > 0.5)
    jnd = (config.remote.k_jnd, config.remote.mu_jnd)
    settled = compared & stable_model_mask(slave_contact, rendered, estimated, valid, jnd, _SETTLED_S)
    within_stable = float(np.mean(agree[settled])) if settled.any() else None
    # For the figure: the two magnitudes on the remote samples' time, and on the compared
    # samples whether they agree and whether the model is stable there (NaN elsewhere)
    series["display_force_norm_shifted"] = np.linalg.norm(local, axis=1)
    series["measured_force_norm"] = magnitude
    series["forces_agree"] = np.where(compared, agree.astype(float), np.nan)
    series["stable_model"] = np.where(compared, settled.astype(float), np.nan)
    return {
        "force_error_within_jnd_fraction": within,
        "force_error_within_jnd_fraction_stable_model": within_stable,
        "stable_model_share": float(settled.sum() / compared.sum()) if compared.any() else 0.0,
        "force_error_rms_N": rms((local - remote_force)[compared]) if compared.any() else 0.0,
    }


_UNITS = {
    "operator_position": "m",
    "operator_velocity": "m/s",
    "hand_force": "N",
    "display_force": "N",
    "hip": "m",
    "proxy": "m",
    "tool_position": "m",
    "measured_force": "N",
    "contact_force": "N",
    "rendered_k": "N/m",
    "rendered_mu": "-",
    "estimated_k": "N/m",
    "estimated_mu": "-",
    "k_valid": "-",
    "mu_valid": "-",
    "slave_contact": "-",
    "backward_packets": "-",
    "backward_packet_rate": "1/s",
    "protecting": "-",
    "proxy_state": "-",
    "operator_energy": "J",
    "property_updates": "-",
    "geometry_bytes": "B",
    "frame_errors": "-",
    "rejected_updates": "-",
    "display_force_norm_shifted": "N",
    "measured_force_norm": "N",
    "forces_agree": "-",
    "stable_model": "-",
}
_HIP = "haptic interaction point (handle, mapped to the world)"
_TOOL = "robot tool (true)"
_RENDERED = "rendered to the operator (local model)"
_MEASURED = "measured at the robot tool"
_FIGURES: tuple[FigureSpec | XYFigure, ...] = (
    FigureSpec(
        "positions",
        "Master (HIP) and slave position, world frame (Fig. 12 a-c)",
        (
            Panel(("hip[0]", "tool_position[0]"), "x, along the path [m]", (_HIP, _TOOL)),
            Panel(("hip[1]", "tool_position[1]"), "y, across the path [m]", (_HIP, _TOOL)),
            Panel(("hip[2]", "tool_position[2]"), "z, height above the table [m]", (_HIP, _TOOL)),
        ),
    ),
    FigureSpec(
        "forces",
        "Locally rendered and remotely measured force (Fig. 12 d-f)",
        (
            Panel(("display_force[0]", "measured_force[0]"), "force x [N]", (_RENDERED, _MEASURED)),
            Panel(("display_force[1]", "measured_force[1]"), "force y [N]", (_RENDERED, _MEASURED)),
            Panel(("display_force[2]", "measured_force[2]"), "force z [N]", (_RENDERED, _MEASURED)),
        ),
    ),
    FigureSpec(
        "transparency",
        "Force magnitudes a forward delay apart, and where they agree within 10 % (Sec. V-C)",
        (
            Panel(
                ("display_force_norm_shifted", "measured_force_norm"),
                "force magnitude |f| [N]",
                (f"{_RENDERED}, a forward delay later", _MEASURED),
            ),
            Panel(
                ("forces_agree", "stable_model"),
                "1 = yes (contact samples)",
                ("forces within 10 % (JND)", "stable model of the object"),
            ),
        ),
    ),
    FigureSpec(
        "properties",
        "Estimated and rendered stiffness and friction (Fig. 13)",
        (
            Panel(
                ("estimated_k", "rendered_k"),
                "stiffness k [N/m]",
                ("estimated at the robot site", "rendered to the operator"),
            ),
            Panel(
                ("estimated_mu", "rendered_mu"),
                "friction coefficient µ [-]",
                ("estimated at the robot site", "rendered to the operator"),
            ),
        ),
    ),
    FigureSpec(
        "packet_rate",
        "Backward packet rate, 1 s window (Fig. 14)",
        (
            Panel(
                ("backward_packet_rate",), "packet rate [1/s]", ("backward packets, robot site to operator",)
            ),
            Panel(("slave_contact",), "in contact (1 = yes)", ("slave in contact",)),
        ),
    ),
)
"""The figures over time; :func:`xu_result` adds the side view (its surface from the config)."""
_TOPICS = {
    "/operator": (
        "operator_position", "operator_velocity", "hand_force", "display_force", "hip", "proxy",
        "proxy_state", "operator_energy",
    ),
    "/robot": ("tool_position", "measured_force", "contact_force", "slave_contact", "protecting"),
    "/model": ("rendered_k", "rendered_mu", "estimated_k", "estimated_mu", "k_valid", "mu_valid"),
    "/transparency": ("display_force_norm_shifted", "measured_force_norm", "forces_agree", "stable_model"),
    "/counts": (
        "backward_packets", "backward_packet_rate", "property_updates", "geometry_bytes", "frame_errors",
        "rejected_updates",
    ),
}  # fmt: skip


def xu_result(
    config: XuConfig, seed: int, t: np.ndarray, series: Series, metrics: dict[str, MetricValue]
) -> RunResult:
    """The :class:`RunResult` of ``xu_exploration`` for the series recorded (both halves',
    or one half's: the units, figures and MCAP topics are narrowed to the series present).

    Its figures are :data:`_FIGURES` and a side view: the paths in the x-z plane, the one
    the exploration moves in (y stays 0: the plan's waypoints all lie at world y = 0,
    :mod:`~lagless.systems.pointcloud.plan`), over the height at which the tool's centre
    touches the book and the plank (their true top plus the tool's radius)."""
    scene = config.scene
    xs = np.array((POINT_A - 0.04, book_edge(), POINT_B + 0.04))
    touch = surface_height(xs, scene) + scene.tool_radius
    side = XYFigure(
        "side_view",
        "Master (HIP) and slave paths over the book and plank, seen from the side (heights stretched)",
        (
            (_HIP, "hip[0]", "hip[2]"),
            (_TOOL, "tool_position[0]", "tool_position[2]"),
        ),
        "x, along the path, world frame [m]",
        "z, height above the table [m]",
        static=(("where the tool's centre touches the surface", tuple(xs.tolist()), tuple(touch.tolist())),),
        equal_aspect=False,
    )
    units, figures, topics = narrowed(series, _UNITS, (*_FIGURES, side), _TOPICS)
    return RunResult("xu_exploration", as_dict(config), seed, t, series, units, metrics, figures, topics)
