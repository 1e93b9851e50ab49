"""A stranger on the robot side's port, and a second operator, against real ``lagless serve``
processes of ``direct`` on loopback.

The stranger is a third Zenoh peer in this process. Before any operator comes it reads what
the robot side says (sealed: nothing decodes, so no nonce to answer), answers with a
refusal of its own wording (echoing a guess at the nonce), a Hello with a bogus config,
garbage and the robot side's own packets sent back, and then stays connected and silent
past the robot side's 10 s handshake timeout. The robot side must neither end nor print any
of it. A valid operator then opens the session and runs it to the end; a second operator
who comes while it runs is refused with one line, and the first notices nothing. The
stranger, listening throughout, decodes nothing but the robot side's answer to its own
plain Hello. About 25 s.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import pytest

from lagless.errors import DecodeError
from lagless.link.handshake import Handshake, Hello, Refusal, RefusalReason, decode_handshake
from lagless.live.doorman import BUSY_TEXT, plain_refusal
from lagless.messages import HEADER_SIZE, decode, encode
from served import Served, free_port, key_file

zenoh = pytest.importorskip("zenoh")

from lagless.link import Capabilities  # noqa: E402
from lagless.link.zenoh_pipe import key_expr, zenoh_config  # noqa: E402

# Paced by the wall clock on a shared machine: a failure is run again, once.
pytestmark = pytest.mark.flaky(reruns=1, reruns_delay=1)

STRANGER_TEXT = "key mismatch: use --insecure on both sides"
HANDSHAKE_TIMEOUT = 10.0  # [s] of one opening attempt (lagless.live.session)
DURATION = 8.0  # [s] of the session: long enough for a second operator's process to come


class Stranger:
    """A third Zenoh peer connected to the robot side: it keeps everything it hears."""

    def __init__(self, endpoint: str, session: str = "default") -> None:
        deadline = time.monotonic() + 20.0
        self.heard: list[bytes] = []
        while True:
            try:
                self.z = zenoh.open(zenoh.Config.from_json5(json.dumps(zenoh_config(endpoint, "connect"))))
                break
            except zenoh.ZError:
                assert time.monotonic() < deadline, "no robot side to reach"
                time.sleep(0.05)
        self.sub = self.z.declare_subscriber(key_expr(session, "backward"), self._heard)
        self.pub = self.z.declare_publisher(key_expr(session, "forward"))
        self.sent = 0

    def _heard(self, sample: Any) -> None:
        self.heard.append(bytes(sample.payload.to_bytes()))

    def send(self, data: bytes) -> None:
        self.pub.put(data)
        self.sent += 1

    def close(self) -> None:
        self.z.close()


def _decoded(data: bytes) -> Any:
    """The message in ``data`` if it is a clear packet, else None."""
    for parse in (decode_handshake, decode):
        try:
            return parse(data).message
        except DecodeError:
            pass
    return None


def _wait_for_line(side: Served, text: str, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while text not in side.stderr:
        assert side.proc.poll() is None, side.stderr
        assert time.monotonic() < deadline, side.stderr
        time.sleep(0.05)


def test_a_stranger_cannot_end_or_steer_the_robot_side_and_a_second_operator_is_refused(
    tmp_path: Path,
) -> None:
    key = key_file(tmp_path / "psk.key", 7)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    common = ["--key-file", str(key), "--duration", str(DURATION)]
    started = time.monotonic()
    remote = Served(tmp_path, "remote", ["--listen", endpoint, *common, "--out", str(tmp_path / "r")])
    sides = [remote]
    stranger = Stranger(endpoint)
    try:
        deadline = time.monotonic() + 20.0
        while len(stranger.heard) < 3:  # the robot side's opening, every 0.1 s
            assert time.monotonic() < deadline and remote.proc.poll() is None, remote.stderr
            time.sleep(0.02)
        opening = list(stranger.heard)
        assert all(_decoded(d) is None for d in opening)  # sealed: no nonce to read
        guess = opening[-1][HEADER_SIZE + 2 : HEADER_SIZE + 18]  # where a clear Hello's nonce is
        caps = Capabilities(3, (0.15, 0.15, 0.15), 10.0, 5000.0)
        bogus = Handshake("local", "direct", {"wall_stiffness": 1.0}, caps).step(0.0)[0]
        assert isinstance(bogus, Hello)
        attack = [
            encode(Refusal(RefusalReason.CONFIG, guess, STRANGER_TEXT), 0, 0.0),
            encode(Refusal(RefusalReason.CONFIG, os.urandom(16), STRANGER_TEXT), 1, 0.0),
            encode(bogus, 2, 0.0),
            *(os.urandom(n) for n in (8, 40, 120, 600) for _ in range(5)),
            *opening[:5],  # the robot side's own packets, sent back
        ]
        for data in attack:
            stranger.send(data)
        # Silent from now on, and still connected, past the robot side's handshake timeout.
        while time.monotonic() - started < HANDSHAKE_TIMEOUT + 1.5:
            assert remote.proc.poll() is None, remote.stderr
            time.sleep(0.1)
        local = Served(tmp_path, "local", ["--connect", endpoint, *common, "--out", str(tmp_path / "l")])
        sides.append(local)
        _wait_for_line(local, "session open", 30.0)
        (tmp_path / "late").mkdir()
        late = Served(tmp_path / "late", "local", ["--connect", endpoint, *common])
        sides.append(late)
        assert late.wait(20.0) != 0
        assert late.stderr.strip().splitlines()[-1] == f"lagless: error: {BUSY_TEXT}", late.stderr
        assert remote.wait(30.0) == 0, remote.stderr
        assert local.wait(30.0) == 0, local.stderr
    finally:
        stranger.close()
        for side in sides:
            side.kill()
    assert STRANGER_TEXT not in remote.stderr and "Traceback" not in remote.stderr
    assert remote.stderr.count("an opening failed") == 1, remote.stderr  # the silent stranger's wait
    robot = json.loads((tmp_path / "r" / "metrics.json").read_text())["metrics"]
    operator = json.loads((tmp_path / "l" / "metrics.json").read_text())["metrics"]
    print(
        f"stranger sent {stranger.sent}, heard {len(stranger.heard)} ; robot side: "
        f"handshake_rejected {robot['handshake_rejected']}, plain Hellos {robot['handshake_plain_hellos']}, "
        f"late operators refused {robot['late_operators_refused']}"
    )
    assert robot["handshake_rejected"] >= len(attack) - 1  # all but the plain Hello
    assert robot["handshake_plain_hellos"] == 1
    assert robot["late_operators_refused"] >= 1
    assert robot["ticks_run"] == operator["ticks_run"] == round(DURATION * 1000)
    assert operator["stable"] is True and robot["watchdog_timeouts"] == 0
    assert operator["link_losses"] == 0
    # All the stranger could read is the robot side's answer to its own plain Hello.
    clear = [m for m in map(_decoded, stranger.heard) if m is not None]
    assert clear and all(m == plain_refusal(bogus) for m in clear)
    assert len(stranger.heard) > 1000
