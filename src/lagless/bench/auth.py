"""The packet seal's rows (:mod:`lagless.link.auth`): the cost of sealing and of opening one
typical command packet, of rejecting a forged one, and of one command through a perfect
simulated link, for the default ChaCha20-Poly1305 seal beside the HMAC-SHA256
authentication-only baseline (and a plain link).

The packet is an :class:`~lagless.messages.OperatorCommand`, 97 bytes (a 73-byte payload, a
20-byte header and a 4-byte CRC), sealed into 125 bytes (a 12-byte clear prefix, the
counter and the send time, and a 16-byte Poly1305 tag) or, authenticated only, 113 (a
16-byte tag). Each time is one call, :func:`~lagless.bench.timing.time_each` over ``calls``
distinct packets (sequence numbers must increase) after a warm-up of as many calls not
counted; reported as p50 and p99 [µs].
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from lagless.bench.timing import percentiles, time_each
from lagless.errors import ConfigError
from lagless.link import SimulatedLink
from lagless.link.auth import CIPHERS, AuthenticatedEndpoint, PacketOpener, PacketSealer, derive_session_keys
from lagless.messages import OperatorCommand, encode
from lagless.tables import print_table

__all__ = ["auth_rows", "print_auth"]

_PSK = bytes(range(32))  # a benchmark key, nothing secret
_NONCES = (b"l" * 32, b"r" * 32)
_COMMAND = OperatorCommand((0.01, 0.02, 0.03), (0.1, 0.2, 0.3), (1.0, 2.0, 3.0))
_DT = 0.001  # one packet per 1 ms tick [s]


def _seal_open(calls: int, key: bytes, cipher: str) -> dict[str, Any]:
    packets = [encode(_COMMAND, i, 0.0) for i in range(2 * calls)]
    warm, timed = packets[:calls], packets[calls:]
    sealer = PacketSealer(key, cipher=cipher)
    opener = PacketOpener(key, max_age=1.0, cipher=cipher)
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


def _send_receive(calls: int, cipher: str | None) -> dict[str, float]:
    link = SimulatedLink.symmetric(0.0, np.random.default_rng(0))
    keys = derive_session_keys(_PSK, *_NONCES, b"lagless bench")
    local: Any = link.local
    remote: Any = link.remote
    if cipher is not None:
        local = AuthenticatedEndpoint.for_side(link.local, keys, "local", max_age=1.0, cipher=cipher)
        remote = AuthenticatedEndpoint.for_side(link.remote, keys, "remote", max_age=1.0, cipher=cipher)

    def one(t: float) -> None:
        local.send(_COMMAND, t)
        remote.receive(t)

    time_each(one, [(i * _DT,) for i in range(calls)])  # warm-up, not counted
    return percentiles(time_each(one, [((calls + i) * _DT,) for i in range(calls)]))


def auth_rows(calls: int = 20000) -> dict[str, Any]:
    """Per-packet costs on a 97-byte command packet, each over ``calls`` packets, per seal of
    :data:`~lagless.link.auth.CIPHERS`: ``seal``, ``open`` (accepted), ``open_forged``
    (rejected at the tag) and ``send_receive`` (one command through a perfect simulated link,
    per 1 ms tick), under ``rows["ciphers"][cipher]``; ``send_receive_plain`` without a seal;
    each as ``p50_us`` and ``p99_us`` [µs]."""
    if not (isinstance(calls, int) and calls >= 1):
        raise ConfigError(f"calls must be an integer >= 1, got {calls!r}")
    key = derive_session_keys(_PSK, *_NONCES, b"lagless bench").forward
    packet_bytes = len(encode(_COMMAND, 0, 0.0))
    ciphers = {}
    for cipher in CIPHERS:
        ciphers[cipher] = {
            "sealed_bytes": packet_bytes + PacketSealer(key, cipher=cipher).tag_size,
            **_seal_open(calls, key, cipher),
            "send_receive": _send_receive(calls, cipher),
        }
    return {
        "calls": calls,
        "packet_bytes": packet_bytes,
        "ciphers": ciphers,
        "send_receive_plain": _send_receive(calls, None),
    }


def print_auth(console: Console, rows: dict[str, Any]) -> None:
    """The table of :func:`auth_rows`: each seal's costs side by side."""
    ciphers = rows["ciphers"]
    sizes = ", ".join(f"{c} {v['sealed_bytes']} B" for c, v in ciphers.items())
    table = Table(
        title="packet seal: ChaCha20-Poly1305 (encrypted) against HMAC-SHA256 (authenticated only)",
        caption=f"{rows['packet_bytes']}-byte command packet sealed into {sizes}; {rows['calls']} calls each",
    )
    table.add_column("what", justify="left")
    for cipher in ciphers:
        table.add_column(f"{cipher} p50 [µs]", justify="right")
        table.add_column(f"{cipher} p99 [µs]", justify="right")
    labels = {
        "seal": "seal",
        "open": "open (accepted)",
        "open_forged": "open (forged, rejected)",
        "send_receive": "link send + receive",
    }
    for key, label in labels.items():
        cells = [f"{ciphers[c][key][q]:.2f}" for c in ciphers for q in ("p50_us", "p99_us")]
        table.add_row(label, *cells)
    plain = rows["send_receive_plain"]
    table.add_row(
        "link send + receive, no seal", *[f"{plain[q]:.2f}" for _ in ciphers for q in ("p50_us", "p99_us")]
    )
    print_table(console, table)
