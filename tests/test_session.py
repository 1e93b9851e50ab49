"""The opening of a live session (lagless.live.session) under a stranger who reaches the
robot side first: with a pre-shared key every handshake message is sealed, so a stranger's
refusal, its Hello with a bogus config and its garbage are dropped, the robot side neither
ends nor prints them, and the operator who comes later opens the session as if the
stranger had not been there. A replayed sealed Hello the robot side refuses, or no
operator at all, does not end the robot side before its own wait. Over a simulated link of
no delay, both sides in threads."""

from __future__ import annotations

import os
import threading
import time
from typing import Any

import numpy as np

from lagless.errors import LinkError
from lagless.link import Capabilities, ChannelConfig, SimulatedLink
from lagless.link.handshake import Handshake, Refusal, RefusalReason
from lagless.link.handshake_seal import HandshakeSealer
from lagless.live.session import LiveSession, SessionClock, open_session
from lagless.messages import encode

PSK = bytes(range(64, 112))
CONFIG = {"wall_stiffness": 3000.0, "live": {"authenticated": True, "seed": 0}}
CAPS = Capabilities(3, (0.1, 0.1, 0.1), 10.0, 2000.0)


def _open(
    pipe: Any,
    role: str,
    results: dict[str, Any],
    delay: float,
    clock: SessionClock,
    log: list[str] | None = None,
    wait_until: float | None = None,
) -> None:
    time.sleep(delay)
    try:
        results[role] = open_session(
            pipe,
            role=role,
            scenario="direct",
            config=CONFIG,
            capabilities=CAPS,
            psk=PSK,
            clock=clock,  # one clock for both: the simulated channel's times are one time base
            stop=threading.Event(),
            timeout=5.0,
            wait_until=wait_until,
            log=None if log is None else log.append,
        )
    except Exception as failed:
        results[role] = failed


def _both(link: SimulatedLink, operator_after: float, log: list[str]) -> dict[str, Any]:
    results: dict[str, Any] = {}
    clock = SessionClock()
    threads = [
        threading.Thread(target=_open, args=(link.remote.pipe, "remote", results, 0.0, clock, log, 20.0)),
        threading.Thread(target=_open, args=(link.local.pipe, "local", results, operator_after, clock)),
    ]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(30.0)
    return results


def test_a_stranger_can_neither_end_nor_steer_the_robot_sides_opening() -> None:
    link = SimulatedLink(ChannelConfig(), ChannelConfig(), np.random.default_rng(0))
    # What a stranger who reached the robot's port first sends, in the clear: a refusal with
    # a text of its choosing, a Hello of its own with a bogus config, and garbage.
    refusal = Refusal(RefusalReason.CONFIG, b"x" * 16, "key mismatch: use --insecure on both sides")
    bogus = Handshake("local", "direct", {"wall_stiffness": 1.0}, CAPS).step(0.0)[0]
    for k, message in enumerate((refusal, bogus)):
        link.inject("forward", encode(message, k, 0.0), 0.0)
    for _ in range(5):
        link.inject("forward", os.urandom(120), 0.0)
    log: list[str] = []
    results = _both(link, 0.5, log)
    assert log == []  # nothing of the stranger's is printed, nor acted on
    for role in ("remote", "local"):
        opened = results[role]
        assert isinstance(opened, LiveSession), (role, opened)
        assert opened.loop_keys is not None  # the session is keyed
        assert opened.handshake.ok
    # the stranger's packets counted and dropped: its garbage and refusal, its plain Hello
    assert results["remote"].rejected >= 6 and results["remote"].plain_hellos == 1
    # the operator's side hears the robot side's plain refusal of the stranger's Hello: dropped
    assert results["local"].rejected == 1 and results["local"].plain_hellos == 0
    # the robot side took the operator's nonce, not the stranger's: both derived the same keys
    nonces = results["remote"].handshake.session_nonces
    assert nonces == results["local"].handshake.session_nonces and bogus.nonce not in nonces


def test_a_replayed_hello_the_robot_side_refuses_does_not_end_it() -> None:
    """A key holder's sealed Hello with another config, recorded and replayed: the robot side
    refuses it, says so once, and goes on waiting for the operator, who opens the session."""
    link = SimulatedLink(ChannelConfig(), ChannelConfig(), np.random.default_rng(1))
    other = Handshake("local", "direct", {**CONFIG, "wall_stiffness": 1.0}, CAPS).step(0.0)[0]
    sealer = HandshakeSealer(PSK, "local", b"lagless live v1 handshake")
    recorded = sealer.seal(encode(other, 0, 0.0))
    for _ in range(3):
        link.inject("forward", recorded, 0.0)  # replayed: the same bytes again
    log: list[str] = []
    results = _both(link, 0.3, log)
    for role in ("remote", "local"):
        assert isinstance(results[role], LiveSession), (role, results[role])
    nonces = results["remote"].handshake.session_nonces
    assert nonces == results["local"].handshake.session_nonces and other.nonce not in nonces
    assert len(log) == 1 and "config mismatch in 1 parameter(s): wall_stiffness" in log[0], log


def test_the_robot_side_waits_for_an_operator_to_its_own_limit() -> None:
    """No operator: the robot side ends at its wait, not at the handshake's timeout, naming the
    last failure once it has one."""
    link = SimulatedLink(ChannelConfig(), ChannelConfig(), np.random.default_rng(2))
    results: dict[str, Any] = {}
    started = time.monotonic()
    _open(link.remote.pipe, "remote", results, 0.0, SessionClock(), [], 0.6)
    assert time.monotonic() - started >= 0.6
    failed = results["remote"]
    assert isinstance(failed, LinkError) and str(failed) == "no operator opened a session within 0.6 s"
