"""The second table's rows: the planar MMT of the vision-augmented paper
(``willaert_bilateral``) against the speed targets of its issue.

The RANSAC plane fit of a 40 x 20 px region beside the textbook one-hypothesis-at-a-time
loop (:func:`~lagless.systems.planar.ransac_reference.fit_plane_reference`), one estimator step
with and without a camera frame, one stereo capture re-casting only what moved beside
casting every ray, one plane-proxy render tick, and the scenario's real-time factor with the
vision worker beside the camera in the simulation's process. The frames are disparity
images of the curved-surface scene, the arm touching it.
A row with a target carries it under ``target``, with whether it was ``met``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from functools import partial
from typing import Any, NamedTuple

import numpy as np
from rich.console import Console
from rich.table import Table

from lagless.bench.timing import percentiles, real_time_factor, time_each
from lagless.config import apply_overrides
from lagless.scenarios import get_scenario
from lagless.systems.planar.proxy import PlaneProxy
from lagless.systems.planar.ransac import fit_plane
from lagless.systems.planar.ransac_reference import fit_plane_reference
from lagless.systems.planar.selector import Frame, PlaneEstimator
from lagless.systems.planar.stereo import StereoCamera, default_camera_model
from lagless.systems.planar.willaert import WillaertConfig
from lagless.systems.planar.world import build_curved_world
from lagless.tables import print_table

__all__ = ["PLANAR", "PRESS", "SLIDE_SPEED", "planar_mmt", "print_planar"]

PLANAR = "willaert_bilateral"
"""The scenario measured."""
SLIDE_SPEED = 0.02
"""Speed of the tip's slide along the surface [m/s]."""
PRESS = 3.0
"""Normal force of the slide [N]."""

_FIT_CALLS = 200  # plane fits per implementation and data set
_SLIDE_STEPS = 3000  # estimator steps along the slide (one per 1 ms tick)
_SLIDE_WARMUP = 500  # of them not timed: the contact buffer fills
_FRAME_EVERY = 10  # every this many steps gets a camera frame
_RENDER_CALLS = 20000
_CAPTURE_CALLS = 100
_FRICTION = 0.3  # friction coefficient of the sliding force [-]


class _Target(NamedTuple):
    """A speed target: ``row[figure] op limit``."""

    figure: str
    op: str  # "<" or ">="
    limit: float
    text: str  # as printed, e.g. "p99 < 200 µs"

    def met(self, row: dict[str, Any]) -> bool:
        value = float(row[self.figure])
        return value < self.limit if self.op == "<" else value >= self.limit

    def as_json(self, row: dict[str, Any]) -> dict[str, Any]:
        return {
            "figure": self.figure,
            "op": self.op,
            "value": self.limit,
            "text": self.text,
            "met": self.met(row),
        }


_FIT_TARGET = _Target("p99_us", "<", 2000.0, "p99 < 2 ms")
_STEP_TARGET = _Target("p99_us", "<", 200.0, "p99 < 200 µs")
_RENDER_TARGET = _Target("p99_us", "<", 20.0, "p99 < 20 µs")
_RTF_TARGET = _Target("real_time_factor_median", ">=", 10.0, "median ≥ 10")


def _with_target(row: dict[str, Any], target: _Target) -> dict[str, Any]:
    return {**row, "target": target.as_json(row)}


class _Slide(NamedTuple):
    """A slide along the curved surface: per 1 ms tick the tip (x/y) [m] and the measured
    force (x/y) [N], and camera frames taken along it (``frames[k]`` for tick ``k``)."""

    tips: list[np.ndarray]
    forces: list[np.ndarray]
    frames: dict[int, Frame]
    region_points: np.ndarray  # the 40 x 20 px region of the first frame, deprojected (N, 3) [m]


