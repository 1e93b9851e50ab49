"""The fault matrix with real processes: two ``lagless serve`` processes of ``direct`` on
loopback, authenticated, and one side lost mid-run (``kill -9``, or frozen for 2 s with
SIGSTOP and SIGCONT) while the operator presses on the wall; and an attacker on the path
(a relay of two Zenoh sessions between the sides) injecting random, replayed, bit-flipped
and flood traffic into a running session.

Each case prints one ``reliability:`` line with its figures (the README's reliability table
is these lines): the surviving side's reaction (from the last packet it accepted to the
hold or the fade), the fade time, and the largest step once a frozen side resumes. About
1 min 40 s in all.
"""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lagless.live.merge import load_side
from lagless.safety import SafetyParams, SafetyState
from served import Served, free_port, key_file, serve_pair

zenoh = pytest.importorskip("zenoh")

from lagless.link.zenoh_pipe import key_expr, zenoh_config  # noqa: E402

# Paced by the wall clock on a shared machine: a failure is run again, at most twice.
pytestmark = pytest.mark.flaky(reruns=2, reruns_delay=1)

TICK = 1e-3  # [s]
DURATION = 8.0  # [s] of each run; a side is lost at about 2.5 s
# [s] of a run whose lost side is killed: the survivor's reaction (0.25 s) and the fade
# (0.2 s), then over 2 s of it on its own; a frozen side needs the whole DURATION to return
KILLED_DURATION = 5.0
FREEZE = 2.0  # [s] a frozen side stays stopped
START_TIMEOUT = 60.0  # [s] for the processes to start, run and write their outputs
SAFETY = SafetyParams()
WATCHDOG = SAFETY.watchdog.timeout  # [s], the robot side's
LINK_TIMEOUT = 0.25  # [s], the operator's side's (LinkLossParams.timeout)
FADE = 0.2  # [s] (LinkLossParams.fade)
# The simulated operator notices contact at 1 N rather than 0.5 N (as in tests/test_live.py):
# a late command's jerk in free space is then not taken for the wall.
COMMON = ["--seed", "0", "--set", "operator.contact_threshold=1.0"]


def _duration(how: str) -> float:
    """The run's duration [s] where the lost side is killed or frozen (``how``)."""
    return KILLED_DURATION if how == "kill" else DURATION


def _run_and_lose(tmp: Path, lost: str, how: str) -> tuple[Served, Served]:
    key = key_file(tmp / "psk.key", 5)
    common = [*COMMON, "--duration", str(_duration(how)), "--key-file", str(key)]
    remote, local = serve_pair(tmp, common, ["--out", str(tmp / "r")], ["--out", str(tmp / "l")])
    victim, survivor = (remote, local) if lost == "remote" else (local, remote)
    try:
        deadline = time.monotonic() + START_TIMEOUT
        while f"{survivor.side} t=2.0 s" not in survivor.stderr:
            assert time.monotonic() < deadline, remote.stderr + local.stderr
            assert remote.proc.poll() is None and local.proc.poll() is None, remote.stderr + local.stderr
            time.sleep(0.05)
        time.sleep(0.5)
        if how == "kill":
            victim.proc.kill()
        else:
            victim.proc.send_signal(signal.SIGSTOP)
            time.sleep(FREEZE)
            victim.proc.send_signal(signal.SIGCONT)
        assert survivor.wait(START_TIMEOUT) == 0, survivor.stderr
        if how == "freeze":
            assert victim.wait(START_TIMEOUT) == 0, victim.stderr
    finally:
        remote.kill()
        local.kill()
    return remote, local


def _reaction(t: np.ndarray, heard: np.ndarray, reacted: np.ndarray) -> tuple[int, float]:
    """(the first tick of the reaction, its delay after the last packet accepted [s])."""
    first = int(np.argmax(reacted))
    return first, float(t[first] - heard[first])


