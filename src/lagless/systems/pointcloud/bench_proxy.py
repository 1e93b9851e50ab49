"""The point-cloud rendering rows of ``lagless bench`` (point-cloud paper, Sec. III-G).

One :meth:`~.proxy.CloudProxy.render` tick on a 19,200-point cloud (a 160 x 120 ToF depth
map of a curved surface, deprojected, with 0.5 mm depth noise), the HIP sliding along the
surface at 0.1 m/s, 2 mm into it, in contact throughout: the KD-tree path against the
target ``p99 < 150 µs``, beside the brute-force oracle
(:func:`~.proxy_reference.render_reference`, one tick from the same proxy position) on the
same ticks. The KD-tree rebuild (:meth:`~.cloud_model.CloudModel.rebuild_now`: checks,
copy, tree) is reported apart: it runs off the haptic path, when new geometry arrives.
A row with a target carries it under ``target``, with whether it was ``met``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from rich.console import Console
from rich.table import Table

from lagless.bench.timing import percentiles, time_each
from lagless.systems.pointcloud.cloud_model import CloudModel
from lagless.systems.pointcloud.proxy import CloudProxy, CloudProxyParams, CloudRenderState, ContactState
from lagless.systems.pointcloud.proxy_reference import render_reference
from lagless.tables import print_table

__all__ = ["CLOUD_HEIGHT", "CLOUD_WIDTH", "SLIDE_DEPTH", "SLIDE_SPEED", "cloud_rendering", "print_cloud"]

FloatArray = npt.NDArray[np.float64]

CLOUD_WIDTH, CLOUD_HEIGHT = 160, 120
"""The depth map whose points are rendered [px]: 19,200 points."""
SLIDE_SPEED = 0.1
"""Speed of the HIP along the surface [m/s]."""
SLIDE_DEPTH = 0.002
"""How far the HIP is inside the rendered surface (the points' R2-offset surface) [m]."""

_FOV = math.radians(60.0)  # horizontal field of view of the depth camera [rad]
_NOISE = 0.0005  # depth noise of the ToF camera [m]
_TICKS = 5000  # timed render ticks per pass (5 s of sliding at 1 kHz)
_WARMUP = 300  # untimed ticks per pass: the proxy comes down onto the surface
_REFERENCE_TICKS = 300  # oracle ticks per pass (each costs milliseconds)
_REBUILDS = 20  # tree rebuilds per pass
_RENDER_TARGET_US = 150.0


def _camera() -> tuple[float, float, float]:
    """Focal length [px] and principal point (u, v) [px] of the depth camera."""
    return (CLOUD_WIDTH / 2) / math.tan(_FOV / 2), (CLOUD_WIDTH - 1) / 2, (CLOUD_HEIGHT - 1) / 2


def _surface(u: FloatArray, v: FloatArray) -> FloatArray:
    """The curved surface as the camera sees it: the point (…, 3) [m] at pixel (u, v) [px],
    depth ``0.5 m + 0.1 m r^2`` with ``r`` the distance from the image centre in half
    image widths (a dome bulging towards the camera)."""
    f, cu, cv = _camera()
    r2 = ((u - cu) ** 2 + (v - cv) ** 2) / cu**2
    z = 0.5 + 0.1 * r2
    return np.stack([(u - cu) / f * z, (v - cv) / f * z, z], axis=-1)


def _cloud(rng: np.random.Generator) -> FloatArray:
    """The 160 x 120 depth map's points (19,200, 3) [m], with ToF noise along the rays."""
    v, u = np.mgrid[0:CLOUD_HEIGHT, 0:CLOUD_WIDTH].astype(np.float64)
    points = _surface(u, v).reshape(-1, 3)
    rays = points / np.linalg.norm(points, axis=1, keepdims=True)
    noisy: FloatArray = points + rng.normal(0.0, _NOISE, (len(points), 1)) * rays
    return noisy


def _slide(params: CloudProxyParams) -> FloatArray:
    """HIP positions (n, 3) [m], one per 1 ms tick: a circle of 40 px radius about the image
    centre on the surface, at SLIDE_SPEED, SLIDE_DEPTH inside the surface the proxy feels
    (R2 outside the points, along the surface normal)."""
    _, cu, cv = _camera()
    angle = np.linspace(0.0, 2 * math.pi, 4001)
    u, v = cu + 40.0 * np.cos(angle), cv + 40.0 * np.sin(angle)
    eps = 1e-3  # [px], for the tangents
    p = _surface(u, v)
    normal = np.cross(
        _surface(u + eps, v) - _surface(u - eps, v), _surface(u, v + eps) - _surface(u, v - eps)
    )
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    normal *= -np.sign(np.sum(normal * p, axis=1, keepdims=True))  # towards the camera
    path = p + (params.r2 - SLIDE_DEPTH) * normal
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    s = np.arange(_WARMUP + _TICKS) * (SLIDE_SPEED * 1e-3) % arc[-1]
    hips = np.column_stack([np.interp(s, arc, path[:, i]) for i in range(3)])
    hips[:_WARMUP] = hips[_WARMUP]  # warm-up: hold still at the start while the proxy comes down
    return hips


def _target(row: dict[str, Any]) -> dict[str, Any]:
    return {
        **row,
        "target": {
            "figure": "p99_us",
            "op": "<",
            "value": _RENDER_TARGET_US,
            "text": f"p99 < {_RENDER_TARGET_US:g} µs",
            "met": bool(row["p99_us"] < _RENDER_TARGET_US),
        },
    }


def _on_the_surface(model: CloudModel, params: CloudProxyParams, hips: FloatArray) -> CloudProxy:
    """A proxy that starts 1 cm in front of the slide's start and is brought down onto the
    surface by the untimed warm-up ticks."""
    proxy = CloudProxy(model, params)
    proxy.reset(hips[0] - 0.01 * hips[0] / np.linalg.norm(hips[0]))  # towards the camera
    for hip in hips[:_WARMUP]:
        proxy.render(hip)
    return proxy


def cloud_rendering(repeat: int) -> dict[str, Any]:
    """The rows of the point-cloud rendering table (see the module docstring), over
    ``repeat`` passes of the slide, each with a fresh model and proxy."""
    params = CloudProxyParams()
    points = _cloud(np.random.default_rng(7))
    hips = _slide(params)
    ours: list[FloatArray] = []
    reference: list[FloatArray] = []
    rebuild: list[FloatArray] = []
    ticks: list[CloudRenderState] = []
    for _ in range(max(1, repeat)):
        model = CloudModel(deterministic=True)
        rebuild.append(time_each(model.rebuild_now, [(points,)] * _REBUILDS))
        timed = _on_the_surface(model, params, hips)
        ours.append(time_each(timed.render, [(hip,) for hip in hips[_WARMUP:]]))
        # the same slide again (deterministic: the same ticks), recorded for the oracle
        recorded = _on_the_surface(model, params, hips)
        run = [recorded.render(hip) for hip in hips[_WARMUP:]]
        ticks.extend(run)
        world = model.current().world_points()
        calls = [(params, world, run[i - 1].proxy, hips[_WARMUP + i]) for i in range(1, _REFERENCE_TICKS + 1)]
        reference.append(time_each(render_reference, calls))
    render = {**percentiles(np.concatenate(ours)), "calls": sum(len(s) for s in ours)}
    ref = {**percentiles(np.concatenate(reference)), "calls": sum(len(s) for s in reference)}
    build = {**percentiles(np.concatenate(rebuild)), "calls": sum(len(s) for s in rebuild)}
    in_contact = sum(t.state is ContactState.CONTACT for t in ticks)
    return {
        "points": len(points),
        "slide_speed_m_s": SLIDE_SPEED,
        "slide_depth_m": SLIDE_DEPTH,
        "render_tick": _target(render),
        "render_tick_reference": ref,
        "reference_over_ours_p50": ref["p50_us"] / render["p50_us"],
        "tree_rebuild": build,
        "contact_share": in_contact / len(ticks),
        "force_mean_n": float(np.mean([np.linalg.norm(t.force) for t in ticks])),
        "substeps_mean": float(np.mean([t.substeps for t in ticks])),
    }


def print_cloud(console: Console, result: dict[str, Any]) -> None:
    """The point-cloud rendering table, from the ``cloud_rendering`` results."""
    render, ref, build = result["render_tick"], result["render_tick_reference"], result["tree_rebuild"]
    table = Table(
        title="point-cloud haptic rendering (point-cloud paper, Sec. III-G)",
        caption=(
            f"{result['points']:,} points (a {CLOUD_WIDTH} x {CLOUD_HEIGHT} depth map of a curved surface); "
            f"the HIP slides at {result['slide_speed_m_s'] * 1e3:g} mm/s, "
            f"{result['slide_depth_m'] * 1e3:g} mm deep, in contact {result['contact_share']:.0%} of "
            f"{render['calls']} ticks (mean force {result['force_mean_n']:.1f} N). "
            f"Oracle: brute force over all points, {ref['calls']} ticks; (Nx) is its p50 over ours. "
            "The rebuild runs off the haptic path."
        ),
    )
    for column in ("what", "p50", "p99", "target", "meets target"):
        table.add_column(column, justify="left" if column == "what" else "right")
    target = render["target"]
    table.add_row(
        "render tick, KD-tree",
        f"{render['p50_us']:.1f} µs",
        f"{render['p99_us']:.1f} µs",
        str(target["text"]),
        "yes" if target["met"] else "no",
    )
    table.add_row(
        f"  brute-force oracle ({result['reference_over_ours_p50']:.0f}x)",
        f"{ref['p50_us']:.1f} µs",
        f"{ref['p99_us']:.1f} µs",
        "",
        "",
    )
    table.add_row(
        "KD-tree rebuild (off the haptic path)",
        f"{build['p50_us'] / 1e3:.2f} ms",
        f"{build['p99_us'] / 1e3:.2f} ms",
        "",
        "",
    )
    print_table(console, table)
