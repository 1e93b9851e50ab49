"""``lagless bench``: real-time factor and per-tick component costs, side by side.

It is a benchmark, not a test: numbers depend on the machine and on what else it runs.
Each figure is a median (and p99) over many samples, never one run.

The first table (:mod:`lagless.bench.direct`) measures the ``direct`` scenario, our message
codec and the simulated link. The second (:mod:`lagless.bench.planar`) measures the planar
MMT of the vision-augmented paper (``willaert_bilateral``) against the speed targets of its
issue: the RANSAC plane fit of a 40 x 20 px region beside the textbook
one-hypothesis-at-a-time loop
(:func:`~lagless.estimation.ransac_reference.fit_plane_reference`), one estimator step with
and without a camera frame, one plane-proxy render tick, and the scenario's real-time
factor. The frames are disparity images of the curved-surface scene, the arm touching it.
The third (:mod:`lagless.systems.pointcloud.bench_codecs`) measures the depth-map codecs of the point-cloud
MMT paper on real depth frames (160 x 120 8-bit as in the paper, and full-size 16-bit),
beside lossless H.264; the fourth (:mod:`lagless.systems.pointcloud.bench_proxy`) the
point-cloud proxy's render tick on a 19,200-point cloud beside a brute-force oracle, and
the KD-tree rebuild; the fifth (:mod:`lagless.systems.pointcloud.bench_exploration`) the
real-time factor of ``xu_exploration``; the sixth
(:mod:`lagless.systems.space.bench_propagation`) the space paper's propagated model per
2 ms sample at round-trip delays of 0.5, 2 and 10 s beside the straightforward
propagation, and (:mod:`lagless.systems.space.bench_catching`) the real-time factor of a
``catching`` trial beside the same trial with the paper's propagation loop; the last
(:mod:`lagless.bench.auth`) the cost of sealing and opening an authenticated packet.
Each module also prints its own table;
:mod:`lagless.bench.timing` holds the timing helpers they share.
"""

from __future__ import annotations

import json
from typing import Any

from rich.console import Console

from lagless.bench.auth import auth_rows, print_auth
from lagless.bench.direct import codec_rows, direct_rows, link_row, print_direct
from lagless.bench.planar import planar_mmt, print_planar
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