@pytest.mark.parametrize("how", ["kill", "freeze"])
def test_the_operators_force_fades_out_when_the_robot_side_is_lost(tmp_path: Path, how: str) -> None:
    """The robot side killed or frozen: the operator's side finds the link down within its
    0.25 s timeout of the last packet, the displayed force is under 0.1 N by the timeout
    plus the 0.2 s fade, the run stays stable, and (frozen) the force comes back without a
    jump."""
    _, local = _run_and_lose(tmp_path, "remote", how)
    side = load_side(tmp_path / "l")
    m, series, t = side.metrics, side.series, side.time
    down = series["link_down"] > 0.5
    force = np.linalg.norm(series["display_force"], axis=1)
    lost, reaction = _reaction(t, series["last_heard"], down)
    faded = lost + int(np.argmax(force[lost:] < 0.1))
    fade_time = float(t[faded] - t[lost])
    step = 0.0
    if how == "freeze":
        back = lost + int(np.argmax(~down[lost:]))  # the first tick the link is back
        step = float(np.abs(np.diff(force[back:])).max())
    print(
        f"reliability: robot side {how}: operator's side reacts {1e3 * reaction:.0f} ms after the "
        f"last packet, force {force[lost - 1]:.2f} N -> under 0.1 N in {1e3 * fade_time:.0f} ms, "
        f"largest step on resume {step:.3f} N/tick, energy {m['energy_generated_J']:.2g} J"
    )
    assert down.any() and m["link_losses"] >= 1
    assert LINK_TIMEOUT - 2 * TICK <= reaction <= LINK_TIMEOUT + 2 * TICK
    assert force[lost - 1] > 0.5  # pressing on the wall when the robot side was lost
    assert fade_time <= FADE + 2 * TICK
    assert force[lost + round(FADE / TICK) + 1 :][down[lost + round(FADE / TICK) + 1 :]].max() < 0.1
    assert m["stable"] is True
    assert "link down" in local.stderr
    if how == "freeze":
        assert not down[-1] and series["force_weight"][-1] == 1.0  # back, whole, once it resumed
        assert step < 12.0 * TICK / FADE + 0.5  # no jump: the ramp, plus the contact's own


@pytest.mark.parametrize("how", ["kill", "freeze"])
def test_the_robot_holds_when_the_operators_side_is_lost(tmp_path: Path, how: str) -> None:
    """The operator's side killed or frozen: the robot side's watchdog holds within its
    0.25 s timeout of the last command, the drive force within the hold's 10 N and the robot
    where it was; the robot side runs to its end and writes its outputs; (frozen) it is
    active again within 1.5 s of the return, and its target comes back without a jump."""
    _run_and_lose(tmp_path, "local", how)
    side = load_side(tmp_path / "r")
    m, series, t = side.metrics, side.series, side.time
    state = series["safety_state"]
    holding = (state == SafetyState.HOLDING) & (t > 1.0)
    held, reaction = _reaction(t, series["last_heard"], holding)
    drive = np.linalg.norm(series["drive_force"], axis=1)
    position = series["robot_position"]
    steps = np.linalg.norm(np.diff(position, axis=0), axis=1)
    end_hold = held + int(np.argmax(~holding[held:])) if how == "freeze" else len(t)
    step_drive = step_position = 0.0
    if how == "freeze":
        step_drive = float(np.abs(np.diff(drive[end_hold:])).max())
        step_position = float(steps[end_hold:].max())
    drift = float(np.linalg.norm(position[held:end_hold] - position[held], axis=1).max())
    print(
        f"reliability: operator's side {how}: robot side holds {1e3 * reaction:.0f} ms after the "
        f"last command, drive force at most {drive[held:end_hold].max():.2f} N, drift {1e3 * drift:.2f} mm; "
        f"largest step on resume {step_drive:.3f} N/tick, {1e3 * step_position:.3f} mm/tick"
    )
    assert WATCHDOG - 2 * TICK <= reaction <= WATCHDOG + 2 * TICK
    assert drive[held:end_hold].max() <= SAFETY.watchdog.hold_force_limit + 1e-9
    assert drift < 0.003
    assert m["ticks_run"] == round(_duration(how) / TICK) and m["watchdog_timeouts"] == 1
    if how == "kill":
        assert holding[held:].all()
    else:
        resumed = t[end_hold] - t[held]
        assert resumed < FREEZE + WATCHDOG + 1.5
        assert (state[-1000:] == SafetyState.ACTIVE).all()
        assert step_position < SAFETY.watchdog.ramp_speed * TICK * 3  # the ramp's speed, no jump


def _open(endpoint: str, mode: str) -> Any:
    deadline = time.monotonic() + 20.0
    while True:
        try:
            return zenoh.open(zenoh.Config.from_json5(json.dumps(zenoh_config(endpoint, mode))))
        except zenoh.ZError:
            assert time.monotonic() < deadline, f"cannot {mode} on {endpoint}"
            time.sleep(0.05)


