"""The packet authentication's rows (:mod:`lagless.link.auth`): the cost of sealing and of
opening one typical command packet, of rejecting a forged one, and of one command through a
perfect simulated link with and without authentication.

The packet is an :class:`~lagless.messages.OperatorCommand`, 97 bytes (a 73-byte payload, a
20-byte header and a 4-byte CRC), sealed with a 16-byte tag into 113 bytes. Each time is one
call, :func:`~lagless.bench.timing.time_each` over ``calls`` distinct packets (sequence numbers
must increase) after a warm-up of as many calls not counted; reported as p50 and p99 [µs].
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from lagless.bench.timing import percentiles, time_each
from lagless.errors import ConfigError
from lagless.link import SimulatedLink
from lagless.link.auth import TAG_SIZE, AuthenticatedEndpoint, PacketOpener, PacketSealer, derive_session_keys
from lagless.messages import OperatorCommand, encode
from lagless.tables import print_table

__all__ = ["auth_rows", "print_auth"]

_PSK = bytes(range(32))  # a benchmark key, nothing secret
_NONCES = (b"l" * 32, b"r" * 32)
_COMMAND = OperatorCommand((0.01, 0.02, 0.03), (0.1, 0.2, 0.3), (1.0, 2.0, 3.0))
_DT = 0.001  # one packet per 1 ms tick [s]


def _seal_open(calls: int, key: bytes) -> dict[str, Any]:
    packets = [encode(_COMMAND, i, 0.0) for i in range(2 * calls)]
    warm, timed = packets[:calls], packets[calls:]
    sealer = PacketSealer(key)
    opener = PacketOpener(key, max_age=1.0)
    for p in warm:  # warm-up, not counted
        opener.open(sealer.seal(p), 0.0)
    seal_s = time_each(sealer.seal, [(p,) for p in timed])
    sealed = [sealer.seal(encode(_COMMAND, 2 * calls + i, 0.0)) for i in range(calls)]
    open_s = time_each(opener.open, [(s, 0.0) for s in sealed])
    if opener.stats.accepted != 2 * calls:
        raise AssertionError("opener rejected authentic packets")  # a benchmark of a broken opener is void
    forged = [s[:-1] + bytes((s[-1] ^ 1,)) for s in sealed]
    forged_s = time_each(opener.open, [(s, 0.0) for s in forged])
    if opener.stats.forged != calls:
        raise AssertionError("opener accepted forged packets")
    return {"seal": percentiles(seal_s), "open": percentiles(open_s), "open_forged": percentiles(forged_s)}


def _send_receive(calls: int, authenticated: bool) -> dict[str, float]:
    link = SimulatedLink.symmetric(0.0, np.random.default_rng(0))
    keys = derive_session_keys(_PSK, *_NONCES, b"lagless bench")
    local: Any = link.local
    remote: Any = link.remote
    if authenticated:
        local = AuthenticatedEndpoint.for_side(link.local, keys, "local", max_age=1.0)
        remote = AuthenticatedEndpoint.for_side(link.remote, keys, "remote", max_age=1.0)

    def one(t: float) -> None:
        local.send(_COMMAND, t)
        remote.receive(t)

    time_each(one, [(i * _DT,) for i in range(calls)])  # warm-up, not counted
    return percentiles(time_each(one, [((calls + i) * _DT,) for i in range(calls)]))


def auth_rows(calls: int = 20000) -> dict[str, Any]:
    """Per-packet costs of :class:`~lagless.link.auth.PacketSealer` and
    :class:`~lagless.link.auth.PacketOpener` on a 97-byte command packet, each over ``calls``
    packets: ``seal``, ``open`` (accepted), ``open_forged`` (rejected at the tag), and
    ``send_receive_plain`` / ``send_receive_authenticated`` (one command through a perfect
    simulated link, per 1 ms tick); each as ``p50_us`` and ``p99_us`` [µs]."""
    if not (isinstance(calls, int) and calls >= 1):
        raise ConfigError(f"calls must be an integer >= 1, got {calls!r}")
    key = derive_session_keys(_PSK, *_NONCES, b"lagless bench").forward
    packet_bytes = len(encode(_COMMAND, 0, 0.0))
    return {
        "calls": calls,
        "packet_bytes": packet_bytes,
        "tag_bytes": TAG_SIZE,
        "sealed_bytes": packet_bytes + TAG_SIZE,
        **_seal_open(calls, key),
        "send_receive_plain": _send_receive(calls, authenticated=False),
        "send_receive_authenticated": _send_receive(calls, authenticated=True),
    }


def print_auth(console: Console, rows: dict[str, Any]) -> None:
    """The table of :func:`auth_rows`."""
    table = Table(
        title="packet authentication (HMAC-SHA256, 16-byte tag)",
        caption=(
            f"{rows['packet_bytes']}-byte command packet, {rows['sealed_bytes']} bytes sealed; "
            f"{rows['calls']} calls each"
        ),
    )
    for column in ("what", "p50 [µs]", "p99 [µs]"):
        table.add_column(column, justify="left" if column == "what" else "right")
    labels = {
        "seal": "seal",
        "open": "open (accepted)",
        "open_forged": "open (forged, rejected)",
        "send_receive_plain": "link send + receive, plain",
        "send_receive_authenticated": "link send + receive, authenticated",
    }
    for key, label in labels.items():
        row = rows[key]
        table.add_row(label, f"{row['p50_us']:.2f}", f"{row['p99_us']:.2f}")
    print_table(console, table)
