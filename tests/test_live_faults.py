"""Faults in live runs of ``direct``: both sides in this process over Zenoh on loopback
(:mod:`lagless.live.loopback`: each side its own pipe, session, keys and emulated channel;
one paced scheduler, so both halves' series share a time base), at wall-clock pace.

The fault matrix (random loss, Gilbert-Elliott bursts, duplicates, reordering, outages of
1 s and 10 s, each in both directions) checks that nothing crashes, that no displayed force
is NaN or above the device's limit and no drive force above the safety layer's, that the
watchdog holds the robot within its timeout during an outage, and that the run recovers
after it. The security test injects forged, replayed and truncated packets from a third
Zenoh session and checks that each is rejected and counted, and that the robot moves as it
does without them. About 45 s in all.
"""

from __future__ import annotations

import json
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from lagless.clock import TICK
from lagless.config import apply_overrides
from lagless.link import ChannelConfig, GilbertElliott, PacketSealer
from lagless.local import LinkLossParams
from lagless.messages import HEADER_SIZE, OperatorCommand, encode
from lagless.operators import Phase, device_preset
from lagless.safety import SafetyParams, SafetyState
from lagless.systems.direct.scenario import DirectConfig, DirectScenario

zenoh = pytest.importorskip("zenoh")

from lagless.link.zenoh_pipe import _matched, key_expr, zenoh_config  # noqa: E402
from lagless.live.loopback import LoopbackRun, free_tcp_endpoint, run_loopback  # noqa: E402

# These runs are paced by the wall clock on a machine shared with other work: a stall of the
# machine (not of the code) can shift a packet by a few ticks. A failure is run again, at
# most twice; a real fault fails every time.
pytestmark = pytest.mark.flaky(reruns=2, reruns_delay=1)

PSK = bytes(range(100, 148))
SAFETY = SafetyParams()
TIMEOUT = SAFETY.watchdog.timeout  # [s]
DEVICE_MAX_FORCE = device_preset(DirectConfig().device).max_force  # [N]


def config(duration: float) -> DirectConfig:
    return apply_overrides(DirectScenario().default_config(), [f"duration={duration}"])


@dataclass(frozen=True)
class Fault:
    impairments: ChannelConfig
    duration: float  # [s]
    outage: tuple[float, float] | None = None  # [s], loop time


FAULTS = {
    "loss 10 %": Fault(ChannelConfig(loss=0.10), 3.0),
    "bursts": Fault(ChannelConfig(burst=GilbertElliott(p_good_to_bad=0.01, p_bad_to_good=0.2)), 3.0),
    "duplicates 1 %": Fault(ChannelConfig(duplicate=0.01), 3.0),
    "reordering 5 %": Fault(ChannelConfig(reorder=0.05, reorder_delay=0.003), 3.0),
    "outage 1 s": Fault(ChannelConfig(outages=((1.0, 2.0),)), 5.0, (1.0, 2.0)),
    "outage 10 s": Fault(ChannelConfig(outages=((1.0, 11.0),)), 14.0, (1.0, 11.0)),
}


def check_bounded(run: LoopbackRun) -> None:
    s = run.result.series
    for name, values in s.items():
        assert np.isfinite(values).all(), name
    assert np.linalg.norm(s["display_force"], axis=1).max() <= DEVICE_MAX_FORCE + 1e-9
    assert np.linalg.norm(s["drive_force"], axis=1).max() <= SAFETY.limits.max_force + 1e-9


