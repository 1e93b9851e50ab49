"""``lagless bench --live``: the live run's numbers on this machine, against their targets.

* The haptic loop's lateness: ``lagless serve remote`` and ``lagless serve local`` of
  ``direct``, two processes over Zenoh on loopback, authenticated, for ``seconds`` [s] each;
  each side's lateness p50 / p99 / max and its share of missed deadlines (a tick that
  started more than one tick late), read from its ``metrics.json``. Target for the local
  (haptic) loop: p99 < 0.5 ms and < 0.1 % missed, with both sides running.
* The same for ``direct`` with both loop threads at the ordinary policy (``--priority
  normal``), beside the default real-time one (:mod:`lagless.priority`).
* The machine's floor: an empty 1 kHz loop (the same pacing, nothing to do in a tick), alone,
  at the local loop's real-time priority, for as long; what it misses is this machine's doing,
  not lagless's (a virtual machine's vCPU paused by its host shows here as in the live runs).
* The same for the point-cloud MMT of ``xu_exploration`` (its whole 16.5 s exploration, at
  its 1 s round trip), whose remote side runs the ToF pipeline and the sent cloud's
  KD-trees in processes of their own (the robot's loop never waits for them) and whose
  local side decodes the depth maps in a thread beside the haptic loop and has the KD-trees
  built in a worker process. Target for the robot's loop: < 1 % missed. Beside it, the
  straightforward way as the baseline: the robot side's perception in its control loop's
  ticks (``--set robot_site.perception=loop``).
* The transport's latency: one-way, on loopback, between two
  :class:`~lagless.link.zenoh_pipe.ZenohPipe` in one process (one clock), for packets of a
  command's size sent at 1 kHz; p50 and p99.
* The authentication's cost per packet is the ``packet_auth`` row of ``lagless bench``.
"""

from __future__ import annotations

import json
import secrets
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from lagless.bench.timing import percentiles
from lagless.tables import print_table

__all__ = ["live_rows", "print_live", "transport_latency"]

_LATENESS_P99_MS = 0.5
_MISSED_SHARE = 0.001
_ROBOT_MISSED_SHARE = 0.01  # the robot's loop of xu_exploration, while perception runs
_PACKET = 97  # bytes: an authenticated operator command's size on the wire


def _free_endpoint() -> str:
    from lagless.live.loopback import free_tcp_endpoint

    return free_tcp_endpoint()


_XU_SECONDS = 16.5  # [s]: the whole exploration of xu_exploration


def _serve_pair(
    seconds: float,
    folder: Path,
    scenario: str = "direct",
    settings: tuple[str, ...] = ("--delay", "0.1"),
    priority: str = "realtime",
) -> dict[str, dict[str, Any]]:
    """Both sides of ``scenario`` as processes for ``seconds``, their loops at ``priority``;
    each side's metrics."""
    folder.mkdir(parents=True, exist_ok=True)
    key = folder / "psk.key"
    key.write_text(secrets.token_hex(32) + "\n")
    endpoint = _free_endpoint()
    common = ["--duration", f"{seconds:g}", "--key-file", str(key), "--priority", priority, *settings]
    procs = {}
    for side, where in (("remote", ["--listen", endpoint]), ("local", ["--connect", endpoint])):
        command = [sys.executable, "-m", "lagless.cli", "serve", side, scenario, *where, *common]
        command += ["--out", str(folder / side)]
        err = (folder / f"{side}.stderr").open("w")
        procs[side] = (subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=err), err)
        if side == "remote":
            time.sleep(0.3)
    out: dict[str, dict[str, Any]] = {}
    for side, (proc, err) in procs.items():
        try:
            code = proc.wait(seconds + 120)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = -1
        err.close()
        if code != 0:
            tail = (folder / f"{side}.stderr").read_text().strip().splitlines()[-1:]
            raise RuntimeError(f"lagless serve {side} ended with {code}: {' '.join(tail)}")
        out[side] = json.loads((folder / side / "metrics.json").read_text())["metrics"]
    return out


def transport_latency(packets: int = 3000) -> dict[str, Any]:
    """One-way latency [µs] of ``packets`` packets over Zenoh on loopback (module docstring)."""
    from lagless.link.zenoh_pipe import ZenohPipe

    endpoint = _free_endpoint()
    stamp = struct.Struct("<d")
    filler = bytes(_PACKET - stamp.size)
    with ZenohPipe(endpoint, mode="listen", side="remote", session="bench") as remote:
        with ZenohPipe(endpoint, mode="connect", side="local", session="bench") as local:
            local.wait_for_peer(10.0)
            latencies: list[float] = []
            clock = time.perf_counter
            for _ in range(packets):
                local.send_bytes(stamp.pack(clock()) + filler, 0.0)
                deadline = clock() + 0.001
                while clock() < deadline:  # 1 kHz, reading what arrives meanwhile
                    for data in remote.receive_bytes(0.0):
                        latencies.append(clock() - stamp.unpack_from(data)[0])
                    time.sleep(50e-6)  # let Zenoh's receiving thread take the interpreter
            end = clock() + 0.2
            while clock() < end and len(latencies) < packets:
                for data in remote.receive_bytes(0.0):
                    latencies.append(clock() - stamp.unpack_from(data)[0])
    return {**percentiles(np.array(latencies)), "sent": packets, "received": len(latencies)}


