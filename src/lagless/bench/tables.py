"""The tables ``lagless bench`` prints (without ``--json``), from its results dict."""

from __future__ import annotations

from typing import Any

from rich.console import Console
from rich.table import Table

from lagless.bench.planar import PLANAR, PRESS, SLIDE_SPEED
from lagless.tables import print_table

__all__ = ["print_direct", "print_planar"]


def print_direct(console: Console, results: dict[str, Any], duration: float, repeat: int) -> None:
    """The ``direct`` scenario's summary line and the first table: per-call costs of its
    components, the codecs and the link."""
    d = results["direct"]
    console.print(
        f"direct, {duration:g} s simulated, {repeat} runs: real-time factor median "
        f"{d['real_time_factor_median']:.1f} (min {d['real_time_factor_min']:.1f}); "
        f"whole tick p50 {d['tick_p50_us']:.1f} µs, p99 {d['tick_p99_us']:.1f} µs",
        highlight=False,
    )
    table = Table(title="per-call cost (profiled run)")
    for column in ("what", "p50 [µs]", "p99 [µs]", "bytes"):
        table.add_column(column, justify="right" if column != "what" else "left")
    for name, row in results["components"].items():
        table.add_row(name, f"{row['p50_us']:.2f}", f"{row['p99_us']:.2f}", "")
    for name, row in results["codec"].items():
        table.add_row(name, f"{row['p50_us']:.2f}", f"{row['p99_us']:.2f}", str(row["bytes"]))
    link = results["link_send_receive"]
    table.add_row("link send + receive (1 packet)", f"{link['p50_us']:.2f}", f"{link['p99_us']:.2f}", "")
    print_table(console, table)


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
