"""The whole of ``lagless bench`` (without ``--live``): every row, in one run, and its tables."""

from __future__ import annotations

import json
from typing import Any

from rich.console import Console

from lagless.bench.auth import auth_rows, print_auth
from lagless.systems.direct.bench import codec_rows, direct_rows, link_row, print_direct
from lagless.systems.planar.bench import planar_mmt, print_planar
from lagless.systems.pointcloud.bench_codecs import depth_codecs, print_codecs
from lagless.systems.pointcloud.bench_exploration import print_xu, xu_runs
from lagless.systems.pointcloud.bench_proxy import cloud_rendering, print_cloud
from lagless.systems.space.bench_catching import catching_runs, print_catching
from lagless.systems.space.bench_propagation import print_space, propagation_rows

__all__ = ["run_bench"]


def run_bench(console: Console, *, duration: float, repeat: int, as_json: bool) -> dict[str, Any]:
    """Measure and print; returns what was printed as a dict."""
    results: dict[str, Any] = {
        **direct_rows(duration, repeat),
        "codec": codec_rows(),
        "link_send_receive": link_row(),
        "planar_mmt": planar_mmt(duration, repeat),
        "depth_codecs": depth_codecs(repeat),
        "cloud_rendering": cloud_rendering(repeat),
        "xu_exploration": xu_runs(repeat),
        "space_propagation": propagation_rows(repeat),
        "catching": catching_runs(repeat),
        "packet_auth": auth_rows(20000),
    }
    if as_json:
        print(json.dumps(results, indent=2))
        return results
    print_direct(console, results, duration, repeat)
    print_planar(console, results["planar_mmt"])
    print_codecs(console, results["depth_codecs"])
    print_cloud(console, results["cloud_rendering"])
    print_xu(console, results["xu_exploration"])
    print_space(console, results["space_propagation"])
    print_catching(console, results["catching"])
    print_auth(console, results["packet_auth"])
    return results