def _region_points(frame: Frame, width: int, height: int) -> np.ndarray:
    """The valid pixels of the ``width`` x ``height`` region around the tip's pixel, as 3-D
    points (N, 3) [m] (what the vision source fits a plane to)."""
    disparity, camera, tip = frame
    image = np.asarray(disparity, dtype=float)
    uv, _ = camera.project(np.asarray(tip, dtype=float))
    uc, vc = round(float(uv[0, 0])), round(float(uv[0, 1]))
    u0, v0 = max(uc - width // 2, 0), max(vc - height // 2, 0)
    patch = image[v0 : v0 + height, u0 : u0 + width]
    rows, cols = np.nonzero(np.isfinite(patch) & (patch > 0.0))
    points: np.ndarray = camera.deproject(cols + u0, rows + v0, patch[rows, cols])
    return points


def _slide(config: WillaertConfig) -> _Slide:
    """The tip sliding at 20 mm/s along the surface from +5° (on the camera's side), pressing
    with 3 N and friction 0.3 against the motion, force noise as the scenario's sensor; a
    disparity image of the scene with the arm there every ``_FRAME_EVERY`` ticks."""
    world = build_curved_world(config.surface)
    camera = StereoCamera(
        world, default_camera_model(config.camera, config.surface), np.random.default_rng(1), config.camera
    )
    rng = np.random.default_rng(2)
    rho = world.surface_radius + world.tip_radius
    start = math.radians(5.0)
    step = SLIDE_SPEED * 1e-3 / rho  # [rad] per tick
    tips: list[np.ndarray] = []
    forces: list[np.ndarray] = []
    frames: dict[int, Frame] = {}
    for k in range(_SLIDE_STEPS):
        angle = start + k * step
        tip = world.arc_point(angle, world.tip_radius)
        inward = world.surface_normal_at(tip)
        motion = world.arc_point(angle + step, world.tip_radius) - tip
        motion /= np.linalg.norm(motion)
        force = -PRESS * inward - _FRICTION * PRESS * motion + rng.normal(0.0, config.force_noise, 2)
        tips.append(tip)
        forces.append(force)
        if k % _FRAME_EVERY == 0:
            world.set_joint_positions(world.kinematics.inverse(tip, elbow=-1))
            frames[k] = (camera.capture(), camera.camera, world.tip_position())
    region = _region_points(frames[0], config.estimator.region_width, config.estimator.region_height)
    return _Slide(tips, forces, frames, region)


def _synthetic_plane(n: int = 800, noise: float = 0.001, outliers: float = 0.3) -> np.ndarray:
    """A 40 x 20 mm patch of a tilted plane 0.8 m away, 1 mm noise, 30 % outliers (N, 3) [m]."""
    rng = np.random.default_rng(3)
    normal = np.array((0.9, -0.3, 0.3))
    normal /= np.linalg.norm(normal)
    u = np.cross(normal, (0.0, 0.0, 1.0))
    u /= np.linalg.norm(u)
    w = np.cross(normal, u)
    s = rng.uniform((-0.02, -0.01), (0.02, 0.01), (n, 2))
    points = np.array((0.55, -0.02, 0.1), dtype=np.float64) + s[:, :1] * u + s[:, 1:] * w
    points += rng.normal(0.0, noise, (n, 1)) * normal
    bad = rng.random(n) < outliers
    points[bad] += rng.uniform(-0.03, 0.03, (int(bad.sum()), 3))
    return points


def _fit_rows(points: np.ndarray, threshold: float) -> dict[str, Any]:
    """``fit_plane`` beside the textbook reference on the same points, each with its own
    generator (a fit's samples are drawn from it)."""
    out: dict[str, Any] = {"points": len(points)}
    for key, fit in (("ours", fit_plane), ("reference", fit_plane_reference)):
        rng = np.random.default_rng(0)
        fit(points, threshold, rng=rng)  # warm-up
        samples = time_each(partial(fit, points, threshold, rng=rng), [()] * _FIT_CALLS)
        out[key] = {**percentiles(samples), "calls": _FIT_CALLS}
    out["ours"] = _with_target(out["ours"], _FIT_TARGET)
    out["inlier_ratio"] = fit_plane(points, threshold).inlier_ratio
    out["reference_over_ours_p50"] = out["reference"]["p50_us"] / out["ours"]["p50_us"]
    return out


def _estimator_rows(config: WillaertConfig, slide: _Slide) -> dict[str, Any]:
    """One ``PlaneEstimator.step`` per tick along the slide, timed apart with and without a frame."""
    estimator = PlaneEstimator(config.estimator, rng=np.random.default_rng(0))
    plain: list[float] = []
    framed: list[float] = []
    clock = time.perf_counter_ns
    for k, (tip, force) in enumerate(zip(slide.tips, slide.forces, strict=True)):
        frame = slide.frames.get(k)
        t0 = clock()
        estimator.step(k * 1e-3, tip, force, frame)
        cost = clock() - t0
        if k >= _SLIDE_WARMUP:
            (plain if frame is None else framed).append(cost * 1e-9)
    last = estimator.step(_SLIDE_STEPS * 1e-3, slide.tips[-1], slide.forces[-1])
    return {
        "estimator_step": _with_target(
            {**percentiles(np.array(plain)), "calls": len(plain), "n_source": last.n_source}, _STEP_TARGET
        ),
        "estimator_step_with_frame": {**percentiles(np.array(framed)), "calls": len(framed)},
    }


def _capture_rows(config: WillaertConfig) -> dict[str, Any]:
    """``StereoCamera.capture`` with the arm touching the surface in view, re-casting only
    the pixels the arm may cover (ours) beside casting every ray (the plain method)."""
    world = build_curved_world(config.surface)
    world.set_joint_positions(world.kinematics.inverse(world.arc_point(math.radians(10.0), world.tip_radius)))
    model = default_camera_model(config.camera, config.surface)
    out: dict[str, Any] = {}
    for key, kind in (("ours", "moving"), ("reference", "all")):
        params = dataclasses.replace(config.camera, ray_cast=kind)
        camera = StereoCamera(world, model, np.random.default_rng(0), params)
        camera.capture()  # warm-up
        out[key] = {**percentiles(time_each(camera.capture, [()] * _CAPTURE_CALLS)), "calls": _CAPTURE_CALLS}
    out["reference_over_ours_p50"] = out["reference"]["p50_us"] / out["ours"]["p50_us"]
    return out


def _render_row(stiffness: float) -> dict[str, Any]:
    """``PlaneProxy.render`` for device positions within a few mm of the plane, most behind it."""
    proxy = PlaneProxy(stiffness)
    point = np.array((0.05, 0.02, 0.0))
    normal = np.array((0.98, 0.17, 0.0))
    proxy.set_model(point, normal)
    rng = np.random.default_rng(4)
    depth = rng.uniform(-0.002, 0.006, _RENDER_CALLS)
    along = rng.uniform(-0.02, 0.02, (_RENDER_CALLS, 3)) * (1.0, 1.0, 0.0)
    positions = point + depth[:, None] * normal / np.linalg.norm(normal) + along
    args = [(positions[i].copy(),) for i in range(_RENDER_CALLS)]
    proxy.render(args[0][0])  # warm-up
    return _with_target(
        {**percentiles(time_each(proxy.render, args)), "calls": _RENDER_CALLS}, _RENDER_TARGET
    )


def _planar_runs(duration: float, repeat: int) -> dict[str, Any]:
    """The scenario's real-time factor (median of ``repeat`` runs after a warm-up) and its
    per-call component costs from one profiled run; beside it, the factor with the camera
    and the plane search in the simulation's process (``camera.latency=0``), run in turn."""
    scenario = get_scenario(PLANAR)
    config = apply_overrides(scenario.default_config(), [f"duration={duration}"])
    in_process = apply_overrides(config, ["camera.latency=0"])
    scenario.run(config, seed=0)  # warm-up, not counted
    factors: list[float] = []
    baseline: list[float] = []
    for i in range(repeat):
        factors.append(real_time_factor(scenario.run(config, seed=i)))
        baseline.append(real_time_factor(scenario.run(in_process, seed=i)))
    profiled = scenario.run(config, seed=0, profile=True)
    assert profiled.timing is not None
    components = {
        name: {**percentiles(cost), "calls": len(cost)}
        for name, cost in profiled.timing.component_cost_s.items()
    }
    rtf = {
        "sim_seconds_per_run": duration,
        "runs": repeat,
        "real_time_factor_median": float(np.median(factors)),
        "real_time_factor_min": float(np.min(factors)),
        "in_process_camera_median": float(np.median(baseline)),
    }
    return {PLANAR: _with_target(rtf, _RTF_TARGET), f"{PLANAR}_components": components}


def planar_mmt(duration: float, repeat: int) -> dict[str, Any]:
    """Every row of the second table (see the module docstring), as the JSON prints them."""
    config = WillaertConfig()
    slide = _slide(config)
    threshold = config.estimator.vision_threshold
    return {
        "fit_plane": {
            "curved_surface_frame": _fit_rows(slide.region_points, threshold),
            "synthetic_plane": _fit_rows(_synthetic_plane(), threshold),
        },
        **_estimator_rows(config, slide),
        "stereo_capture": _capture_rows(config),
        "proxy_render": _render_row(config.proxy_stiffness),
        **_planar_runs(duration, repeat),
    }


def print_planar(console: Console, planar: dict[str, Any]) -> None:
    """The second table, from the ``planar_mmt`` results."""
    fits = planar["fit_plane"]
    step, framed = planar["estimator_step"], planar["estimator_step_with_frame"]
    rtf = planar[PLANAR]
    table = Table(
        title="planar MMT (vision-augmented paper)",
        caption=(
            f"fit_plane: 40 x 20 px region of a curved-surface frame, and a synthetic plane; "
            f"{fits['curved_surface_frame']['ours']['calls']} calls each, beside the textbook loop. "
            f"Estimator: {step['calls']} steps sliding at {SLIDE_SPEED * 1e3:g} mm/s with {PRESS:g} N, "
            f"{framed['calls']} more with a frame. "
            f"Real-time factor (RTF): median of {rtf['runs']} runs of {rtf['sim_seconds_per_run']:g} s. "
            "Reference: (Nx) is its p50 over ours."
        ),
    )
    for column in ("what", "p50", "p99", "target", "meets target"):
        table.add_column(column, justify="left" if column == "what" else "right")

    def add(name: str, row: dict[str, Any], p50: str, p99: str) -> None:
        target = row.get("target")
        text = "" if target is None else str(target["text"])
        met = "" if target is None else ("yes" if target["met"] else "no")
        table.add_row(name, p50, p99, text, met)

    def timed(name: str, row: dict[str, Any]) -> None:
        add(name, row, f"{row['p50_us']:.1f} µs", f"{row['p99_us']:.1f} µs")

    for key, label in (("curved_surface_frame", "frame"), ("synthetic_plane", "synthetic")):
        fit = fits[key]
        timed(f"fit_plane, {label} ({fit['points']} pts, {fit['inlier_ratio']:.0%} in)", fit["ours"])
        timed(f"  textbook reference ({fit['reference_over_ours_p50']:.1f}x)", fit["reference"])
    timed("estimator step, no frame", step)
    timed("estimator step, with frame", framed)
    capture = planar["stereo_capture"]
    timed("stereo capture, moving rays", capture["ours"])
    timed(f"  all rays ({capture['reference_over_ours_p50']:.1f}x)", capture["reference"])
    timed("plane-proxy render tick", planar["proxy_render"])
    add(
        f"RTF {PLANAR} (min {rtf['real_time_factor_min']:.1f})",
        rtf,
        f"{rtf['real_time_factor_median']:.1f}",
        "",
    )
    add("  camera in process (latency 0)", {}, f"{rtf['in_process_camera_median']:.1f}", "")
    table.add_section()
    components = planar[f"{PLANAR}_components"]
    ticks = max((row["calls"] for row in components.values()), default=0)
    table.add_row(f"{PLANAR} per call, profiled:", "", "", "", "")
    for name, row in components.items():
        timed(f"  {name}" + (f" ({row['calls']} calls)" if row["calls"] != ticks else ""), row)
    print_table(console, table)