def empty_loop(seconds: float, priority: str = "realtime") -> dict[str, float]:
    """The lateness of an empty 1 kHz loop in this process for ``seconds`` [s], its thread at
    ``priority`` (as the local side's): the machine's floor (module docstring); with the
    number of ``ticks`` it ran."""
    from lagless.clock import ticks_for
    from lagless.live.pacing import HAPTIC_SPIN_S, PacedLoop
    from lagless.priority import loop_priority

    paced = PacedLoop(HAPTIC_SPIN_S)
    with loop_priority(priority, "local"):
        timing = paced.run(ticks_for(seconds), time.perf_counter() + 0.01, threading.Event())
    late = timing.lateness
    assert late is not None
    row = _row(late.p50_s, late.p99_s, late.max_s, late.missed / max(late.ticks, 1))
    return {**row, "ticks": float(late.ticks)}


def _row(p50_s: float, p99_s: float, max_s: float, missed_share: float) -> dict[str, float]:
    """One loop's row of the table [ms, share]."""
    return {
        "lateness_p50_ms": 1e3 * p50_s,
        "lateness_p99_ms": 1e3 * p99_s,
        "lateness_max_ms": 1e3 * max_s,
        "missed_share": missed_share,
    }


def _lateness(m: dict[str, Any]) -> dict[str, float]:
    """A side's row, from its metrics."""
    keys = ("lateness_p50_s", "lateness_p99_s", "lateness_max_s", "missed_share")
    p50, p99, late_max, missed = (float(m[k]) for k in keys)
    return _row(p50, p99, late_max, missed)


def live_rows(seconds: float = 60.0) -> dict[str, Any]:
    """The rows of the live table (see the module docstring)."""
    with tempfile.TemporaryDirectory() as tmp:
        floor = empty_loop(seconds)
        sides = _serve_pair(seconds, Path(tmp) / "direct")
        normal = _serve_pair(seconds, Path(tmp) / "direct-normal", priority="normal")
        xu = _serve_pair(_XU_SECONDS, Path(tmp) / "xu", "xu_exploration", ("--set", "wave_comparison=false"))
        inline = ("--set", "wave_comparison=false", "--set", "robot_site.perception=loop")
        xu_inline = _serve_pair(_XU_SECONDS, Path(tmp) / "xu-inline", "xu_exploration", inline)
    rows: dict[str, Any] = {"seconds": seconds, "empty_loop": floor}
    for side, m in sides.items():
        rows[side] = _lateness(m)
    rows["normal_priority"] = {side: _lateness(m) for side, m in normal.items()}
    rows["xu_exploration"] = {side: _lateness(m) for side, m in xu.items()}
    rows["xu_perception_in_loop"] = {side: _lateness(m) for side, m in xu_inline.items()}
    local = rows["local"]
    rows["target"] = {
        "text": f"local p99 < {_LATENESS_P99_MS:g} ms, < {100 * _MISSED_SHARE:g} % missed",
        "met": bool(local["lateness_p99_ms"] < _LATENESS_P99_MS and local["missed_share"] < _MISSED_SHARE),
    }
    robot = rows["xu_exploration"]["remote"]
    rows["robot_target"] = {
        "text": f"xu_exploration's robot loop < {100 * _ROBOT_MISSED_SHARE:g} % missed",
        "met": bool(robot["missed_share"] < _ROBOT_MISSED_SHARE),
    }
    rows["transport"] = transport_latency()
    return rows


def print_live(console: Console, rows: dict[str, Any]) -> None:
    """The live table, from :func:`live_rows`."""
    table = Table(
        title="live runs over Zenoh on loopback, both sides as processes",
        caption=(
            f"targets: direct's {rows['target']['text']}, met: {'yes' if rows['target']['met'] else 'no'}; "
            f"{rows['robot_target']['text']}, met: {'yes' if rows['robot_target']['met'] else 'no'}"
        ),
    )
    for column in ("what", "p50", "p99", "max", "missed"):
        table.add_column(column, justify="left" if column == "what" else "right")
    runs = [(f"empty loop, alone ({rows['seconds']:g} s): the machine's floor", "its", rows["empty_loop"])]
    runs += [(f"direct ({rows['seconds']:g} s)", side, rows[side]) for side in ("local", "remote")]
    runs += [
        (f"direct ({rows['seconds']:g} s), --priority normal", side, rows["normal_priority"][side])
        for side in ("local", "remote")
    ]
    runs += [
        (f"xu_exploration ({_XU_SECONDS:g} s)", side, rows["xu_exploration"][side])
        for side in ("local", "remote")
    ]
    runs += [
        (
            f"xu_exploration ({_XU_SECONDS:g} s), robot_site.perception=loop (baseline)",
            side,
            rows["xu_perception_in_loop"][side],
        )
        for side in ("local", "remote")
    ]
    for run, side, r in runs:
        table.add_row(
            f"{run}: {side} loop lateness",
            f"{r['lateness_p50_ms']:.3f} ms",
            f"{r['lateness_p99_ms']:.3f} ms",
            f"{r['lateness_max_ms']:.2f} ms",
            f"{100 * r['missed_share']:.2f} %",
        )
    t = rows["transport"]
    table.add_row(
        f"one-way transport latency ({t['received']} of {t['sent']} packets)",
        f"{t['p50_us']:.0f} µs",
        f"{t['p99_us']:.0f} µs",
        "",
        "",
    )
    print_table(console, table)