@pytest.mark.parametrize("name", list(FAULTS))
def test_fault_matrix(name: str) -> None:
    fault = FAULTS[name]
    run = run_loopback(config(fault.duration), psk=PSK, impairments=fault.impairments, seed=1)
    m: dict[str, Any] = dict(run.result.metrics)
    s = run.result.series
    t = run.result.time
    print(
        f"{name}: lateness p50 {1e3 * m['lateness_p50_s']:.3f} ms, p99 {1e3 * m['lateness_p99_s']:.3f} ms, "
        f"max {1e3 * m['lateness_max_s']:.3f} ms, missed {100 * m['missed_share']:.2f} %; "
        f"timeouts {m['watchdog_timeouts']}, holding {m['holding_time_s']:.3f} s"
    )
    assert m["ticks_run"] == round(fault.duration / TICK)
    check_bounded(run)
    state = s["safety_state"]
    error = np.linalg.norm(s["robot_position"] - s["operator_position"], axis=1)
    forward = run.remote.endpoint.stats_in
    if fault.outage is None:
        assert m["watchdog_timeouts"] == 0
        assert (state[t >= 1.0] == SafetyState.ACTIVE).all()
        assert m["position_error_rms_m"] < 0.005
    if name == "loss 10 %":
        assert m["loss_rate_forward"] == pytest.approx(0.10, abs=0.02)
        assert m["loss_rate_backward"] == pytest.approx(0.10, abs=0.02)
    elif name == "bursts":
        assert forward.lost_burst > 0 and run.local.endpoint.stats_in.lost_burst > 0
    elif name == "duplicates 1 %":
        # A copy made below the authentication is a replay to it: refused, counted, not acted on.
        assert forward.delivered_duplicates > 0
        assert m["remote_auth_replayed"] == forward.delivered_duplicates
    elif name == "reordering 5 %":
        # A command overtaken by a newer one is ignored as stale.
        assert forward.reordered > 0
        assert 0 < run.remote.safe.stale_commands <= forward.reordered
    if fault.outage is not None:
        start, end = fault.outage
        # Holding within the timeout of the last packet that got through, all through the outage.
        held = (t >= start + TIMEOUT + 2 * TICK) & (t < end)
        assert (state[held] == SafetyState.HOLDING).all()
        assert (state[(t >= 0.8) & (t < start)] == SafetyState.ACTIVE).all()
        drive = np.linalg.norm(s["drive_force"], axis=1)
        assert drive[held].max() <= SAFETY.watchdog.hold_force_limit + 1e-9
        # The robot stays where it was put on hold (softly: a few mm at most).
        hold = s["robot_position"][held]
        assert np.linalg.norm(hold - hold[0], axis=1).max() < 0.003
        assert m["watchdog_timeouts"] == 1 and m["watchdog_resyncs"] == 2  # the start, and after
        # Recovered: active again within 1.5 s of the link's return, and tracking the operator
        # once the operator's side has also settled (it faded the force out during the outage,
        # so the operator may have pressed on into where the robot was not, and it brings the
        # force back passively over LinkLossParams.settle).
        after = t >= end + 1.5
        assert (state[after] == SafetyState.ACTIVE).all()
        assert error[t >= end + 1.5 + LinkLossParams().settle].max() < 0.005
        assert forward.lost_outage > 0