class Relay:
    """An attacker on the path: the operator's side connects to it, and it to the robot side
    (two Zenoh sessions); it passes every packet on, keeps the operator's last ones, and puts
    packets of its own into the robot side's direction."""

    def __init__(self, listen: str, robot: str, session: str = "default") -> None:
        self.to_robot = _open(robot, "connect")
        self.to_operator = _open(listen, "listen")
        self.captured: deque[bytes] = deque(maxlen=500)
        self.forward = self.to_robot.declare_publisher(key_expr(session, "forward"))
        self.backward = self.to_operator.declare_publisher(key_expr(session, "backward"))
        self.subs = [
            self.to_operator.declare_subscriber(key_expr(session, "forward"), self._from_operator),
            self.to_robot.declare_subscriber(
                key_expr(session, "backward"), lambda s: self.backward.put(s.payload.to_bytes())
            ),
        ]
        self.sent = {"random": 0, "replayed": 0, "bit-flipped": 0, "flood": 0}

    def _from_operator(self, sample: Any) -> None:
        data = bytes(sample.payload.to_bytes())
        self.captured.append(data)
        self.forward.put(data)

    def put(self, data: bytes, kind: str) -> None:
        self.forward.put(data)
        self.sent[kind] += 1

    def close(self) -> None:
        self.to_operator.close()
        self.to_robot.close()


def test_a_third_peers_traffic_is_rejected_and_counted(tmp_path: Path) -> None:
    """An attacker on the path (:class:`Relay`) sends, while a session runs, every 10 ms for
    2 s a random packet, a captured packet 50 packets old and a captured packet with one bit
    flipped, then floods 20,000 random packets as fast as it can. The robot side rejects and
    counts each kind; the operator's run is as stable as without them, and the robot side
    misses under 5 % of its ticks."""
    key = key_file(tmp_path / "psk.key", 6)
    common = [*COMMON, "--duration", str(DURATION), "--key-file", str(key)]
    robot, relay_port = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    remote = Served(tmp_path, "remote", ["--listen", robot, *common, "--out", str(tmp_path / "r")])
    relay = Relay(relay_port, robot)
    local = Served(tmp_path, "local", ["--connect", relay_port, *common, "--out", str(tmp_path / "l")])
    failures: list[BaseException] = []

    def inject() -> None:
        try:
            deadline = time.monotonic() + START_TIMEOUT
            while len(relay.captured) < 100:
                assert time.monotonic() < deadline, "the session never started"
                time.sleep(0.01)
            end = time.monotonic() + 2.0
            while time.monotonic() < end:
                packets = list(relay.captured)
                flipped = bytearray(packets[-1])
                flipped[len(flipped) // 2] ^= 0x10
                relay.put(os.urandom(64), "random")
                relay.put(packets[-50], "replayed")
                relay.put(bytes(flipped), "bit-flipped")
                time.sleep(0.01)
            for _ in range(20_000):
                relay.put(os.urandom(80), "flood")
        except BaseException as exc:  # reported below
            failures.append(exc)

    thread = threading.Thread(target=inject, daemon=True)
    thread.start()
    try:
        assert remote.wait(START_TIMEOUT) == 0, remote.stderr
        assert local.wait(START_TIMEOUT) == 0, local.stderr
    finally:
        thread.join(10.0)
        remote.kill()
        local.kill()
        relay.close()
    assert not failures, failures
    sent = relay.sent
    assert min(sent["random"], sent["replayed"], sent["bit-flipped"]) >= 100 and sent["flood"] == 20_000
    robot: dict[str, Any] = json.loads((tmp_path / "r" / "metrics.json").read_text())["metrics"]
    operator: dict[str, Any] = json.loads((tmp_path / "l" / "metrics.json").read_text())["metrics"]
    rejected = sum(robot[f"auth_{k}"] for k in ("forged", "replayed", "stale", "truncated"))
    injected = sum(sent.values())
    print(
        f"reliability: attacker on the path injected {injected} ({sent}); robot side rejected {rejected} "
        f"(forged {robot['auth_forged']}, replayed {robot['auth_replayed']}, stale {robot['auth_stale']}, "
        f"truncated {robot['auth_truncated']}); robot loop missed {100 * robot['missed_share']:.2f} % "
        f"of ticks, p99 lateness {1e3 * robot['lateness_p99_s']:.3f} ms"
    )
    # Zenoh drops what a full queue cannot take (a flood's packets): rejected <= injected.
    assert 0.9 * (injected - sent["flood"]) <= rejected <= injected
    assert robot["auth_replayed"] + robot["auth_stale"] >= 0.9 * sent["replayed"]
    assert robot["rejected_commands"] == 0 and robot["watchdog_timeouts"] == 0
    assert robot["missed_share"] < 0.05
    assert operator["stable"] is True and operator["link_losses"] == 0