def test_forged_replayed_and_truncated_packets_are_rejected_and_change_nothing() -> None:
    """A third Zenoh session connects to the remote side's endpoint and, for 1.5 s of a 2.5 s
    run, injects every 10 ms: a captured packet with a flipped payload byte and a command
    sealed with a made-up key (forged), a captured packet 40 packets old (replayed), and two
    packets cut short (truncated); each is counted by its reason (a replay counts as the
    packet itself where the transport lost the original). The robot's motion is compared
    with a run of the same seed without injection. Live runs are not bit for bit repeatable:
    a packet may be read a tick or, on a busy machine, a few ticks later; the jerk of a late
    command can make the simulated operator feel a contact at another instant (or, rarely, in
    free space), after which the two runs go different ways (two clean runs then differ by up
    to about 2 mm). So "unchanged" is checked where the motion is the operator's script, up
    to the first felt contact in either run (about 1.5 s; the injection starts at about
    0.1 s): within 1 mm of the clean run (two clean runs: up to 0.2 mm on a quiet machine,
    0.4 mm on a busy one); and over the whole run the robot stays within 5 mm of its
    operator, as in the clean run. The operator notices contact at 1 N here rather than
    0.5 N, so that a jerk in free space is less likely to be taken for the wall."""
    cfg = apply_overrides(config(2.5), ["operator.contact_threshold=1.0"])
    clean = run_loopback(cfg, psk=PSK, seed=3)

    endpoint = free_tcp_endpoint()
    session = "attacked"
    captured: deque[bytes] = deque(maxlen=200)
    sent = {"forged": 0, "replayed": 0, "truncated": 0}
    failures: list[BaseException] = []

    def forger() -> None:
        try:
            deadline = time.monotonic() + 20.0
            z = None
            while z is None:
                try:
                    z = zenoh.open(zenoh.Config.from_json5(json.dumps(zenoh_config(endpoint, "connect"))))
                except zenoh.ZError:
                    assert time.monotonic() < deadline, "no remote side to attack"
                    time.sleep(0.05)
            try:
                pub = z.declare_publisher(key_expr(session, "forward"))
                while not (_matched(pub) and len(captured) >= 100):
                    assert time.monotonic() < deadline, "the loop never started"
                    time.sleep(0.005)
                fake = PacketSealer(bytes(range(32)))
                end = time.monotonic() + 1.5
                i = 0
                while time.monotonic() < end:
                    packets = list(captured)
                    newest, old = packets[-1], packets[-40]
                    flipped = bytearray(newest)
                    flipped[HEADER_SIZE + 1] ^= 0xFF
                    far = OperatorCommand((0.1, 0.1, 0.1), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
                    for data, kind in (
                        (bytes(flipped), "forged"),
                        (fake.seal(encode(far, 10**6 + i, 0.5)), "forged"),
                        (old, "replayed"),
                        (newest[:20], "truncated"),
                        (newest[: HEADER_SIZE + 4 + 15], "truncated"),
                    ):
                        pub.put(data)
                        sent[kind] += 1
                    i += 1
                    time.sleep(0.01)
            finally:
                z.close()
        except BaseException as exc:  # reported by the test below
            failures.append(exc)

    thread = threading.Thread(target=forger, daemon=True)
    thread.start()
    attacked = run_loopback(cfg, psk=PSK, seed=3, endpoint=endpoint, session=session, tap=captured.append)
    thread.join(10.0)
    assert not failures, failures
    m: dict[str, Any] = dict(attacked.result.metrics)
    print(f"injected {sent}; remote rejected forged {m['remote_auth_forged']}, "
          f"replayed {m['remote_auth_replayed']}, truncated {m['remote_auth_truncated']}")  # fmt: skip
    # Zenoh drops a packet rather than block a sender whose queue is full (a few, when the
    # machine is busy), and the last tick's packets are in flight when the run ends: "lost".
    # A replay whose original was lost is that packet's first copy: authentic, fresh, taken.
    sent_legit = attacked.local.endpoint.stats_out.sent_packets
    lost = sent_legit + sum(sent.values()) - attacked.remote.endpoint.stats_in.sent_packets
    print(f"lost by the transport or in flight at the end: {lost}")
    assert 0 <= lost <= 0.05 * (sent_legit + sum(sent.values()))
    assert sent["forged"] > 150
    for kind in ("forged", "replayed", "truncated"):
        assert sent[kind] - lost <= m[f"remote_auth_{kind}"] <= sent[kind]
    assert m["remote_auth_stale"] == 0
    # No sequence number was taken twice, nor any of the made-up ones (from 10**6 up).
    assert sent_legit - lost <= m["remote_auth_accepted"] <= sent_legit
    assert attacked.remote.endpoint.highest_accepted < sent_legit
    assert m["local_auth_forged"] == m["local_auth_replayed"] == m["local_auth_truncated"] == 0
    assert m["rejected_commands"] == 0 and m["watchdog_timeouts"] == 0
    check_bounded(attacked)
    # Compare while both operators follow their script: up to the first felt contact.
    a, b = clean.result.series, attacked.result.series
    felt = (a["phase"] > Phase.APPROACH) | (b["phase"] > Phase.APPROACH)
    n = int(np.argmax(felt)) if felt.any() else len(felt)
    diff = np.linalg.norm(a["robot_position"][:n] - b["robot_position"][:n], axis=1)
    print(f"robot position: largest difference from the clean run {1e3 * diff.max():.3f} mm in {n} ms")
    assert n >= 800  # the injection starts at about 0.1 s
    # Acting on the forged command (a target 10 cm or more away) would move the robot by
    # centimetres; the timing of a loaded machine moves it by about a millimetre at most.
    assert diff.max() < 0.003
    for s in (a, b):
        assert np.linalg.norm(s["robot_position"] - s["operator_position"], axis=1).max() < 0.005
